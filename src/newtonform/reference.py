"""Reference paths of moving formations: where the formation's centre should be at step ``k``.

A :class:`ReferencePath` is a polyline of waypoints, read from a YAML file
(:meth:`ReferencePath.from_file`)::

    dim: 2
    waypoints: [[0, 5], [12, 5], [20, 9]]

followed at a constant ``formation_speed`` (distance per step) from its first
waypoint, or any function of the step ``k -> point`` (:meth:`ReferencePath.from_callable`).
The point of step ``k`` is at arc length ``min(formation_speed * k, length)``: the
reference stops at the last waypoint.

How robots follow it (the tracking rule, applied between the law and the safety
filter; :func:`tracking_moves`)::

    u_i(k) = cap_{lam_i}( s_i(k) + v(k) + g (r(k) - c(k)) )

with ``s_i`` the shape law's move, ``v(k) = r(k + 1) - r(k)`` the reference's own move,
``c(k)`` the robots' centroid, ``g`` the ``tracking_gain`` and
``cap_lam(w) = w min(1, lam / ||w||)``: the robot never moves more than its step size.
Every robot adds the same translation, which changes no pair distance, so the shape law
keeps the shape while the formation translates; the cap keeps the step bound of the law
(the safety filter's speed rows assume it). The centroid follows at the reference speed
only if ``formation_speed < lam``: the cap takes the rest.

Arrays: waypoints ``(n_waypoints, dim)``; reference points ``(n_steps + 1, dim)``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .exceptions import InputError

__all__ = ["ReferencePath", "tracking_moves"]


class ReferencePath:
    """A reference for the formation's centre: waypoints (a polyline) or a function of the step.

    Parameters
    ----------
    waypoints : array_like, shape (n_waypoints, dim), optional
        At least one point; consecutive repeats are allowed (they add no length).
    func : callable, optional
        ``func(k) -> (dim,)``, the reference point of step ``k``; instead of waypoints.
    dim : int, optional
        Needed with ``func``.
    name : str
        How results record the path (its file name, or the function's name).
    """

    def __init__(
        self, waypoints=None, *, func: Callable | None = None, dim: int | None = None, name: str = ""
    ):
        if (waypoints is None) == (func is None):
            raise InputError("a ReferencePath needs either waypoints or func")
        self.func = func
        if func is not None:
            if not callable(func):
                raise InputError(f"The 'func' of a ReferencePath must be callable. Got {func!r}.")
            if isinstance(dim, bool) or not isinstance(dim, int) or dim < 1:
                raise InputError(f"A ReferencePath from a function needs its dim (an int >= 1). Got {dim!r}.")
            self.waypoints = None
            self.dim = dim
            self.name = name or f"callable:{getattr(func, '__name__', 'path')}"
            return
        try:
            w = np.array(waypoints, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"waypoints must be a list of coordinate lists. Got {waypoints!r}.") from None
        if w.ndim != 2 or w.shape[0] < 1 or w.shape[1] < 1:
            raise InputError(f"waypoints must have shape (n_waypoints, dim). Got shape {w.shape}.")
        if not np.all(np.isfinite(w)):
            k = int(np.argwhere(~np.isfinite(w))[0, 0])
            raise InputError(f"waypoint {k} is not finite: {w[k].tolist()}")
        w.setflags(write=False)
        self.waypoints = w
        self.dim = int(w.shape[1])
        seg = np.linalg.norm(np.diff(w, axis=0), axis=1)
        self._cum = np.r_[0.0, np.cumsum(seg)]
        self.name = name or "waypoints"

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_file(cls, path) -> ReferencePath:
        """Read ``{dim: 2, waypoints: [[x, y], ...]}`` from a YAML file."""
        from ._yaml import read_yaml_file

        path = Path(path)
        where = f"path file {str(path)!r}"
        return cls.from_dict(read_yaml_file(path, where), where=where, name=str(path))

    @classmethod
    def from_dict(cls, data, *, where: str = "path", name: str = "waypoints") -> ReferencePath:
        """A path from the mapping of a path file, ``{dim: 2, waypoints: [[x, y], ...]}``.

        Parameters
        ----------
        data : mapping
            ``waypoints`` (a list of ``dim`` coordinates each) and optionally ``dim``.
        where : str
            How errors name the mapping (a file name, a scenario's key).
        name : str
            How results record the path.
        """
        if not isinstance(data, dict) or "waypoints" not in data:
            raise InputError(f"{where} must be a mapping with a 'waypoints' key (a list of points)")
        unknown = sorted(map(str, set(data) - {"dim", "waypoints"}))
        if unknown:
            raise InputError(
                f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; allowed: dim, waypoints"
            )
        raw = data["waypoints"]
        if not isinstance(raw, list) or not all(isinstance(p, list) for p in raw):
            raise InputError(f"{where}, key 'waypoints': must be a list of [x, y] lists. Got {raw!r}.")
        for k, p in enumerate(raw):
            for c, v in enumerate(p):
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise InputError(f"{where}, key 'waypoints': entry [{k}][{c}] is not a number: {v!r}")
        try:
            out = cls(raw, name=name)
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None
        if "dim" in data and data["dim"] != out.dim:
            raise InputError(
                f"{where}: key 'dim' is {data['dim']!r} but the waypoints have {out.dim} coordinates"
            )
        return out

    @classmethod
    def from_callable(cls, func: Callable, dim: int, *, name: str = "") -> ReferencePath:
        """A reference point ``func(k)`` for each step ``k`` (the speed is the function's)."""
        return cls(func=func, dim=dim, name=name)

    # ------------------------------------------------------------------ geometry
    @property
    def length(self) -> float:
        """Arc length of the polyline (inf for a function)."""
        return float(self._cum[-1]) if self.waypoints is not None else float("inf")

    def at_arclength(self, s) -> np.ndarray:
        """The polyline's point at arc length ``s`` (clipped to ``[0, length]``): ``(..., dim)``."""
        if self.waypoints is None:
            raise InputError("a ReferencePath from a function has no arc length")
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        w, cum = self.waypoints, self._cum
        if len(w) == 1 or self.length == 0.0:
            return np.broadcast_to(w[0], s.shape + (self.dim,)).copy()
        k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(w) - 2)
        seg = cum[k + 1] - cum[k]
        t = np.where(seg > 0, (s - cum[k]) / np.where(seg > 0, seg, 1.0), 0.0)
        return w[k] + t[..., None] * (w[k + 1] - w[k])

    def points(self, n_steps: int, speed: float) -> np.ndarray:
        """The reference point of every step ``0..n_steps``: ``(n_steps + 1, dim)``."""
        k = np.arange(n_steps + 1)
        if self.waypoints is None:
            out = np.array([np.asarray(self.func(int(i)), dtype=float) for i in k]).reshape(n_steps + 1, -1)
            if out.shape[1] != self.dim or not np.all(np.isfinite(out)):
                raise InputError(
                    f"the reference function {self.name!r} must return {self.dim} finite numbers per step"
                )
            return out
        return self.at_arclength(speed * k)

    def fingerprint(self) -> str:
        """SHA-256 of the waypoints (their geometry), or of the name for a function."""
        h = hashlib.sha256()
        if self.waypoints is None:
            h.update(self.name.encode())
        else:
            h.update(str(self.waypoints.shape).encode())
            h.update(np.ascontiguousarray(self.waypoints).tobytes())
        return h.hexdigest()

    def __repr__(self) -> str:
        if self.waypoints is None:
            return f"ReferencePath({self.name!r}, dim={self.dim})"
        return f"ReferencePath({self.name!r}, {len(self.waypoints)} waypoints, length={self.length:.4g})"


def tracking_moves(
    shape_moves: np.ndarray,
    positions: np.ndarray,
    step_sizes: np.ndarray,
    ref_now: np.ndarray,
    ref_next: np.ndarray,
    gain: float,
) -> np.ndarray:
    """The tracking rule of the module docstring for a batch.

    Parameters
    ----------
    shape_moves, positions : (n_trials, n_robots, dim)
    step_sizes : (n_trials, n_robots)
    ref_now, ref_next : (dim,)
        ``r(k)`` and ``r(k + 1)``.
    gain : float
        ``g >= 0``.

    Returns
    -------
    moves : (n_trials, n_robots, dim)
        Each of norm at most the robot's step size.
    """
    centroid = positions.mean(axis=1)  # (n_trials, dim)
    v = (ref_next - ref_now)[None] + gain * (ref_now[None] - centroid)
    w = shape_moves + v[:, None, :]
    norm = np.sqrt(np.einsum("tik,tik->ti", w, w))
    scale = np.where(norm > step_sizes, step_sizes / np.where(norm > 0, norm, 1.0), 1.0)
    return w * scale[..., None]
