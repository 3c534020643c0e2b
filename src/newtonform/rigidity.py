"""Rigidity of a formation's graph: does controlling the edge lengths fix the shape?

A formation controls the distances of the pairs in its graph. Those distances fix
the shape (up to translation, rotation and reflection) only if the graph is
*rigid* in ``dim`` dimensions, and fix it uniquely only if it is *globally rigid*;
a rigid graph that is not globally rigid also fits other, incongruent shapes
(a part flipped across a line, a "flip"), and robots may settle in one of them.

Tests, for ``n`` points ``p`` in ``d`` dimensions and ``m`` edges:

* **Rigidity matrix** ``R``, shape ``(m, n d)``: row ``e = (i, j)`` holds
  ``p_i - p_j`` in block ``i`` and ``p_j - p_i`` in block ``j``. ``R v`` is half the
  rate of change of the squared edge lengths under a velocity ``v``.
* **Infinitesimal rigidity** at ``p``: ``rank R = S(n, d)`` with
  ``S = d n - d (d + 1) / 2`` for ``n >= d + 1`` (``2n - 3`` in 2-D, ``3n - 6`` in
  3-D) and ``S = n (n - 1) / 2`` for ``n <= d + 1`` (the complete graph on points
  in general position). The rank counts the singular values above
  ``rtol`` times the largest (:data:`RANK_RTOL` by default).
* **Generic rigidity**: the same test at a random (generic) realization, so that a
  special template (collinear points, K3,3 on a conic) does not hide that the
  graph is rigid elsewhere. Rank only drops at special positions, so the larger
  rank of two seeded random realizations is used.
* **Global rigidity** (Connelly; Gortler, Healy and Thurston 2010): a generic
  framework with ``n >= d + 2`` is globally rigid iff it has an equilibrium stress
  ``w`` (``R^T w = 0``) whose stress matrix ``Omega`` has rank ``n - d - 1``
  (``Omega_ij = -w_ij`` on edges, rows summing to zero). A random element of the
  stress space reaches the largest rank. With ``n <= d + 1`` a graph is globally
  rigid iff it is complete.
* **Minimal rigidity**: generically rigid with ``m = S`` edges (no edge to spare).
  **Redundant rigidity**: still generically rigid after removing any one edge,
  that is every edge lies in the support of some equilibrium stress.

Everything but the rigidity matrix and the template tests is a property of the
graph (generic), computed at seeded random realizations. The dense SVD costs
``O(m (n d)^2)``; :data:`MAX_MATRIX_ENTRIES` bounds ``m n d``.

Graph generators: :func:`henneberg_graph` (minimally rigid graphs) and
:func:`knn_graph` (each robot linked to its ``k`` nearest neighbours).
"""

from __future__ import annotations

import bisect
import dataclasses
from collections.abc import Sequence

import numpy as np

from .exceptions import InputError
from .formation import Formation

__all__ = [
    "RANK_RTOL",
    "MAX_MATRIX_ENTRIES",
    "RigidityReport",
    "analyze_rigidity",
    "rigidity_matrix",
    "trivial_motions",
    "expected_rank",
    "stress_matrix",
    "separating_pairs",
    "henneberg_graph",
    "knn_graph",
    "rigidity_warning",
]

#: Relative tolerance of every rank decision: a singular value (or a stress-matrix
#: eigenvalue) counts when it exceeds ``RANK_RTOL`` times the largest one.
RANK_RTOL = 1e-8

#: Largest rigidity matrix (``n_edges * n_robots * dim`` entries) analyzed densely.
MAX_MATRIX_ENTRIES = 2**24

#: Random realizations tried for the generic tests (the largest ranks are kept).
_GENERIC_TRIALS = 2

#: A row of the stress space's basis with norm above this means the edge is in a stress.
_STRESS_SUPPORT_TOL = 1e-6


# -- input checks ---------------------------------------------------------------------------------
def _as_points(points) -> np.ndarray:
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"points must be an (n_robots, dim) array of numbers: {exc}") from None
    if p.ndim != 2 or p.shape[0] < 1 or p.shape[1] < 1:
        raise InputError(f"points must have shape (n_robots, dim) with n_robots, dim >= 1; got {p.shape}")
    if not np.all(np.isfinite(p)):
        r = int(np.argwhere(~np.isfinite(p))[0, 0])
        raise InputError(f"point of robot {r} is not finite: {p[r].tolist()}")
    return p


def _as_edges(edges, n: int, *, dedupe: bool) -> np.ndarray:
    """Edges as an ``(m, 2)`` int array; with ``dedupe``, sorted unique ``(i < j)`` rows."""
    try:
        if not isinstance(edges, np.ndarray):
            edges = list(edges)
        e = np.asarray(edges if len(edges) else np.zeros((0, 2)), dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"edges must be a list of [i, j] robot index pairs; got {edges!r}") from None
    if e.ndim != 2 or e.shape[1] != 2:
        raise InputError(f"edges must have shape (n_edges, 2); got shape {e.shape}")
    if not np.all(np.isfinite(e)) or np.any(e != np.round(e)):
        raise InputError("edges must hold whole robot indices")
    e = e.astype(np.int64)
    bad = np.flatnonzero((e < 0).any(axis=1) | (e >= n).any(axis=1) | (e[:, 0] == e[:, 1]))
    if len(bad):
        raise InputError(
            f"edge {e[bad[0]].tolist()} must join two different robots with indices in 0..{n - 1}"
        )
    if dedupe:
        e = np.unique(np.sort(e, axis=1), axis=0)
    return e


def _complete_edges(n: int) -> np.ndarray:
    i, j = np.triu_indices(n, k=1)
    return np.column_stack([i, j]).astype(np.int64)


# -- linear algebra -------------------------------------------------------------------------------
def expected_rank(n_robots: int, dim: int) -> int:
    """Rank of the rigidity matrix of a rigid framework: ``S(n, d)``.

    ``d n - d (d + 1) / 2`` for ``n >= d + 1`` (``2n - 3`` in 2-D, ``3n - 6`` in
    3-D); ``n (n - 1) / 2`` for ``n <= d + 1`` (the complete graph on ``n`` points in
    general position, a simplex). Both formulas agree at ``n = d + 1``.
    """
    if n_robots <= dim + 1:
        return n_robots * (n_robots - 1) // 2
    return dim * n_robots - dim * (dim + 1) // 2


def rigidity_matrix(points, edges) -> np.ndarray:
    """The rigidity matrix of the framework ``(points, edges)``.

    Parameters
    ----------
    points : array_like, shape (n_robots, dim)
    edges : array_like of int, shape (n_edges, 2)
        Pairs ``(i, j)``; rows of the result follow their order (no deduplication).

    Returns
    -------
    ndarray, shape (n_edges, n_robots * dim)
        Row ``e = (i, j)`` holds ``p_i - p_j`` in columns ``i*dim:(i+1)*dim`` and
        ``p_j - p_i`` in columns ``j*dim:(j+1)*dim``; zeros elsewhere. It is half the
        Jacobian of the squared edge lengths ``|p_i - p_j|^2`` with respect to the
        flattened positions (robot-major).
    """
    p = _as_points(points)
    n, dim = p.shape
    e = _as_edges(edges, n, dedupe=False)
    m = len(e)
    r = np.zeros((m, n, dim))
    diff = p[e[:, 0]] - p[e[:, 1]]
    rows = np.arange(m)
    r[rows, e[:, 0]] = diff
    r[rows, e[:, 1]] = -diff
    return r.reshape(m, n * dim)


def trivial_motions(points) -> np.ndarray:
    """Infinitesimal rigid motions of ``points``: translations and rotations.

    Parameters
    ----------
    points : array_like, shape (n_robots, dim)

    Returns
    -------
    ndarray, shape (dim * (dim + 1) // 2, n_robots * dim)
        Rows ``0..dim-1``: unit translations along each axis. Then, for each plane
        ``(a, b)`` with ``a < b``, the rotation velocity ``v_i = A (p_i - c)`` with
        ``A = e_b e_a^T - e_a e_b^T`` about the centroid ``c``. The rigidity matrix
        maps every row to zero: ``(p_i - p_j) . A (p_i - p_j) = 0`` for skew ``A``.
        The rows may be dependent when the points span less than ``dim - 1``
        dimensions (a rotation about the line of collinear points in 3-D moves none).
    """
    p = _as_points(points)
    n, dim = p.shape
    q = p - p.mean(axis=0)
    out = []
    for a in range(dim):
        v = np.zeros((n, dim))
        v[:, a] = 1.0
        out.append(v.ravel())
    for a in range(dim):
        for b in range(a + 1, dim):
            v = np.zeros((n, dim))
            v[:, a] = -q[:, b]
            v[:, b] = q[:, a]
            out.append(v.ravel())
    return np.array(out).reshape(len(out), n * dim)


def stress_matrix(stress, edges, n_robots: int) -> np.ndarray:
    """Stress matrix of the edge weights ``stress``.

    Parameters
    ----------
    stress : array_like, shape (n_edges,)
        Weight ``w_e`` of each edge.
    edges : array_like of int, shape (n_edges, 2)
    n_robots : int

    Returns
    -------
    ndarray, shape (n_robots, n_robots)
        ``Omega_ij = -w_ij`` for an edge ``(i, j)``, ``Omega_ii = sum_j w_ij``, zero
        elsewhere; symmetric with rows summing to zero. ``w`` is an equilibrium
        stress of ``p`` iff ``Omega p = 0``.
    """
    w = np.asarray(stress, dtype=float)
    e = _as_edges(edges, n_robots, dedupe=False)
    if w.shape != (len(e),):
        raise InputError(f"stress must have one weight per edge, shape ({len(e)},); got {w.shape}")
    om = np.zeros((n_robots, n_robots))
    np.add.at(om, (e[:, 0], e[:, 1]), -w)
    np.add.at(om, (e[:, 1], e[:, 0]), -w)
    om[np.diag_indices(n_robots)] = -om.sum(axis=1)
    return om


def _count_above(values: np.ndarray, rtol: float) -> int:
    values = np.abs(values)
    top = float(values.max(initial=0.0))
    return int(np.sum(values > rtol * top)) if top > 0 else 0


@dataclasses.dataclass(frozen=True)
class _Generic:
    rank: int
    stress_rank: int
    redundant: np.ndarray  # (m,) bool: edge lies in some equilibrium stress


def _generic_analysis(n: int, dim: int, edges: np.ndarray, rng, rtol: float) -> _Generic:
    """Rank, stress-matrix rank and stress support at random realizations (largest kept)."""
    m = len(edges)
    best = None
    for _ in range(_GENERIC_TRIALS):
        p = rng.standard_normal((n, dim))
        r = rigidity_matrix(p, edges)
        if m == 0:
            return _Generic(0, 0, np.zeros(0, dtype=bool))
        u, s, _ = np.linalg.svd(r, full_matrices=False)
        rank = _count_above(s, rtol)
        ur = u[:, :rank]
        # Stress space = left null space of R = orthogonal complement of span(U_r) in R^m.
        # ||N[e]||^2 = 1 - ||U_r[e]||^2 for an orthonormal basis N of it.
        support = np.sqrt(np.maximum(1.0 - np.einsum("ij,ij->i", ur, ur), 0.0))
        redundant = support > _STRESS_SUPPORT_TOL
        stress_rank = 0
        if rank < m:
            w = rng.standard_normal(m)
            w -= ur @ (ur.T @ w)  # a random equilibrium stress: R^T w = 0
            w /= np.linalg.norm(w)
            stress_rank = _count_above(np.linalg.eigvalsh(stress_matrix(w, edges, n)), rtol)
        cand = _Generic(rank, stress_rank, redundant)
        if best is None or (rank, stress_rank, int(redundant.sum())) > (
            best.rank,
            best.stress_rank,
            int(best.redundant.sum()),
        ):
            best = cand
    return best


# -- graph helpers --------------------------------------------------------------------------------
def _neighbours(n: int, edges: np.ndarray) -> list[list[int]]:
    nbrs: list[list[int]] = [[] for _ in range(n)]
    for i, j in edges.tolist():
        nbrs[i].append(j)
        nbrs[j].append(i)
    return nbrs


def _articulation_points(nbrs: list[list[int]], skip: int) -> set[int]:
    """Cut vertices of the graph without vertex ``skip`` (iterative Hopcroft-Tarjan)."""
    n = len(nbrs)
    disc = [-1] * n
    low = [0] * n
    cuts: set[int] = set()
    t = 0
    for root in range(n):
        if root == skip or disc[root] >= 0:
            continue
        disc[root] = low[root] = t
        t += 1
        children = 0
        stack = [(root, -1, iter(nbrs[root]))]
        while stack:
            u, parent, it = stack[-1]
            for w in it:
                if w == skip or w == parent:
                    continue
                if disc[w] < 0:
                    disc[w] = low[w] = t
                    t += 1
                    stack.append((w, u, iter(nbrs[w])))
                    break
                low[u] = min(low[u], disc[w])
            else:
                stack.pop()
                if stack:
                    p = stack[-1][0]
                    low[p] = min(low[p], low[u])
                    if p == root:
                        children += 1
                    elif low[u] >= disc[p]:
                        cuts.add(p)
        if children > 1:
            cuts.add(root)
    return cuts


def _is_connected(nbrs: list[list[int]]) -> bool:
    seen = {0}
    todo = [0]
    while todo:
        for w in nbrs[todo.pop()]:
            if w not in seen:
                seen.add(w)
                todo.append(w)
    return len(seen) == len(nbrs)


def separating_pairs(n_robots: int, edges) -> list[tuple[int, int]]:
    """Pairs of robots whose removal disconnects a connected, 2-connected graph.

    In 2-D, reflecting the robots on one side of a separating pair ``(u, v)``
    across the line through ``p_u`` and ``p_v`` keeps every controlled distance: a
    flip. A graph with such a pair (and ``n_robots >= 4``) is not globally rigid.

    Parameters
    ----------
    n_robots : int
    edges : array_like of int, shape (n_edges, 2)

    Returns
    -------
    list of (int, int)
        Sorted pairs ``(u, v)`` with ``u < v``. Empty if the graph is disconnected,
        has a cut vertex (then every pair through it separates) or has fewer than
        4 vertices. Cost ``O(n (n + m))``.
    """
    e = _as_edges(edges, n_robots, dedupe=True)
    nbrs = _neighbours(n_robots, e)
    if n_robots < 4 or not _is_connected(nbrs) or _articulation_points(nbrs, -1):
        return []
    pairs = set()
    for v in range(n_robots):
        for u in _articulation_points(nbrs, v):
            pairs.add((min(u, v), max(u, v)))
    return sorted(pairs)


# -- the report -----------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class RigidityReport:
    """Rigidity of a formation's graph, at its template and generically.

    Attributes
    ----------
    name : str
        The formation's name (``"points"`` for bare points).
    n_robots, dim, n_edges : int
    rank : int
        Rank of the rigidity matrix at the template.
    generic_rank : int
        Rank at a generic (random) realization; ``rank <= generic_rank``.
    expected_rank : int
        ``S(n, d)``, the rank of a rigid framework (:func:`expected_rank`).
    infinitesimally_rigid : bool
        ``rank == expected_rank``: the template is rigid (and stays rigid under
        small errors in the distances).
    generically_rigid : bool
        ``generic_rank == expected_rank``: the graph is rigid at almost every
        realization. True while ``infinitesimally_rigid`` is False means the
        template is a special position (collinear points, K3,3 on a conic).
    minimally_rigid : bool
        Generically rigid with ``n_edges == expected_rank``: removing any edge
        makes it flexible.
    redundantly_rigid : bool
        Generically rigid after removing any one edge.
    globally_rigid : bool
        Generically globally rigid: the edge lengths determine the shape up to
        rotation, translation and reflection (stress-matrix test).
    degrees_of_freedom : int
        Internal (non-rigid) infinitesimal flexes at the template: ``n d - rank -
        (number of independent rigid motions)``; equal to ``expected_rank - rank``
        unless the template spans fewer than ``dim - 1`` dimensions (collinear
        points in 3-D). 0 iff infinitesimally rigid. For a generically flexible
        graph these include its real motions; at a special position of a rigid
        graph they are first-order flexes only (the shape may still be locally
        unique, but it is held weakly).
    generic_degrees_of_freedom : int
        ``expected_rank - generic_rank``.
    margin : float
        ``sigma_S``, the ``expected_rank``-th largest singular value of the
        template's rigidity matrix (0 if it has fewer): the smallest singular value
        a rigid framework must have non-zero, in units of length. Near 0: nearly
        flexible.
    relative_margin : float
        ``margin`` over the largest singular value; the template is rigid iff it
        exceeds ``rtol``.
    rtol : float
        Relative tolerance of the rank decisions.
    n_stresses : int
        Dimension of the space of equilibrium stresses (generic):
        ``n_edges - generic_rank``.
    stress_rank : int
        Rank of a random equilibrium stress matrix (generic); global rigidity needs
        ``n_robots - dim - 1``.
    critical_edges : tuple of (int, int)
        Edges in no equilibrium stress (generic): removing one lowers the rank, so
        a rigid graph becomes flexible.
    separating_pairs : tuple of (int, int)
        In 2-D, for a rigid graph: pairs of robots that disconnect the graph (a
        flip across the line through them keeps every distance). Empty otherwise.
    flip_warning : str or None
        Text for a rigid graph that is not globally rigid, else None.
    """

    name: str
    n_robots: int
    dim: int
    n_edges: int
    rank: int
    generic_rank: int
    expected_rank: int
    infinitesimally_rigid: bool
    generically_rigid: bool
    minimally_rigid: bool
    redundantly_rigid: bool
    globally_rigid: bool
    degrees_of_freedom: int
    generic_degrees_of_freedom: int
    margin: float
    relative_margin: float
    rtol: float
    n_stresses: int
    stress_rank: int
    critical_edges: tuple[tuple[int, int], ...]
    separating_pairs: tuple[tuple[int, int], ...]
    flip_warning: str | None

    @property
    def needed_stress_rank(self) -> int:
        """``n_robots - dim - 1``: the stress-matrix rank that proves global rigidity."""
        return self.n_robots - self.dim - 1

    def summary(self) -> str:
        """A few human-readable lines (no trailing newline)."""

        def yn(b: bool) -> str:
            return "yes" if b else "no"

        lines = [
            f"formation {self.name!r}: {self.n_robots} robots in {self.dim}-D, {self.n_edges} edges "
            f"({self.expected_rank} independent ones needed for rigidity)"
        ]
        if self.infinitesimally_rigid:
            lines.append(
                f"rigid at the template: yes (rank {self.rank} of {self.expected_rank}; margin "
                f"{self.margin:.3g}, relative {self.relative_margin:.3g})"
            )
        elif self.generically_rigid:
            lines.append(
                f"rigid at the template: no, {self.degrees_of_freedom} infinitesimal flex(es) (rank "
                f"{self.rank} of {self.expected_rank}): a special position where the distances hold the "
                "shape only weakly (e.g. collinear robots, or K3,3 on a conic); generic positions are rigid"
            )
        else:
            lines.append(
                f"rigid at the template: no, {self.degrees_of_freedom} internal degree(s) of freedom "
                f"(rank {self.rank} of {self.expected_rank}): the controlled distances do not fix the shape"
            )
        lines.append(
            f"generically rigid: {yn(self.generically_rigid)}; minimally rigid: {yn(self.minimally_rigid)}; "
            f"redundantly rigid: {yn(self.redundantly_rigid)}; globally rigid: {yn(self.globally_rigid)}"
        )
        if not self.generically_rigid:
            lines.append(
                f"note: the graph is flexible at every position ({self.generic_degrees_of_freedom} degree(s) "
                "of freedom); add edges, e.g. from henneberg_graph or knn_graph"
            )
        if self.flip_warning:
            lines.append(f"warning: {self.flip_warning}")
        return "\n".join(lines)


def _flip_warning(dim: int, critical: list[tuple[int, int]], pairs: list[tuple[int, int]]) -> str:
    text = (
        f"possible flip: the graph is rigid but not globally rigid in {dim}-D, so other, incongruent "
        "shapes have the same controlled distances and the robots may settle in one of them"
    )
    if pairs:
        u, v = pairs[0]
        more = f" (and {len(pairs) - 1} more pair(s))" if len(pairs) > 1 else ""
        text += (
            f"; robots {u} and {v}{more} separate the graph: reflecting one side across the line "
            "through them keeps every distance"
        )
    elif critical:
        i, j = critical[0]
        more = f" (one of {len(critical)} such edges)" if len(critical) > 1 else ""
        text += (
            f"; without edge ({i}, {j}){more} the graph flexes, and the flex can bring that "
            "distance back at a different shape"
        )
    return text + ". Adding edges (redundantly rigid and, in 2-D, 3-connected) removes the ambiguity."


def analyze_rigidity(
    formation_or_points: Formation | np.ndarray | Sequence,
    edges=None,
    *,
    rng: int | np.random.Generator | np.random.SeedSequence | None = 0,
    rtol: float = RANK_RTOL,
) -> RigidityReport:
    """Rigidity of a formation's graph at its template and generically.

    Parameters
    ----------
    formation_or_points : Formation or array_like, shape (n_robots, dim)
        A :class:`~newtonform.formation.Formation` (its template and edges are
        used) or template points.
    edges : array_like of int, shape (n_edges, 2), optional
        Only with points: the controlled pairs; the complete graph if omitted.
        Repeated pairs (``(i, j)`` and ``(j, i)``) count once, as in a Formation.
    rng : int, Generator, SeedSequence or None, default 0
        Source of the random generic realizations and the random stress. The
        default seed makes the report reproducible.
    rtol : float, default :data:`RANK_RTOL`
        Relative tolerance of the rank decisions.

    Returns
    -------
    RigidityReport

    Raises
    ------
    InputError
        Bad points or edges (the message names the edge), ``edges`` given with a
        Formation, or a rigidity matrix larger than :data:`MAX_MATRIX_ENTRIES`.

    Examples
    --------
    >>> import numpy as np
    >>> from newtonform import Formation
    >>> from newtonform.rigidity import analyze_rigidity, knn_graph
    >>> points = np.random.default_rng(1).uniform(0, 10, size=(12, 2))
    >>> f = Formation.from_points(points, edges=knn_graph(points, 3))
    >>> report = analyze_rigidity(f)
    >>> print(report.summary())  # doctest: +SKIP
    """
    if isinstance(formation_or_points, Formation):
        if edges is not None:
            raise InputError("edges come from the formation; pass edges only together with points")
        name = formation_or_points.name
        p = _as_points(formation_or_points.template)
        e = _as_edges(formation_or_points.edges, len(p), dedupe=True)
    else:
        name = "points"
        p = _as_points(formation_or_points)
        e = _complete_edges(len(p)) if edges is None else _as_edges(edges, len(p), dedupe=True)
    if isinstance(rtol, bool) or not isinstance(rtol, (int, float)) or not 0 < rtol < 1:
        raise InputError(f"rtol must be a number in (0, 1); got {rtol!r}")
    n, dim = p.shape
    m = len(e)
    if m * n * dim > MAX_MATRIX_ENTRIES:
        raise InputError(
            f"the rigidity matrix of {m} edges and {n} robots in {dim}-D has {m * n * dim} entries, "
            f"more than the {MAX_MATRIX_ENTRIES} analyzed densely; use a sparser graph (e.g. knn_graph)"
        )
    rng = np.random.default_rng(rng)
    big_s = expected_rank(n, dim)

    # At the template.
    r = rigidity_matrix(p, e)
    s = np.linalg.svd(r, compute_uv=False) if m else np.zeros(0)
    rank = _count_above(s, rtol)
    n_trivial = _count_above(np.linalg.svd(trivial_motions(p), compute_uv=False), rtol)
    dof = n * dim - rank - n_trivial
    margin = float(s[big_s - 1]) if 0 < big_s <= len(s) else 0.0
    if big_s == 0:  # a single robot: nothing to hold
        margin = 0.0
    relative_margin = margin / float(s[0]) if len(s) and s[0] > 0 else 0.0

    # Generic.
    g = _generic_analysis(n, dim, e, rng, rtol)
    generic = g.rank == big_s
    minimal = generic and m == big_s
    redundant = generic and m > 0 and bool(g.redundant.all())
    if n <= dim + 1:
        global_ = generic and m == n * (n - 1) // 2
    else:
        global_ = generic and g.stress_rank == n - dim - 1
    critical = [tuple(int(v) for v in row) for row in e[~g.redundant]] if m else []
    pairs = separating_pairs(n, e) if dim == 2 and generic else []
    warning = _flip_warning(dim, critical, pairs) if generic and not global_ else None
    return RigidityReport(
        name=name,
        n_robots=n,
        dim=dim,
        n_edges=m,
        rank=rank,
        generic_rank=g.rank,
        expected_rank=big_s,
        infinitesimally_rigid=rank == big_s,
        generically_rigid=generic,
        minimally_rigid=minimal,
        redundantly_rigid=redundant,
        globally_rigid=global_,
        degrees_of_freedom=int(dof),
        generic_degrees_of_freedom=big_s - g.rank,
        margin=margin,
        relative_margin=relative_margin,
        rtol=float(rtol),
        n_stresses=m - g.rank,
        stress_rank=g.stress_rank,
        critical_edges=tuple(critical),
        separating_pairs=tuple(pairs),
        flip_warning=warning,
    )


_WARNINGS: dict[tuple, str | None] = {}  # (template, graph) bytes -> warning text (None: rigid)


def _fingerprint(f: Formation) -> tuple:
    t = np.ascontiguousarray(f.template, dtype=float)
    if not isinstance(f.adjacency, np.ndarray):  # an edge list: its edges, no (n, n) matrix
        return t.shape, t.tobytes(), f.edge_array().tobytes()
    return t.shape, t.tobytes(), np.packbits(np.asarray(f.adjacency, dtype=bool)).tobytes()


def rigidity_warning(formation: Formation) -> str | None:
    """The text of the non-rigid warning for a formation, or None when its graph is rigid at the template.

    Infinitesimal rigidity at the template (:func:`analyze_rigidity`). A complete graph
    never warns: its distances fix every shape up to rigid motion, even where the template
    is not infinitesimally rigid (collinear robots, as in ``line-N``). A graph too large
    for the dense analysis (:data:`MAX_MATRIX_ENTRIES`) is not checked (None). Cached
    per formation (template and graph), so that repeated runs (sweep chunks) do not
    pay for it.

    Parameters
    ----------
    formation : Formation

    Returns
    -------
    str or None
    """
    if formation.is_complete:
        return None
    key = _fingerprint(formation)
    if key in _WARNINGS:
        return _WARNINGS[key]
    text = None
    n, dim = formation.n_robots, formation.dim
    n_edges = len(formation.edge_array())
    if n_edges * n * dim <= MAX_MATRIX_ENTRIES:
        report = analyze_rigidity(formation)
        if not report.infinitesimally_rigid:
            why = (
                "a special position of a generically rigid graph (e.g. collinear robots): the distances "
                "hold the shape only weakly"
                if report.generically_rigid
                else "the controlled distances do not fix the shape, and the robots can end in another "
                "shape with every controlled distance right"
            )
            text = (
                f"formation {formation.name!r} is not rigid at its template: "
                f"{report.degrees_of_freedom} internal degree(s) of freedom (rigidity matrix rank "
                f"{report.rank} of {report.expected_rank}); {why}. Add edges (newtonform.rigidity."
                "henneberg_graph or knn_graph); 'newtonform formations --check' prints the report"
            )
    _WARNINGS[key] = text
    return text


# -- generators -----------------------------------------------------------------------------------
def _need_int(v, what: str, low: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
        raise InputError(f"{what} must be an int >= {low}; got {v!r}")
    return int(v)


def henneberg_graph(
    n: int,
    dim: int = 2,
    rng: int | np.random.Generator | np.random.SeedSequence | None = None,
    *,
    split_probability: float = 0.5,
) -> list[tuple[int, int]]:
    """A random minimally rigid graph on ``n`` robots, by Henneberg moves.

    Starts from the complete graph on ``min(n, dim)`` robots and adds robots
    ``dim, dim + 1, ...`` one at a time, each by

    * a type-1 move (0-extension): link the new robot to ``dim`` existing ones; or
    * a type-2 move (1-extension, edge split), with probability
      ``split_probability`` once there are ``dim + 1`` robots: remove an edge
      ``(a, b)`` and link the new robot to ``a``, ``b`` and ``dim - 1`` others.

    Both moves add one robot and ``dim`` edges and keep a graph generically
    minimally rigid in ``dim`` dimensions (Tay and Whiteley 1985), so the result
    has ``expected_rank(n, dim)`` edges (``2n - 3`` in 2-D). In 2-D these are all
    the Laman graphs; in 3-D a subset of the minimally rigid graphs.

    Parameters
    ----------
    n : int
        Number of robots, ``>= 2``.
    dim : int, default 2
    rng : int, Generator, SeedSequence or None
        Seed or generator; None draws fresh entropy.
    split_probability : float in [0, 1], default 0.5
        0 gives only type-1 moves.

    Returns
    -------
    list of (int, int)
        Sorted edges ``(i, j)`` with ``i < j``, ready for
        ``Formation.from_points(points, edges=...)``.
    """
    n = _need_int(n, "henneberg_graph n", 2)
    dim = _need_int(dim, "henneberg_graph dim", 1)
    if isinstance(split_probability, bool) or not isinstance(split_probability, (int, float)):
        raise InputError(f"split_probability must be a number in [0, 1]; got {split_probability!r}")
    if not 0 <= split_probability <= 1:
        raise InputError(f"split_probability must be in [0, 1]; got {split_probability!r}")
    rng = np.random.default_rng(rng)
    base = min(n, dim)
    edges = {(i, j) for i in range(base) for j in range(i + 1, base)}
    ordered = sorted(edges)  # the same set, kept sorted (a split picks an edge by its rank)
    for v in range(base, n):
        if v >= dim + 1 and edges and rng.random() < split_probability:
            a, b = ordered[int(rng.integers(len(ordered)))]
            others = np.delete(np.arange(v), [a, b])  # a < b < v
            picks = [a, b, *(int(u) for u in rng.choice(others, size=dim - 1, replace=False))]
            edges.remove((a, b))
            del ordered[bisect.bisect_left(ordered, (a, b))]
        else:
            picks = [int(u) for u in rng.choice(v, size=dim, replace=False)]
        for u in picks:
            if (u, v) not in edges:
                edges.add((u, v))
                bisect.insort(ordered, (u, v))
    return ordered


def knn_graph(points, k: int) -> list[tuple[int, int]]:
    """Link each robot to its ``k`` nearest neighbours (symmetrized).

    Parameters
    ----------
    points : array_like, shape (n_robots, dim)
    k : int
        ``1 <= k <= n_robots - 1``. Ties in distance go to the lower index.

    Returns
    -------
    list of (int, int)
        Sorted, deduplicated pairs ``(i, j)`` with ``i < j``: ``(i, j)`` is an edge
        when ``j`` is among the ``k`` nearest of ``i`` or ``i`` among those of
        ``j``. Every robot has at least ``k`` neighbours. The graph need not be
        rigid; check it with :func:`analyze_rigidity`. Cost ``O(n^2)`` time (a
        partition of each row of distances, about 10 s for 10,000 robots), ``O(n)``
        memory per robot.

    Examples
    --------
    >>> import numpy as np
    >>> from newtonform import Formation
    >>> from newtonform.rigidity import knn_graph
    >>> points = np.random.default_rng(0).uniform(0, 10, size=(8, 2))
    >>> f = Formation.from_points(points, edges=knn_graph(points, 3))
    >>> all(len(row.nonzero()[0]) >= 3 for row in f.adjacency)
    True
    """
    p = _as_points(points)
    n = len(p)
    if n < 2:
        raise InputError(f"knn_graph needs at least 2 robots; got {n}")
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= n - 1:
        raise InputError(f"k must be an int in 1..{n - 1} (the number of other robots); got {k!r}")
    k = int(k)
    pairs = []
    chunk = max(1, 2**20 // max(n, 1))
    for start in range(0, n, chunk):
        stop = min(n, start + chunk)
        diff = p[start:stop, None, :] - p[None, :, :]
        d2 = np.einsum("ijk,ijk->ij", diff, diff)
        d2[np.arange(stop - start), np.arange(start, stop)] = np.inf
        # the k smallest of each row, ties to the lower index: the candidates up to the
        # k-th smallest value (a partition, not a sort of the row), then sorted
        kth = np.partition(d2, k - 1, axis=1)[:, k - 1 : k]
        r, c = np.nonzero(d2 <= kth)
        order = np.lexsort((c, d2[r, c], r))
        r, c = r[order], c[order]
        first = np.searchsorted(r, np.arange(stop - start))
        keep = np.arange(len(r)) - first[r] < k
        pairs.append(np.column_stack([r[keep] + start, c[keep]]))
    e = np.unique(np.sort(np.vstack(pairs), axis=1), axis=0)
    return [(int(i), int(j)) for i, j in e]
