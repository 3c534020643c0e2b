"""Formation specifications: desired inter-robot distances ``d_ij``.

A :class:`Formation` holds the desired distance matrix of ``n_robots`` robots in
``dim`` dimensions, the graph of pairs that are controlled (complete by default,
as in the paper) and a template: one configuration of points that realizes the
distances (the given points, or classical multidimensional scaling of the given
matrix). It is immutable and validated at construction.

A formation built from points can skip the distance matrix
(``distance_storage="template"``): its ``distances`` is then a
:class:`TemplateDistances`, which holds only the points and computes distances
when read, and the compiled kernels compute ``d_ij`` pair by pair. That keeps a
formation of ``n_robots`` robots at O(n_robots dim) memory besides its adjacency
(a 20,000-robot matrix alone would take 3.2 GB in float64).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ._tolerances import MAX_COORDINATE
from .adjacency import DENSE_ADJACENCY_MAX, EdgeAdjacency
from .exceptions import FormationError, InputError

__all__ = [
    "Formation",
    "REALIZE_RTOL",
    "DISTANCE_STORAGES",
    "STORAGE_CHOICES",
    "resolve_storage",
    "TemplateDistances",
    "pairwise_distances",
    "classical_mds",
    "check_formation_size",
]

#: Relative tolerance of the realizability test (classical MDS eigenvalues and the
#: reconstruction of the distances), relative to the largest distance.
REALIZE_RTOL = 1e-6

#: How a formation built from points holds its desired distances: a dense
#: ``(n, n)`` float64 matrix, or only the template (distances computed when read).
DISTANCE_STORAGES = ("matrix", "template")

#: What a user may ask for: a storage of DISTANCE_STORAGES, or ``"auto"`` (:func:`resolve_storage`).
STORAGE_CHOICES = ("auto", *DISTANCE_STORAGES)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float if a.dtype != bool else bool, copy=True)
    a.flags.writeable = False
    return a


def pairwise_distances(points: np.ndarray) -> np.ndarray:
    """Euclidean distance matrix of ``points`` (shape ``(n, dim)``) -> ``(n, n)``.

    Exact differences for up to 2048 points; the Gram-matrix form (no
    ``(n, n, dim)`` temporary) above that.
    """
    points = np.asarray(points, dtype=float)
    if len(points) <= 2048:
        diff = points[:, None, :] - points[None, :, :]
        return np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    gram = points @ points.T
    sq = np.diag(gram)
    d = np.sqrt(np.maximum(sq[:, None] + sq[None, :] - 2.0 * gram, 0.0))
    np.fill_diagonal(d, 0.0)
    return d


class TemplateDistances:
    """The desired-distance matrix of a template-defined formation, computed when read.

    It is ``Formation.distances`` for formations built with
    ``Formation.from_points(..., distance_storage="template")``. It stores only the
    points (O(n dim) memory); ``d_ij = ||p_i - p_j||`` with exact differences.
    It reads like the read-only ``(n, n)`` array it stands for: ``d[i]`` (one row),
    ``d[i, j]``, ``d.max()``, ``len(d)``, ``d.shape``, and ``np.asarray(d)``, any
    other index or arithmetic with arrays, which build the whole matrix. The
    compiled kernels never build it.

    Parameters
    ----------
    points : ndarray, shape (n, dim)
    """

    ndim = 2
    dtype = np.dtype(np.float64)

    def __init__(self, points):
        self.points = _readonly(np.asarray(points, dtype=float))
        self._range: tuple[float, float] | None = None

    @property
    def shape(self) -> tuple[int, int]:
        n = self.points.shape[0]
        return (n, n)

    @property
    def size(self) -> int:
        return self.shape[0] ** 2

    def __len__(self) -> int:
        return self.shape[0]

    def rows(self, start: int, stop: int) -> np.ndarray:
        """Rows ``start:stop`` of the matrix, shape ``(stop - start, n)``."""
        from ._points import distance_rows

        return distance_rows(self.points, start, stop)

    def range(self) -> tuple[float, float]:
        """Smallest and largest distance between two different points."""
        if self._range is None:
            from ._points import distance_range

            self._range = distance_range(self.points)
        return self._range

    def max(self) -> float:
        """The largest entry (the largest distance between two points)."""
        return self.range()[1]

    def __getitem__(self, key):
        n = self.shape[0]
        if isinstance(key, (int, np.integer)) and -n <= key < n:
            i = int(key) % n
            return self.rows(i, i + 1)[0]
        if (
            isinstance(key, tuple)
            and len(key) == 2
            and all(isinstance(k, (int, np.integer)) and -n <= k < n for k in key)
        ):
            i, j = (int(k) % n for k in key)
            s = 0.0
            for c in self.points[i] - self.points[j]:
                s += float(c) * float(c)
            return float(np.sqrt(s))
        return self.__array__()[key]

    def __array__(self, dtype=None, copy=None):
        out = self.rows(0, self.shape[0])
        out.flags.writeable = False
        return out if dtype is None else out.astype(dtype)

    def __repr__(self) -> str:
        return f"TemplateDistances(n={self.shape[0]}, dim={self.points.shape[1]})"


def check_formation_size(
    n_robots: int,
    dim: int,
    what: str = "a formation",
    distance_storage: str = "matrix",
    *,
    dense_graph: bool = True,
) -> None:
    """Refuse a formation whose arrays would not fit in the memory available now.

    A formation stores its ``(n_robots, dim)`` template, the ``(n_robots, n_robots)``
    adjacency unless ``dense_graph`` is False (an edge list, see
    :mod:`newtonform.adjacency`), and with ``distance_storage="matrix"`` the distance
    matrix; building them needs about ``n_robots * (9 n_robots + 32 dim)`` bytes
    (``n_robots * (n_robots + 32 dim)`` with template storage, ``32 dim n_robots``
    with template storage and an edge list).
    """
    from ._memory import check_fits

    per_pair = (0.0 if distance_storage == "template" else 8.0) + (1.0 if dense_graph else 0.0)
    check_fits(
        float(n_robots) * (per_pair * n_robots + 32.0 * dim),
        f"{what} with {n_robots} robots in {dim} dimension(s)",
        "use fewer robots or dimensions"
        + ("" if distance_storage == "template" else ", or template distance storage"),
    )


def resolve_storage(distance_storage: str, from_points: bool = True) -> str:
    """``"matrix"`` or ``"template"`` for a requested storage (one of :data:`STORAGE_CHOICES`).

    ``"auto"`` is ``"template"`` for a formation given by points (its template is exact)
    and ``"matrix"`` for one given by a distance matrix, whose template is only a fit.
    """
    if distance_storage not in STORAGE_CHOICES:
        raise FormationError(
            f"distance_storage must be one of {', '.join(map(repr, STORAGE_CHOICES))}; "
            f"got {distance_storage!r}"
        )
    if distance_storage == "auto":
        return "template" if from_points else "matrix"
    if distance_storage == "template" and not from_points:
        raise FormationError(
            "template distance storage needs a formation given by points: one given by a distance "
            "matrix has only a fitted template (use matrix storage)"
        )
    return distance_storage


def classical_mds(distances: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """Classical MDS embedding of ``distances`` in ``dim`` dimensions.

    Returns
    -------
    points : ndarray, shape (n, dim)
        Centered configuration whose distances approximate ``distances``.
    eigenvalues : ndarray, shape (n,)
        Eigenvalues of the double-centered Gram matrix, descending.
    """
    n = distances.shape[0]
    j = np.eye(n) - 1.0 / n
    b = -0.5 * j @ (distances**2) @ j
    w, v = np.linalg.eigh((b + b.T) / 2)
    order = np.argsort(w)[::-1]
    w, v = w[order], v[:, order]
    pts = v[:, :dim] * np.sqrt(np.maximum(w[:dim], 0.0))
    if pts.shape[1] < dim:
        pts = np.hstack([pts, np.zeros((n, dim - pts.shape[1]))])
    return pts, w


def _triangle_violation(d: np.ndarray):
    """First triple ``(i, j, k)`` with ``d_ik > d_ij + d_jk`` (beyond tolerance), or None."""
    n = d.shape[0]
    tol = REALIZE_RTOL * max(float(d.max()), 1.0)
    for j in range(n):
        excess = d - (d[:, j][:, None] + d[j, :][None, :])
        i, k = np.unravel_index(np.argmax(excess), excess.shape)
        if excess[i, k] > tol:
            return int(i), int(j), int(k)
    return None


@dataclasses.dataclass(frozen=True, eq=False)
class Formation:
    """Desired distances of a formation, validated at construction.

    Use :meth:`from_points`, :meth:`from_distances`, :meth:`from_file` or
    :func:`newtonform.get_formation` rather than the constructor.

    Attributes
    ----------
    distances : ndarray, shape (n_robots, n_robots)
        Desired distances ``d_ij``; symmetric, zero diagonal, read-only.
    template : ndarray, shape (n_robots, dim)
        A configuration that realizes ``distances`` (robot ``i`` is row ``i``).
    adjacency : ndarray of bool, shape (n_robots, n_robots)
        ``adjacency[i, j]`` is True when robot ``i`` controls its distance to
        ``j``; symmetric, False diagonal. All True off the diagonal by default.
    name : str
    robot_radius : float, default 0
        The radius of every robot (a disc in 2-D, a ball in 3-D). Two robots
        collide when their centres are closer than ``2 robot_radius``; a formation
        whose desired distance ``d_ij`` of some pair is below ``2 robot_radius``
        is refused (its robots could not reach it without overlapping). 0: points.
    """

    distances: np.ndarray
    template: np.ndarray
    adjacency: np.ndarray
    name: str = "formation"
    robot_radius: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "template", _readonly(np.asarray(self.template)))
        if not isinstance(self.adjacency, EdgeAdjacency):
            object.__setattr__(self, "adjacency", _readonly(np.asarray(self.adjacency)))
        if not isinstance(self.distances, TemplateDistances):
            object.__setattr__(self, "distances", _readonly(np.asarray(self.distances)))
        elif not np.array_equal(self.distances.points, self.template):
            raise FormationError("a formation with TemplateDistances must use their points as its template")
        object.__setattr__(self, "robot_radius", self._check_radius(self.robot_radius))

    def _check_radius(self, radius) -> float:
        """``radius`` as a float, or FormationError naming the first pair whose ``d_ij < 2 radius``."""
        if isinstance(radius, bool) or not isinstance(radius, (int, float, np.integer, np.floating)):
            raise FormationError(f"robot_radius must be a number >= 0; got {radius!r}")
        r = float(radius)
        if not (np.isfinite(r) and r >= 0.0):
            raise FormationError(f"robot_radius must be a finite number >= 0; got {radius!r}")
        if r == 0.0:
            return r
        if isinstance(self.distances, TemplateDistances):
            low = self.distances.range()[0]
            if low >= 2.0 * r:
                return r
            from ._points import first_pair_within

            i, j = first_pair_within(self.distances.points, 2.0 * r * (1 - 1e-15))
            dij = float(np.linalg.norm(self.template[i] - self.template[j]))
        else:
            d = np.asarray(self.distances)
            close = np.argwhere((d < 2.0 * r) & ~np.eye(d.shape[0], dtype=bool))
            if not len(close):
                return r
            i, j = (int(v) for v in close[0])
            dij = float(d[i, j])
        raise FormationError(
            f"robot_radius {r:g} is too large for formation {self.name!r}: robots {i} and {j} should "
            f"be {dij:.6g} apart, less than twice the radius ({2 * r:.6g}), so they would overlap; "
            f"use a radius of at most {dij / 2:.6g}"
        )

    # -- constructors -------------------------------------------------------------
    @classmethod
    def from_points(
        cls, points, *, name: str = "formation", edges=None, distance_storage: str = "matrix"
    ) -> Formation:
        """Formation whose desired distances are those between template ``points``.

        Parameters
        ----------
        points : array_like, shape (n_robots, dim)
            Template positions, robot ``i`` at row ``i``; ``n_robots >= 2``,
            ``dim >= 1``; no two points may coincide.
        name : str
        edges : sequence of (int, int), optional
            Pairs whose distance is controlled; the complete graph if omitted.
        distance_storage : {"matrix", "template"}, default "matrix"
            ``"matrix"`` stores the ``(n_robots, n_robots)`` distance matrix;
            ``"template"`` stores only the points (``distances`` is then a
            :class:`TemplateDistances`), for formations too large for the matrix.
        """
        if distance_storage not in DISTANCE_STORAGES:
            raise FormationError(
                f"distance_storage must be one of {', '.join(map(repr, DISTANCE_STORAGES))}; "
                f"got {distance_storage!r}"
            )
        from ._validation import real_array

        try:
            pts = real_array(points, "points", "Formation.from_points")
        except InputError as exc:
            raise FormationError(str(exc)) from None
        if pts.ndim != 2 or pts.shape[0] < 2 or pts.shape[1] < 1:
            raise FormationError(
                f"formation points must be a list of at least 2 coordinate lists of equal "
                f"length (shape (n_robots, dim)); got shape {pts.shape}"
            )
        if not np.all(np.isfinite(pts)):
            r = int(np.argwhere(~np.isfinite(pts))[0, 0])
            raise FormationError(f"formation point of robot {r} is not finite: {pts[r].tolist()}")
        big = np.abs(pts).max(axis=1)
        if float(big.max()) > MAX_COORDINATE:
            r = int(np.argmax(big))
            raise FormationError(
                f"formation point of robot {r} has a coordinate of magnitude {float(big[r]):g}, beyond "
                f"the limit {MAX_COORDINATE:g} (the distances between such points overflow)"
            )
        check_formation_size(
            pts.shape[0],
            pts.shape[1],
            distance_storage=distance_storage,
            dense_graph=edges is None or pts.shape[0] <= DENSE_ADJACENCY_MAX,
        )
        if distance_storage == "template":
            from ._points import first_pair_within

            d = TemplateDistances(pts)
            low, high = d.range()
            threshold = 1e-9 * max(high, 1e-300)
            pair = first_pair_within(pts, threshold) if low <= threshold else None
        else:
            d = pairwise_distances(pts)
            scale = max(float(d.max()), 1e-300)
            close = np.argwhere((d <= 1e-9 * scale) & ~np.eye(len(pts), dtype=bool))
            pair = tuple(close[0]) if len(close) else None
        if pair is not None:
            i, j = pair
            raise FormationError(
                f"formation points of robots {i} and {j} coincide at {pts[i].tolist()}: "
                "desired distances must be positive"
            )
        adj = cls._adjacency(len(pts), edges)
        return cls(distances=d, template=pts, adjacency=adj, name=name)

    @classmethod
    def from_distances(cls, distances, *, dim: int = 2, name: str = "formation", edges=None) -> Formation:
        """Formation from a desired distance matrix, checked realizable in ``dim``.

        Parameters
        ----------
        distances : array_like, shape (n_robots, n_robots)
            Square, symmetric, finite, zero diagonal, positive off the diagonal.
        dim : int
            Dimension of the space the robots move in.
        name : str
        edges : sequence of (int, int), optional
            Pairs whose distance is controlled; the complete graph if omitted.

        Raises
        ------
        FormationError
            Naming the offending entries: non-square, asymmetric, non-zero diagonal,
            non-finite or non-positive entries, a violated triangle inequality, or a
            matrix that needs more than ``dim`` dimensions (classical MDS).
        """
        from ._validation import real_array

        try:
            d = real_array(distances, "distances", "Formation.from_distances")
        except InputError as exc:
            raise FormationError(str(exc)) from None
        if d.ndim != 2 or d.shape[0] != d.shape[1]:
            raise FormationError(f"distances must be a square matrix; got shape {d.shape}")
        n = d.shape[0]
        if n < 2:
            raise FormationError(f"a formation needs at least 2 robots; got {n}")
        if isinstance(dim, bool) or not isinstance(dim, (int, np.integer)) or dim < 1:
            raise FormationError(f"dim must be a positive int; got {dim!r}")
        if not np.all(np.isfinite(d)):
            i, j = np.argwhere(~np.isfinite(d))[0]
            raise FormationError(f"distance d[{i}][{j}] is not finite: {float(d[i, j])!r}")
        if float(np.abs(d).max()) > MAX_COORDINATE:
            i, j = np.unravel_index(np.argmax(np.abs(d)), d.shape)
            raise FormationError(
                f"distance d[{i}][{j}] = {float(d[i, j]):g} is beyond the limit {MAX_COORDINATE:g} "
                "(the formation's arithmetic would overflow)"
            )
        check_formation_size(n, int(dim))
        diag = np.abs(np.diag(d))
        if np.any(diag != 0):
            i = int(np.argmax(diag))
            raise FormationError(f"distance d[{i}][{i}] must be 0 (zero diagonal); got {float(d[i, i])!r}")
        asym = np.abs(d - d.T)
        if np.any(asym > 1e-12 * max(float(np.abs(d).max()), 1.0)):
            i, j = np.unravel_index(np.argmax(asym), asym.shape)
            raise FormationError(
                f"distances must be symmetric: d[{i}][{j}] = {float(d[i, j])!r} but "
                f"d[{j}][{i}] = {float(d[j, i])!r}"
            )
        off = d + np.eye(n)
        if np.any(off <= 0):
            i, j = np.argwhere(off <= 0)[0]
            raise FormationError(
                f"distance d[{i}][{j}] must be positive off the diagonal; got {float(d[i, j])!r}"
            )
        d = (d + d.T) / 2
        tri = _triangle_violation(d)
        if tri is not None:
            i, j, k = tri
            raise FormationError(
                f"distances violate the triangle inequality for robots {i}, {j}, {k}: "
                f"d[{i}][{k}] = {d[i, k]:.6g} > d[{i}][{j}] + d[{j}][{k}] = "
                f"{d[i, j]:.6g} + {d[j, k]:.6g}"
            )
        pts, w = classical_mds(d, dim)
        scale = float(d.max())
        resid = np.abs(pairwise_distances(pts) - d)
        if resid.max() > REALIZE_RTOL * scale * 10:
            neg = w[w < 0]
            extra = w[dim:]
            i, j = np.unravel_index(np.argmax(resid), resid.shape)
            why = (
                f"the Gram matrix has {int(np.sum(extra > REALIZE_RTOL * scale**2))} significant "
                f"eigenvalue(s) beyond dimension {dim} (largest {extra.max():.4g})"
                if extra.size and extra.max() > -neg.min(initial=0.0)
                else f"the Gram matrix has a negative eigenvalue {neg.min(initial=0.0):.4g}"
            )
            raise FormationError(
                f"distances are not realizable in {dim} dimensions: {why}; the best {dim}-D "
                f"fit misses d[{i}][{j}] = {d[i, j]:.6g} by {resid[i, j]:.3g}"
            )
        adj = cls._adjacency(n, edges)
        return cls(distances=d, template=pts, adjacency=adj, name=name)

    @classmethod
    def from_file(cls, path, *, distance_storage: str = "matrix") -> Formation:
        """Read a formation from a YAML file (schema in ``docs/formation-files.md``).

        ``distance_storage`` is ``"matrix"``, ``"template"`` (files with ``points``) or
        ``"auto"`` (template for ``points``, matrix for ``distances``; :func:`resolve_storage`).
        """
        return _read_formation_file(Path(path), distance_storage)

    @staticmethod
    def _adjacency(n: int, edges):
        """The graph of ``edges`` (None: complete): a dense ``(n, n)`` bool matrix, or an
        :class:`~newtonform.adjacency.EdgeAdjacency` above ``DENSE_ADJACENCY_MAX`` robots."""
        if edges is None:
            return ~np.eye(n, dtype=bool)
        try:
            return Formation._edge_adjacency(n, edges)
        except FormationError as exc:
            exc.key = "edges"  # a formation file names this key in the error
            raise

    @staticmethod
    def _edge_adjacency(n: int, edges):
        if isinstance(edges, (str, bytes, dict)) or not hasattr(edges, "__iter__"):
            raise FormationError(f"edges must be a list of [i, j] robot index pairs; got {edges!r}")
        pairs = []
        for e in edges:
            if isinstance(e, (str, bytes, dict)) or not hasattr(e, "__len__") or len(e) != 2:
                raise FormationError(f"edge {e!r} must be a pair [i, j] of robot indices")
            for v in e:
                if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
                    raise FormationError(
                        f"edge {list(e)!r}: robot index {v!r} must be a whole number in 0..{n - 1}"
                    )
            i, j = int(e[0]), int(e[1])
            if not (0 <= i < n and 0 <= j < n):
                raise FormationError(f"edge {[i, j]}: robot indices must be in 0..{n - 1}")
            if i == j:
                raise FormationError(f"edge {[i, j]} joins robot {i} to itself: an edge needs two robots")
            pairs.append((i, j))
        e = np.array(pairs, dtype=np.int64).reshape(-1, 2)
        e = np.unique(np.sort(e, axis=1), axis=0)
        degree = np.bincount(e.ravel(), minlength=n)
        lonely = np.flatnonzero(degree == 0)
        if len(lonely):
            raise FormationError(f"robot {int(lonely[0])} has no edge: every robot needs a neighbour")
        if n > DENSE_ADJACENCY_MAX:
            return EdgeAdjacency(n, e)
        adj = np.zeros((n, n), dtype=bool)
        adj[e[:, 0], e[:, 1]] = adj[e[:, 1], e[:, 0]] = True
        return adj

    # -- properties ---------------------------------------------------------------
    @property
    def n_robots(self) -> int:
        return int(self.distances.shape[0])

    @property
    def dim(self) -> int:
        return int(self.template.shape[1])

    @property
    def distance_storage(self) -> str:
        """``"template"`` if ``distances`` is a :class:`TemplateDistances`, else ``"matrix"``."""
        return "template" if isinstance(self.distances, TemplateDistances) else "matrix"

    @property
    def is_complete(self) -> bool:
        return bool(self.adjacency.sum() == self.n_robots * (self.n_robots - 1))

    @property
    def edges(self) -> list[tuple[int, int]]:
        """Controlled pairs ``(i, j)`` with ``i < j``."""
        return [(int(i), int(j)) for i, j in self.edge_array()]

    def edge_array(self) -> np.ndarray:
        """Controlled pairs, int64 array ``(n_edges, 2)`` of sorted rows ``(i, j)`` with ``i < j``."""
        if isinstance(self.adjacency, EdgeAdjacency):
            return self.adjacency.edges
        i, j = np.nonzero(np.triu(self.adjacency))
        return np.column_stack([i, j]).astype(np.int64)

    def pair_distances(self, i, j) -> np.ndarray:
        """Desired distances ``d_ij`` of the pairs ``(i[e], j[e])``, shape of ``i``.

        Reads only those entries (template formations compute them, with exact
        differences, from the points), so it costs O(pairs) for any storage.
        """
        i = np.asarray(i, dtype=np.int64)
        j = np.asarray(j, dtype=np.int64)
        if isinstance(self.distances, TemplateDistances):
            diff = self.template[i] - self.template[j]
            return np.sqrt(np.einsum("...k,...k->...", diff, diff))
        return np.asarray(self.distances)[i, j]

    def edge_distances(self) -> np.ndarray:
        """Desired distances of :meth:`edge_array`'s pairs, shape ``(n_edges,)``."""
        e = self.edge_array()
        return self.pair_distances(e[:, 0], e[:, 1])

    def distinct_distances(self, decimals: int = 9) -> np.ndarray:
        """Sorted distinct desired distances over the controlled pairs."""
        return np.unique(np.round(self.edge_distances(), decimals))

    def with_edges(self, edges) -> Formation:
        """The same template and distances with the graph ``edges`` (None: complete), validated."""
        return dataclasses.replace(self, adjacency=self._adjacency(self.n_robots, edges))

    def __repr__(self) -> str:
        graph = "complete" if self.is_complete else f"{len(self.edges)} edges"
        return f"Formation(name={self.name!r}, n_robots={self.n_robots}, dim={self.dim}, {graph})"

    def with_name(self, name: str) -> Formation:
        return dataclasses.replace(self, name=name)

    def with_robot_radius(self, robot_radius: float) -> Formation:
        """The same formation with robots of radius ``robot_radius`` (validated like the constructor)."""
        if robot_radius == self.robot_radius:
            return self
        return dataclasses.replace(self, robot_radius=robot_radius)


_FORMATION_KEYS = {"name", "dim", "points", "distances", "edges", "robot_radius"}


def _read_formation_file(path, distance_storage: str = "matrix") -> Formation:
    """Read a formation from a YAML file (see :meth:`Formation.from_file`)."""
    from ._yaml import read_yaml_file

    path = Path(path)
    where = f"formation file {str(path)!r}"
    data = read_yaml_file(path, where, FormationError)
    return _formation_from_mapping(data, where, distance_storage, default_name=path.stem)


def _formation_from_mapping(
    data, where: str, distance_storage: str = "matrix", *, default_name: str
) -> Formation:
    """A formation from the parsed mapping of a formation file; errors start with ``where``."""
    if not isinstance(data, dict):
        raise FormationError(f"{where} must be a mapping with a 'points' or 'distances' key")
    unknown = set(data) - _FORMATION_KEYS
    if unknown:
        raise FormationError(
            f"{where}: unknown key(s) {', '.join(map(repr, sorted(map(str, unknown))))}; "
            f"allowed: {', '.join(sorted(_FORMATION_KEYS))}"
        )
    if ("points" in data) == ("distances" in data):
        raise FormationError(f"{where} needs exactly one of the keys 'points' and 'distances'")
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise FormationError(f"{where}, key 'name': must be a non-empty string; got {name!r}")
    edges = data.get("edges")
    radius = data.get("robot_radius", 0.0)
    if isinstance(radius, str):
        try:
            radius = float(radius.strip())
        except ValueError:
            pass
    if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not radius >= 0:
        raise FormationError(f"{where}, key 'robot_radius': must be a number >= 0; got {radius!r}")
    if "dim" in data:
        dim = _yaml_int(data["dim"], f"{where}, key 'dim'")
        if dim < 1:
            raise FormationError(f"{where}, key 'dim': must be a whole number >= 1; got {data['dim']!r}")
    else:
        dim = None
    try:
        storage = resolve_storage(distance_storage, from_points="points" in data)
        if "points" in data:
            f = Formation.from_points(
                _matrix(data["points"], where, "points"), name=name, edges=edges, distance_storage=storage
            )
            if dim is not None and dim != f.dim:
                raise FormationError(f"key 'dim' is {data['dim']!r} but the points have {f.dim} coordinates")
        else:
            f = Formation.from_distances(
                _matrix(data["distances"], where, "distances"), dim=dim or 2, name=name, edges=edges
            )
    except FormationError as exc:
        key = getattr(exc, "key", None) or ("points" if "points" in data else "distances")
        msg = str(exc)
        if msg.startswith(where):
            raise
        raise FormationError(f"{where}, key {key!r}: {msg}") from None
    try:
        return f.with_robot_radius(float(radius))
    except FormationError as exc:
        raise FormationError(f"{where}, key 'robot_radius': {exc}") from None


def _matrix(value, where: str, key: str) -> np.ndarray:
    if not isinstance(value, list) or not all(isinstance(r, list) for r in value):
        raise FormationError(f"{where}, key {key!r}: must be a list of lists of numbers")
    lengths = {len(r) for r in value}
    if len(lengths) > 1:
        raise FormationError(f"{where}, key {key!r}: rows have different lengths {sorted(lengths)}")
    return np.array(
        [
            [_yaml_number(v, f"{where}, key {key!r}: entry [{r}][{c}]") for c, v in enumerate(row)]
            for r, row in enumerate(value)
        ],
        dtype=float,
    ).reshape(len(value), len(value[0]) if value else 0)


def _yaml_number(v, what: str) -> float:
    """A YAML scalar as a float; numeric strings count (YAML 1.1 reads ``1e1`` as a string)."""
    if isinstance(v, str):
        try:
            return float(v.strip())
        except ValueError:
            raise FormationError(f"{what} is not a number: {v!r}") from None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise FormationError(f"{what} is not a number: {v!r}")
    return float(v)


def _yaml_int(v, what: str) -> int:
    """A YAML scalar as a whole number; integral numeric strings (``'3'``, ``'1e1'``) count."""
    x = _yaml_number(v, what)
    if not (np.isfinite(x) and x == int(x)):
        raise FormationError(f"{what} must be a whole number; got {v!r}")
    return int(x)
