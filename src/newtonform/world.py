"""Static obstacles: the part of the world that is not a robot.

A :class:`World` is a dimension (2 or 3) and a tuple of convex obstacles, read from a
YAML file (:meth:`World.from_file`) or a mapping (:meth:`World.from_dict`)::

    dim: 2
    obstacles:
      - {type: circle, center: [3.0, 4.0], radius: 1.0}
      - {type: polygon, vertices: [[6, 1], [8, 1], [7, 3]]}
      - {type: box, min: [0, 7], max: [2, 9]}

Obstacle types: ``circle`` (2-D), ``sphere`` (3-D), ``polygon`` (2-D, convex, either
orientation; stored counter-clockwise) and ``box`` (axis-aligned, 2-D or 3-D).

The robots can also be kept *inside* half-planes (walls) and a rectangular arena::

    arena: {min: [-1.6, -1.0], max: [1.6, 1.0]}      # four walls, the robots stay inside
    walls:
      - {normal: [1, 0], offset: 1.5}                  # the robots stay where normal . x <= offset

A wall's normal need not be unit length (it is normalized; the offset with it). The
arena is stored as such (:attr:`World.arena`) and enters the safety filter as its
``2 dim`` walls, after the arena's walls come the listed ones
(:meth:`World.wall_arrays`).
Obstacles may overlap. Every obstacle is a closed convex set; its signed distance
(negative inside) is a convex function of the point, which is what the safety filter
(:mod:`newtonform.safety`) relies on.

Arrays: points ``(..., dim)``; distances ``(..., n_obstacles)`` in file order;
normals ``(..., n_obstacles, dim)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .exceptions import InputError

__all__ = ["Circle", "Sphere", "Polygon", "Box", "Obstacle", "Wall", "World"]

#: Relative tolerance of the polygon convexity and degeneracy checks.
_GEOM_TOL = 1e-12


def _readonly(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _number(value, path: str) -> float:
    """A finite float from a YAML scalar; numeric strings (YAML 1.1 reads ``1e1`` as one) count."""
    if isinstance(value, bool) or value is None or isinstance(value, (list, tuple, dict)):
        raise InputError(f"{path} must be a number. Got {type(value).__name__} {value!r} instead.")
    if isinstance(value, str):
        try:
            v = float(value.strip())
        except ValueError:
            raise InputError(f"{path} must be a number. Got the string {value!r} instead.") from None
    elif isinstance(value, (int, float, np.integer, np.floating)):
        v = float(value)
    else:
        raise InputError(f"{path} must be a number. Got {type(value).__name__} {value!r} instead.")
    if not math.isfinite(v):
        raise InputError(f"{path} must be a finite number. Got {value!r} instead.")
    return v


def _vector(value, path: str, length: int | None) -> np.ndarray:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise InputError(f"{path} must be a list of numbers. Got {type(value).__name__} {value!r} instead.")
    if length is not None and len(value) != length:
        raise InputError(f"{path} must have {length} coordinates. Got {len(value)}: {value!r}.")
    return np.array([_number(v, f"{path}[{k}]") for k, v in enumerate(value)], dtype=float)


@dataclass(frozen=True, eq=False)
class Circle:
    """A disc ``||p - center|| <= radius`` (2-D)."""

    center: np.ndarray
    radius: float

    kind = "circle"
    dim = 2


@dataclass(frozen=True, eq=False)
class Sphere:
    """A ball ``||p - center|| <= radius`` (3-D)."""

    center: np.ndarray
    radius: float

    kind = "sphere"
    dim = 3


@dataclass(frozen=True, eq=False)
class Polygon:
    """A convex polygon (2-D), ``vertices`` of shape ``(n_vertices, 2)``, counter-clockwise."""

    vertices: np.ndarray

    kind = "polygon"
    dim = 2


@dataclass(frozen=True, eq=False)
class Box:
    """An axis-aligned box ``lo <= p <= hi`` (2-D rectangle or 3-D box), each of shape ``(dim,)``."""

    lo: np.ndarray
    hi: np.ndarray

    kind = "box"

    @property
    def dim(self) -> int:
        return int(self.lo.shape[0])


Obstacle = Circle | Sphere | Polygon | Box


@dataclass(frozen=True, eq=False)
class Wall:
    """A half-plane (half-space in 3-D) the robots stay in: ``normal . x <= offset``, ``normal`` unit."""

    normal: np.ndarray
    offset: float

    kind = "wall"

    @property
    def dim(self) -> int:
        return int(np.asarray(self.normal).shape[0])


_KEYS = {
    "circle": ("center", "radius"),
    "sphere": ("center", "radius"),
    "polygon": ("vertices",),
    "box": ("min", "max"),
}
_DIMS = {"circle": (2,), "sphere": (3,), "polygon": (2,), "box": (2, 3)}


def _crossing_edges(v: np.ndarray) -> tuple[int, int] | None:
    """Two non-adjacent edges of the closed polygon ``v`` that cross or touch, or None.

    Edge ``k`` runs from vertex ``k`` to ``k + 1``. Only called once a polygon failed a
    check (O(m^2) pairs), to name a self-intersection as such.
    """
    m = v.shape[0]
    a, b = v, np.roll(v, -1, axis=0)
    i, j = np.triu_indices(m, k=2)
    keep = ~((i == 0) & (j == m - 1))  # the first and the last edge share vertex 0
    i, j = i[keep], j[keep]

    def orient(p, q, r):
        return np.sign((q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0]))

    p1, p2, q1, q2 = a[i], b[i], a[j], b[j]
    d1, d2 = orient(p1, p2, q1), orient(p1, p2, q2)
    d3, d4 = orient(q1, q2, p1), orient(q1, q2, p2)
    cross = (d1 * d2 <= 0) & (d3 * d4 <= 0)
    # collinear pairs count only when their extents overlap
    both = (d1 == 0) & (d2 == 0)
    lo = np.minimum(p1, p2)
    hi = np.maximum(p1, p2)
    qlo = np.minimum(q1, q2)
    qhi = np.maximum(q1, q2)
    overlap = np.all((lo <= qhi) & (qlo <= hi), axis=1)
    cross &= ~both | overlap
    if not np.any(cross):
        return None
    k = int(np.argmax(cross))
    return int(i[k]), int(j[k])


def _self_intersection(v: np.ndarray, path: str) -> None:
    """Raise InputError naming two crossing edges of ``v`` if it crosses itself."""
    hit = _crossing_edges(v)
    if hit is not None:
        m = v.shape[0]
        (a, b) = hit
        raise InputError(
            f"{path}: the polygon crosses itself: edge {v[a].tolist()}-{v[(a + 1) % m].tolist()} meets "
            f"edge {v[b].tolist()}-{v[(b + 1) % m].tolist()}; list the vertices in order around the polygon."
        )


def _check_polygon(v: np.ndarray, path: str) -> np.ndarray:
    """Return the vertices counter-clockwise, or raise for fewer than 3, repeated or non-convex ones."""
    m = v.shape[0]
    if m < 3:
        raise InputError(f"{path}: a polygon needs at least 3 vertices. Got {m}.")
    scale = float(np.max(np.abs(v - v.mean(axis=0)))) or 1.0
    e = np.roll(v, -1, axis=0) - v
    lengths = np.linalg.norm(e, axis=1)
    if np.any(lengths <= _GEOM_TOL * scale):
        k = int(np.argmax(lengths <= _GEOM_TOL * scale))
        raise InputError(f"{path}: vertices {k} and {(k + 1) % m} coincide at {v[k].tolist()}.")
    area2 = float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
    if abs(area2) <= _GEOM_TOL * scale * scale:
        _self_intersection(v, path)
        raise InputError(f"{path}: the polygon has zero area (all vertices on a line).")
    if area2 < 0:
        v = v[::-1].copy()
        e = np.roll(v, -1, axis=0) - v
        lengths = np.linalg.norm(e, axis=1)
    # Turn at vertex k+1 between edge k and edge k+1: positive for a left (convex) turn.
    en = np.roll(e, -1, axis=0)
    cross = e[:, 0] * en[:, 1] - e[:, 1] * en[:, 0]
    bad = cross <= _GEOM_TOL * lengths * np.roll(lengths, -1)
    if np.any(bad):
        _self_intersection(v, path)
        k = (int(np.argmax(bad)) + 1) % m
        what = "a reflex (inward) turn" if cross[k - 1] < 0 else "a straight angle (collinear neighbours)"
        raise InputError(
            f"{path}: the polygon is not strictly convex: vertex {v[k].tolist()} makes {what}; "
            "split it into convex pieces (overlapping obstacles are allowed)."
        )
    # A strictly convex turn everywhere with total turning 2*pi; a star polygon turns 4*pi or more.
    ang = np.arctan2(cross, np.sum(e * en, axis=1))
    if np.sum(ang) > 2.0 * np.pi + 1e-6:
        _self_intersection(v, path)
        raise InputError(f"{path}: the polygon crosses itself (its edges wind around more than once).")
    return v


@dataclass(frozen=True, eq=False)
class World:
    """Convex static obstacles in ``dim`` dimensions, valid from construction.

    Parameters
    ----------
    dim : int
        2 or 3.
    obstacles : tuple of Circle, Sphere, Polygon or Box
        In order; column ``k`` of :meth:`signed_distance` is ``obstacles[k]``.
        Overlapping obstacles are allowed.
    walls : tuple of Wall
        Half-planes the robots stay in (a normal of any length is normalized).
    arena : Box or None
        A rectangle (box) the robots stay in: its ``2 dim`` inward walls.
    """

    dim: int
    obstacles: tuple = ()
    walls: tuple = ()
    arena: Box | None = None
    _arrays: tuple = field(init=False, repr=False, compare=False)
    _walls: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if isinstance(self.dim, bool) or self.dim not in (2, 3):
            raise InputError(f"The 'dim' of a World must be 2 or 3. Got {self.dim!r} instead.")
        obs = tuple(self.obstacles)
        for k, o in enumerate(obs):
            path = f"obstacles[{k}]"
            if not isinstance(o, (Circle, Sphere, Polygon, Box)):
                raise InputError(f"{path} must be a Circle, Sphere, Polygon or Box. Got {o!r}.")
            if o.dim != self.dim:
                raise InputError(f"{path} ({o.kind}) is {o.dim}-D but the world has dim {self.dim}.")
            if isinstance(o, (Circle, Sphere)):
                c = np.asarray(o.center, dtype=float)
                if c.shape != (self.dim,) or not np.all(np.isfinite(c)):
                    raise InputError(f"{path}.center must be {self.dim} finite numbers. Got {o.center!r}.")
                if not (math.isfinite(o.radius) and o.radius > 0):
                    raise InputError(f"{path}.radius must be positive and finite. Got {o.radius!r}.")
                obs = obs[:k] + (type(o)(_readonly(c), float(o.radius)),) + obs[k + 1 :]
            elif isinstance(o, Polygon):
                v = np.asarray(o.vertices, dtype=float)
                if v.ndim != 2 or v.shape[1] != 2 or not np.all(np.isfinite(v)):
                    raise InputError(f"{path}.vertices must be a list of finite [x, y] pairs.")
                obs = obs[:k] + (Polygon(_readonly(_check_polygon(v, path))),) + obs[k + 1 :]
            else:
                lo = np.asarray(o.lo, dtype=float)
                hi = np.asarray(o.hi, dtype=float)
                if lo.shape != (self.dim,) or hi.shape != (self.dim,):
                    raise InputError(f"{path}: min and max must each have {self.dim} coordinates.")
                if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
                    raise InputError(f"{path}: min and max must be finite.")
                if np.any(hi <= lo):
                    a = int(np.argmax(hi <= lo))
                    raise InputError(
                        f"{path}: max must exceed min on every axis; "
                        f"axis {a} has min {float(lo[a])!r} >= max {float(hi[a])!r}."
                    )
                obs = obs[:k] + (Box(_readonly(lo), _readonly(hi)),) + obs[k + 1 :]
        object.__setattr__(self, "obstacles", obs)
        walls = []
        for k, w in enumerate(tuple(self.walls)):
            path = f"walls[{k}]"
            if not isinstance(w, Wall):
                raise InputError(f"{path} must be a Wall. Got {w!r}.")
            nrm = np.asarray(w.normal, dtype=float)
            off = float(w.offset)
            if nrm.shape != (self.dim,) or not np.all(np.isfinite(nrm)) or not math.isfinite(off):
                raise InputError(f"{path}: normal must be {self.dim} finite numbers and offset finite.")
            ln = float(np.linalg.norm(nrm))
            if ln == 0.0:
                raise InputError(f"{path}.normal must be non-zero. Got {w.normal!r}.")
            walls.append(Wall(_readonly(nrm / ln), off / ln))
        object.__setattr__(self, "walls", tuple(walls))
        if self.arena is not None:
            a = self.arena
            if not isinstance(a, Box) or a.dim != self.dim:
                raise InputError(f"arena must be a {self.dim}-D Box. Got {a!r}.")
            lo, hi = np.asarray(a.lo, dtype=float), np.asarray(a.hi, dtype=float)
            if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
                raise InputError(f"arena: max must exceed min on every axis, both finite. Got {a!r}.")
            object.__setattr__(self, "arena", Box(_readonly(lo), _readonly(hi)))
        object.__setattr__(self, "_arrays", self._build_arrays())
        object.__setattr__(self, "_walls", self._build_walls())

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_dict(cls, data, *, where: str = "world") -> World:
        """Build a world from a mapping ``{dim: 2|3, obstacles: [...]}`` (the YAML schema).

        Raises
        ------
        InputError
            Naming the key path (``obstacles[2].center[1]``) and what was wrong.
        """
        if not isinstance(data, dict):
            raise InputError(f"{where} must be a mapping with keys 'dim' and 'obstacles'. Got {data!r}.")
        unknown = sorted(map(str, set(data) - {"dim", "obstacles", "walls", "arena"}))
        if unknown:
            raise InputError(
                f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; "
                "allowed: dim, obstacles, walls, arena."
            )
        if "dim" not in data:
            raise InputError(f"{where}: missing key 'dim' (2 or 3).")
        dim = data["dim"]
        if isinstance(dim, str) and dim.strip() in ("2", "3"):
            dim = int(dim.strip())
        if isinstance(dim, bool) or dim not in (2, 3):
            raise InputError(f"{where}.dim must be 2 or 3. Got {dim!r} instead.")
        raw = data.get("obstacles") or []
        if not isinstance(raw, list):
            raise InputError(f"{where}.obstacles must be a list. Got {type(raw).__name__} {raw!r} instead.")
        walls = data.get("walls") or []
        if not isinstance(walls, list):
            raise InputError(f"{where}.walls must be a list. Got {type(walls).__name__} {walls!r} instead.")
        arena = data.get("arena")
        if arena is not None:
            arena = _parse_obstacle(
                {"type": "box", **arena} if isinstance(arena, dict) else arena, f"{where}.arena", dim
            )
        return cls(
            int(dim),
            tuple(_parse_obstacle(o, f"{where}.obstacles[{k}]", dim) for k, o in enumerate(raw)),
            tuple(_parse_wall(w, f"{where}.walls[{k}]", dim) for k, w in enumerate(walls)),
            arena,
        )

    @classmethod
    def from_file(cls, path) -> World:
        """Read a world from a YAML file (schema in the module docstring and docs/safety.md)."""
        from ._yaml import read_yaml_file

        where = f"world file {str(Path(path))!r}"
        return cls.from_dict(read_yaml_file(path, where), where=where)

    def to_dict(self) -> dict:
        """The YAML mapping of this world (inverse of :meth:`from_dict`)."""
        out = []
        for o in self.obstacles:
            if isinstance(o, (Circle, Sphere)):
                out.append({"type": o.kind, "center": o.center.tolist(), "radius": o.radius})
            elif isinstance(o, Polygon):
                out.append({"type": "polygon", "vertices": o.vertices.tolist()})
            else:
                out.append({"type": "box", "min": o.lo.tolist(), "max": o.hi.tolist()})
        d = {"dim": self.dim, "obstacles": out}
        if self.walls:
            d["walls"] = [{"normal": w.normal.tolist(), "offset": w.offset} for w in self.walls]
        if self.arena is not None:
            d["arena"] = {"min": self.arena.lo.tolist(), "max": self.arena.hi.tolist()}
        return d

    # ------------------------------------------------------------------ arrays for kernels
    def _build_arrays(self):
        d = self.dim
        balls = [np.r_[o.center, o.radius] for o in self.obstacles if isinstance(o, (Circle, Sphere))]
        boxes = [np.stack([o.lo, o.hi]) for o in self.obstacles if isinstance(o, Box)]
        polys = [o.vertices for o in self.obstacles if isinstance(o, Polygon)]
        m = max((len(v) for v in polys), default=1)
        parr = np.zeros((len(polys), m, 2))
        for k, v in enumerate(polys):
            parr[k, : len(v)] = v
        arrays = (
            np.array(balls, dtype=float).reshape(len(balls), d + 1),
            np.array(boxes, dtype=float).reshape(len(boxes), 2, d),
            parr,
            np.array([len(v) for v in polys], dtype=np.int64),
        )
        for a in arrays:
            a.setflags(write=False)
        return arrays

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The obstacles as the plain arrays of :func:`newtonform.safety.cbf_filter_trial`.

        Returns
        -------
        balls : (n_balls, dim + 1)
            Circles or spheres ``[c_1, ..., c_dim, r]``.
        boxes : (n_boxes, 2, dim)
            ``[lo, hi]``.
        polygons : (n_polygons, max_vertices, 2)
            Counter-clockwise vertices, zero-padded.
        counts : (n_polygons,) int64
            Vertices of each polygon.

        Notes
        -----
        The order within each array is the file order of that type (read-only arrays).
        """
        return self._arrays

    def _build_walls(self):
        d = self.dim
        rows = []
        if self.arena is not None:
            for c in range(d):
                e = np.zeros(d)
                e[c] = -1.0
                rows.append(np.r_[e, -self.arena.lo[c]])
                e = np.zeros(d)
                e[c] = 1.0
                rows.append(np.r_[e, self.arena.hi[c]])
        rows += [np.r_[w.normal, w.offset] for w in self.walls]
        out = np.array(rows, dtype=float).reshape(len(rows), d + 1)
        out.setflags(write=False)
        return out

    def wall_arrays(self) -> np.ndarray:
        """The walls as rows ``[n, c]`` ``(n_walls, dim + 1)``: unit ``n``, inside ``n . x <= c``.

        The arena's walls first (per axis: the ``min`` side, then the ``max`` side), then
        :attr:`walls` in order (read-only).
        """
        return self._walls

    @property
    def n_walls(self) -> int:
        """Walls counted by :meth:`wall_arrays` (an arena counts ``2 dim``)."""
        return int(self._walls.shape[0])

    def wall_distance(self, points) -> np.ndarray:
        """Signed distance of each point to each wall, positive inside: ``(..., n_walls)``."""
        p = self._points(points, "points")
        w = self._walls
        return w[:, -1] - p @ w[:, :-1].T

    @property
    def n_obstacles(self) -> int:
        return len(self.obstacles)

    def fingerprint(self) -> str:
        """SHA-256 of the obstacles' geometry (dimension and kernel arrays): what results depend on."""
        import hashlib

        h = hashlib.sha256(str(self.dim).encode())
        arrays = self._arrays + ((self._walls,) if self._walls.shape[0] else ())
        for a in arrays:
            a = np.ascontiguousarray(a)
            h.update(str((a.dtype.str, a.shape)).encode())
            h.update(a.tobytes())
        return h.hexdigest()

    # ------------------------------------------------------------------ geometry
    def _points(self, points, name: str) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        if p.ndim < 1 or p.shape[-1] != self.dim:
            raise InputError(
                f"The '{name}' parameter must have shape (..., {self.dim}). Got shape {p.shape} instead."
            )
        if not np.all(np.isfinite(p)):
            raise InputError(f"The '{name}' parameter must be finite.")
        return p

    def signed_distance(self, points, *, return_normal: bool = False):
        """Signed Euclidean distance of each point to each obstacle (negative inside).

        Parameters
        ----------
        points : (..., dim)
        return_normal : bool
            Also return the unit normal: the gradient of the signed distance, pointing
            from the nearest boundary point to the point (outward). Where the gradient
            is not unique (a circle's centre, a box's medial axis) it is a subgradient:
            ``e_1`` at a centre, the normal of the nearest face (lowest index on ties)
            inside a box or polygon.

        Returns
        -------
        distance : (..., n_obstacles)
        normal : (..., n_obstacles, dim), only with ``return_normal``
        """
        p = self._points(points, "points")
        lead = p.shape[:-1]
        q = p.reshape(-1, self.dim)
        s = np.empty((q.shape[0], self.n_obstacles))
        g = np.empty((q.shape[0], self.n_obstacles, self.dim))
        for k, o in enumerate(self.obstacles):
            if isinstance(o, (Circle, Sphere)):
                s[:, k], g[:, k] = _ball(q, o.center, o.radius)
            elif isinstance(o, Box):
                s[:, k], g[:, k] = _box(q, o.lo, o.hi)
            else:
                s[:, k], g[:, k] = _polygon(q, o.vertices)
        s = s.reshape(*lead, self.n_obstacles)
        if return_normal:
            return s, g.reshape(*lead, self.n_obstacles, self.dim)
        return s

    def contains(self, points) -> np.ndarray:
        """Whether each point lies in (or on the boundary of) some obstacle: ``(...,)`` bool."""
        s = self.signed_distance(points)
        if self.n_obstacles == 0:
            return np.zeros(s.shape[:-1], dtype=bool)
        return np.any(s <= 0.0, axis=-1)

    def clearance(self, points) -> np.ndarray:
        """Smallest signed distance of each point to any obstacle, ``(...,)`` (``inf`` for no obstacle)."""
        s = self.signed_distance(points)
        if self.n_obstacles == 0:
            return np.full(s.shape[:-1], np.inf)
        return np.min(s, axis=-1)

    def check_starts(self, positions, robot_radius: float) -> None:
        """Raise InputError naming every robot whose disc (ball) overlaps an obstacle.

        Parameters
        ----------
        positions : (n_robots, dim)
        robot_radius : float
            A robot at signed distance ``< robot_radius`` from an obstacle overlaps it
            (touching is allowed).
        """
        p = self._points(positions, "positions")
        if p.ndim != 2:
            raise InputError(
                f"The 'positions' parameter must have shape (n_robots, {self.dim}). Got {p.shape}."
            )
        r = _number(robot_radius, "The 'robot_radius' parameter of check_starts")
        if r < 0:
            raise InputError(
                f"The 'robot_radius' parameter of check_starts must be >= 0. Got {robot_radius!r}."
            )
        if self.n_obstacles == 0:
            return
        s = self.signed_distance(p)
        bad = np.flatnonzero(np.min(s, axis=1) < r)
        if bad.size:
            parts = []
            for i in bad[:10]:
                k = int(np.argmin(s[i]))
                parts.append(f"robot {int(i)} is at signed distance {s[i, k]:.6g} from obstacle {k}")
            more = f" (and {bad.size - 10} more)" if bad.size > 10 else ""
            raise InputError(
                f"{bad.size} start position(s) overlap an obstacle (robot radius {r:g}): robots "
                f"{', '.join(map(str, bad[:10].tolist()))}{more}; " + "; ".join(parts) + "."
            )

    def sample_free(
        self,
        n_robots: int,
        box,
        rng=None,
        robot_radius: float = 0.0,
        *,
        min_separation: float = 0.0,
        max_tries: int = 1000,
    ) -> np.ndarray:
        """Random start positions uniform in ``box`` whose robots do not overlap an obstacle.

        Each robot is drawn by rejection: up to ``max_tries`` uniform draws in the box
        until one has clearance ``>= robot_radius`` from every obstacle (and distance
        ``>= min_separation`` from the robots already placed).

        Parameters
        ----------
        n_robots : int
        box : (2, dim) array-like
            ``[lo, hi]`` corners of the sampling box.
        rng : None, int or numpy.random.Generator
        robot_radius : float
        min_separation : float, keyword-only
            Minimum distance between robot centres (e.g. ``2 * robot_radius + margin``).
        max_tries : int, keyword-only

        Returns
        -------
        positions : (n_robots, dim)

        Raises
        ------
        InputError
            When a robot cannot be placed in ``max_tries`` draws: the free space is too small.
        """
        if isinstance(n_robots, bool) or not isinstance(n_robots, (int, np.integer)) or n_robots < 0:
            raise InputError(
                f"The 'n_robots' parameter of sample_free must be an int >= 0. Got {n_robots!r}."
            )
        b = np.asarray(box, dtype=float)
        if b.shape != (2, self.dim) or not np.all(np.isfinite(b)) or np.any(b[1] <= b[0]):
            raise InputError(
                f"The 'box' parameter of sample_free must be [lo, hi] of shape (2, {self.dim}) with hi > lo. "
                f"Got {np.asarray(box).tolist()!r}."
            )
        r = _number(robot_radius, "The 'robot_radius' parameter of sample_free")
        sep = _number(min_separation, "The 'min_separation' parameter of sample_free")
        if r < 0 or sep < 0:
            raise InputError(
                f"sample_free needs robot_radius >= 0 and min_separation >= 0. Got {r!r}, {sep!r}."
            )
        rng = np.random.default_rng(rng)
        out = np.empty((n_robots, self.dim))
        for i in range(n_robots):
            for _ in range(max_tries):
                x = rng.uniform(b[0], b[1])
                ok = self.n_obstacles == 0 or float(np.min(self.signed_distance(x))) >= r
                if ok and i and sep > 0:
                    ok = float(np.min(np.linalg.norm(out[:i] - x, axis=1))) >= sep
                if ok:
                    out[i] = x
                    break
            else:
                raise InputError(
                    f"sample_free could not place robot {i} of {n_robots} in {max_tries} draws: "
                    f"the free space of the box {b.tolist()} (robot radius {r:g}, min separation {sep:g}) "
                    "is too small; "
                    "enlarge the box, remove obstacles or place fewer robots."
                )
        return out


def _parse_obstacle(o, path: str, dim: int):
    if not isinstance(o, dict):
        raise InputError(f"{path} must be a mapping with a 'type' key. Got {o!r}.")
    kind = o.get("type")
    if kind not in _KEYS:
        raise InputError(f"{path}.type must be one of {', '.join(map(repr, _KEYS))}. Got {kind!r}.")
    if dim not in _DIMS[kind]:
        raise InputError(f"{path}: a {kind} is not allowed in a {dim}-D world.")
    keys = _KEYS[kind]
    unknown = sorted(map(str, set(o) - set(keys) - {"type"}))
    if unknown:
        raise InputError(
            f"{path}: unknown key(s) {', '.join(map(repr, unknown))} for a {kind}; "
            f"allowed: {', '.join(keys)}."
        )
    for key in keys:
        if key not in o:
            raise InputError(f"{path}: missing key {key!r} for a {kind}.")
    if kind in ("circle", "sphere"):
        c = _vector(o["center"], f"{path}.center", dim)
        r = _number(o["radius"], f"{path}.radius")
        if r <= 0:
            raise InputError(f"{path}.radius must be positive. Got {r!r}.")
        return (Circle if kind == "circle" else Sphere)(c, r)
    if kind == "box":
        return Box(_vector(o["min"], f"{path}.min", dim), _vector(o["max"], f"{path}.max", dim))
    vs = o["vertices"]
    if not isinstance(vs, list):
        raise InputError(f"{path}.vertices must be a list of [x, y] pairs. Got {vs!r}.")
    v = np.array([_vector(p, f"{path}.vertices[{k}]", 2) for k, p in enumerate(vs)]).reshape(-1, 2)
    return Polygon(_check_polygon(v, path))


def _parse_wall(w, path: str, dim: int) -> Wall:
    if not isinstance(w, dict):
        raise InputError(f"{path} must be a mapping with keys 'normal' and 'offset'. Got {w!r}.")
    unknown = sorted(map(str, set(w) - {"normal", "offset"}))
    if unknown:
        raise InputError(f"{path}: unknown key(s) {', '.join(map(repr, unknown))}; allowed: normal, offset.")
    for key in ("normal", "offset"):
        if key not in w:
            raise InputError(f"{path}: missing key {key!r}.")
    return Wall(_vector(w["normal"], f"{path}.normal", dim), _number(w["offset"], f"{path}.offset"))


# ---------------------------------------------------------------------- NumPy geometry
def _ball(q, c, r):
    v = q - c
    n = np.linalg.norm(v, axis=1)
    g = np.zeros_like(q)
    g[:, 0] = 1.0
    pos = n > 0
    g[pos] = v[pos] / n[pos, None]
    return n - r, g


def _box(q, lo, hi):
    c = np.clip(q, lo, hi)
    v = q - c
    out = np.linalg.norm(v, axis=1)
    faces = np.concatenate([lo - q, q - hi], axis=1)  # (m, 2 dim), <= 0 inside
    k = np.argmax(faces, axis=1)
    inside = out == 0
    s = np.where(inside, faces[np.arange(len(q)), k], out)
    g = np.zeros_like(q)
    d = q.shape[1]
    g[np.arange(len(q)), k % d] = np.where(k < d, -1.0, 1.0)
    g[~inside] = v[~inside] / out[~inside, None]
    return s, g


def _polygon(q, v):
    e = np.roll(v, -1, axis=0) - v
    ln = np.linalg.norm(e, axis=1)
    nrm = np.stack([e[:, 1], -e[:, 0]], axis=1) / ln[:, None]  # outward for counter-clockwise
    rel = q[:, None, :] - v[None]  # (m, k, 2)
    faces = np.einsum("mkc,kc->mk", rel, nrm)
    inside = np.all(faces <= 0, axis=1)
    t = np.clip(np.einsum("mkc,kc->mk", rel, e) / (ln * ln), 0.0, 1.0)
    diff = rel - t[..., None] * e[None]
    dist = np.linalg.norm(diff, axis=2)
    j = np.argmin(dist, axis=1)
    idx = np.arange(len(q))
    dmin = dist[idx, j]
    kf = np.argmax(faces, axis=1)
    s = np.where(inside, faces[idx, kf], dmin)
    g = nrm[kf].copy()
    out = ~inside
    g[out] = diff[idx[out], j[out]] / dmin[out, None]
    return s, g
