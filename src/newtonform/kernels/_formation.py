"""The arrays the kernels read from a :class:`~newtonform.formation.Formation`, cached.

A formation whose graph is sparse (at most :data:`SPARSE_MAX_DENSITY` of the pairs, and
more than ``LANE_MAX_ROBOTS`` robots) is also given as neighbour lists (CSR:
``indptr``, ``indices`` and the desired distance of every listed pair), built once
from its edges without any ``(n_robots, n_robots)`` array; the compiled engine then
loops over each robot's neighbours only, so a step costs O(edges).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

__all__ = [
    "LANE_MAX_ROBOTS",
    "SPARSE_MAX_DENSITY",
    "FormationArrays",
    "formation_arrays",
    "readonly",
    "use_sparse",
]

#: A graph with at most this fraction of the ``n (n - 1)`` ordered pairs runs on
#: neighbour lists (for more than ``LANE_MAX_ROBOTS`` robots); a denser one on the
#: dense rows, which vectorize better (``benchmarks/bench_sparse.py`` measures both).
SPARSE_MAX_DENSITY = 0.25


#: Formations of at most this many robots run with the trials in the SIMD lanes
#: (:func:`._loops.run_lanes`, dense rows always); larger ones with the other robots in
#: the lanes. The two give the same numbers (every sum over the other robots runs in
#: index order in the lanes engine; the other sums in SIMD partial sums, see the module
#: docstring of :mod:`._loops`), so only the speed depends on this.
LANE_MAX_ROBOTS = 32


def use_sparse(n_robots: int, n_directed: int) -> bool:
    """Whether a graph of ``n_directed`` ordered pairs on ``n_robots`` robots runs on neighbour lists."""
    return n_robots > LANE_MAX_ROBOTS and n_directed <= SPARSE_MAX_DENSITY * n_robots * (n_robots - 1)


def readonly(a, dtype=np.float64) -> np.ndarray:
    """A read-only C-contiguous view (a copy only if needed) of ``a`` as ``dtype``.

    The kernels are compiled per argument type; read-only arrays are a type of
    their own, so every formation array is passed read-only to share one build.
    """
    arr = np.ascontiguousarray(a, dtype=dtype).view()
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True, eq=False)
class FormationArrays:
    """A formation as the kernels see it.

    Attributes
    ----------
    distances : ndarray, shape (n_robots, n_robots), or None
        Desired distances; None when they are computed from ``template``.
    template : tuple of dim arrays, shape (n_robots,), or None
        Template coordinates by axis, set when ``distances`` is None.
    adjacency : ndarray of bool, shape (n_robots, n_robots), or None
        None for a formation held as an edge list (see :meth:`dense_adjacency`).
    n_robots, dim : int
    max_distance : float
        Largest desired distance (over the edges for a sparse formation).
    indptr : ndarray of int64, shape (n_robots + 1,), or None
        Set for a sparse formation: the neighbours of robot ``i`` are
        ``indices[indptr[i]:indptr[i + 1]]``, increasing.
    indices : ndarray of int64, shape (n_directed,), or None
    edge_distances : ndarray, shape (n_directed,), or None
        ``d_ij`` of each listed pair, computed as the dense kernels compute it.
    """

    distances: np.ndarray | None
    template: tuple | None
    adjacency: np.ndarray | None
    n_robots: int
    dim: int
    max_distance: float
    indptr: np.ndarray | None = None
    indices: np.ndarray | None = None
    edge_distances: np.ndarray | None = None

    @property
    def sparse(self) -> bool:
        """Whether the engine runs on the neighbour lists (``indptr`` is set)."""
        return self.indptr is not None

    def dense_adjacency(self) -> np.ndarray:
        """The ``(n_robots, n_robots)`` bool adjacency (built from the lists if it is not held)."""
        if self.adjacency is not None:
            return self.adjacency
        out = np.zeros((self.n_robots, self.n_robots), dtype=np.bool_)
        rows = np.repeat(np.arange(self.n_robots), np.diff(self.indptr))
        out[rows, self.indices] = True
        return readonly(out, dtype=np.bool_)

    def csr(self, n_trials: int) -> tuple:
        """The ``csr`` argument of the compiled loops, with grid work space for ``n_trials`` trials."""
        size = 1 << max(4, int(2 * self.n_robots - 1).bit_length())
        return (
            self.indptr,
            self.indices,
            self.edge_distances,
            np.empty((n_trials, size), dtype=np.int64),
            np.empty((n_trials, self.n_robots), dtype=np.int64),
        )


_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _neighbour_lists(formation):
    """``(indptr, indices, edge_distances)`` of ``formation``'s graph; O(edges) memory for an edge list."""
    from ..adjacency import EdgeAdjacency, csr_from_edges

    n = formation.n_robots
    if isinstance(formation.adjacency, EdgeAdjacency):
        indptr, indices = formation.adjacency.csr()
    else:
        indptr, indices = csr_from_edges(n, formation.edge_array())
    rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
    if getattr(formation, "distance_storage", "matrix") == "template":
        from ._loops import edge_template_distances

        tmpl = np.asarray(formation.template, dtype=np.float64)
        cs = tuple(readonly(tmpl[:, k]) for k in range(tmpl.shape[1]))
        edist = np.empty(len(indices))
        edge_template_distances(cs, rows, indices, edist)
    else:
        edist = np.asarray(formation.distances)[rows, indices]
    return readonly(indptr, np.int64), readonly(indices, np.int64), readonly(edist)


def formation_arrays(formation) -> FormationArrays:
    """The :class:`FormationArrays` of ``formation`` (computed once per formation)."""
    from ..adjacency import EdgeAdjacency

    cached = _CACHE.get(formation)
    if cached is not None:
        return cached
    n = formation.n_robots
    edge_list = isinstance(formation.adjacency, EdgeAdjacency)
    n_directed = int(formation.adjacency.sum())
    indptr = indices = edist = None
    if edge_list or use_sparse(n, n_directed):
        indptr, indices, edist = _neighbour_lists(formation)
    adjacency = None if edge_list else readonly(formation.adjacency, dtype=np.bool_)
    if indptr is not None and not use_sparse(n, n_directed):  # an edge list of a dense graph
        adjacency = readonly(np.asarray(formation.adjacency), dtype=np.bool_)
        indptr = indices = edist = None
    if indptr is not None:
        distances = template = None
        max_distance = float(edist.max(initial=0.0))
    elif getattr(formation, "distance_storage", "matrix") == "template":
        tmpl = np.asarray(formation.template, dtype=np.float64)
        template = tuple(readonly(tmpl[:, k]) for k in range(tmpl.shape[1]))
        distances = None
        max_distance = float(formation.distances.max())
    else:
        distances = readonly(formation.distances)
        template = None
        max_distance = float(distances.max())
    arrays = FormationArrays(
        distances=distances,
        template=template,
        adjacency=adjacency,
        n_robots=n,
        dim=formation.dim,
        max_distance=max_distance,
        indptr=indptr,
        indices=indices,
        edge_distances=edist,
    )
    _CACHE[formation] = arrays
    return arrays
