"""The formation graph held as an edge list: :class:`EdgeAdjacency`.

A formation of ``n_robots`` robots keeps its graph as a dense ``(n, n)`` bool
matrix up to :data:`DENSE_ADJACENCY_MAX` robots. A larger formation given by its
edges (a k-nearest-neighbour or Henneberg graph of 10,000 robots: 100 MB as a
matrix, 0.5 MB as edges) keeps them as an :class:`EdgeAdjacency`, which reads
like the matrix it stands for, and the compiled kernels read its neighbour lists
(:meth:`EdgeAdjacency.csr`) without ever building the matrix.
"""

from __future__ import annotations

import numpy as np

__all__ = ["DENSE_ADJACENCY_MAX", "EdgeAdjacency", "csr_from_edges"]

#: Formations of more robots than this that are given edges keep them as an
#: :class:`EdgeAdjacency` (no ``(n, n)`` matrix); smaller ones as a dense matrix.
DENSE_ADJACENCY_MAX = 2048


def csr_from_edges(n: int, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Neighbour lists of the undirected graph ``edges`` on ``n`` robots.

    Parameters
    ----------
    n : int
    edges : ndarray of int, shape (m, 2)
        Distinct pairs ``(i, j)``, ``i != j`` (each undirected edge once).

    Returns
    -------
    indptr : ndarray of int64, shape (n + 1,)
    indices : ndarray of int64, shape (2 m,)
        The neighbours of robot ``i`` are ``indices[indptr[i]:indptr[i + 1]]``, in
        increasing order (the order in which a dense row lists them).
    """
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    rows = np.concatenate([e[:, 0], e[:, 1]])
    cols = np.concatenate([e[:, 1], e[:, 0]])
    order = np.lexsort((cols, rows))
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    return indptr, np.ascontiguousarray(cols[order])


class EdgeAdjacency:
    """A symmetric ``(n, n)`` bool adjacency matrix held as its edges.

    It reads like the read-only matrix: ``a[i]`` (one row), ``a[i, j]``,
    ``a.sum()``, ``a.sum(axis=1)``, ``a.shape``, ``len(a)``; ``np.asarray(a)``,
    ``a.astype(float)`` and any other index build the whole matrix.

    Parameters
    ----------
    n : int
    edges : ndarray of int, shape (m, 2)
        Sorted unique pairs ``(i, j)`` with ``i < j``.
    """

    ndim = 2
    dtype = np.dtype(np.bool_)

    def __init__(self, n: int, edges):
        e = np.array(edges, dtype=np.int64).reshape(-1, 2)
        e.flags.writeable = False
        self.n = int(n)
        self.edges = e
        self.indptr, self.indices = csr_from_edges(self.n, e)
        for a in (self.indptr, self.indices):
            a.flags.writeable = False

    @property
    def shape(self) -> tuple[int, int]:
        return (self.n, self.n)

    @property
    def size(self) -> int:
        return self.n * self.n

    def __len__(self) -> int:
        return self.n

    def csr(self) -> tuple[np.ndarray, np.ndarray]:
        """``(indptr, indices)`` as :func:`csr_from_edges` (read-only arrays, built once)."""
        return self.indptr, self.indices

    def degrees(self) -> np.ndarray:
        """Neighbours of each robot, shape ``(n,)``."""
        return np.diff(self.indptr)

    def sum(self, axis=None):
        """Number of True entries (``2 m``), or the row/column sums (degrees) for ``axis`` 0, 1 or -1."""
        if axis is None:
            return int(self.indptr[-1])
        if axis in (0, 1, -1, -2):
            return self.degrees()
        raise ValueError(f"axis {axis!r} is out of bounds for a 2-D adjacency")

    def row(self, i: int) -> np.ndarray:
        """Row ``i`` as a bool array of shape ``(n,)``."""
        out = np.zeros(self.n, dtype=bool)
        out[self.indices[self.indptr[i] : self.indptr[i + 1]]] = True
        return out

    def __getitem__(self, key):
        n = self.n
        if isinstance(key, (int, np.integer)) and -n <= key < n:
            return self.row(int(key) % n)
        if (
            isinstance(key, tuple)
            and len(key) == 2
            and all(isinstance(k, (int, np.integer)) and -n <= k < n for k in key)
        ):
            i, j = (int(k) % n for k in key)
            nb = self.indices[self.indptr[i] : self.indptr[i + 1]]
            p = int(np.searchsorted(nb, j))
            return bool(p < len(nb) and nb[p] == j)
        return self.__array__()[key]

    def astype(self, dtype) -> np.ndarray:
        """The whole ``(n, n)`` matrix as ``dtype`` (like ``ndarray.astype``)."""
        return self.__array__().astype(dtype)

    def __array__(self, dtype=None, copy=None):
        out = np.zeros((self.n, self.n), dtype=bool)
        out[self.edges[:, 0], self.edges[:, 1]] = True
        out[self.edges[:, 1], self.edges[:, 0]] = True
        out.flags.writeable = False
        return out if dtype is None else out.astype(dtype)

    def __repr__(self) -> str:
        return f"EdgeAdjacency(n={self.n}, edges={len(self.edges)})"
