"""Compiled pair scans over a point set, for formations too large for a distance matrix."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["distance_range", "first_pair_within", "distance_rows", "neighbour_sums", "pair_error_sums"]

JIT = dict(cache=True, nogil=True, error_model="numpy")
PJIT = dict(JIT, parallel=True)


@njit(**JIT)
def _dist(p, i, j):
    s = 0.0
    for k in range(p.shape[1]):
        c = p[i, k] - p[j, k]
        s += c * c
    return np.sqrt(s)


@njit(**PJIT)
def _range_rows(p, lo, hi):
    n, dim = p.shape
    for i in prange(n):
        a = np.inf
        b = 0.0
        for j in range(n):
            s = 0.0
            for k in range(dim):
                c = p[i, k] - p[j, k]
                s += c * c
            if j != i:
                a = min(a, s)
                b = max(b, s)
        lo[i] = a
        hi[i] = b


def distance_range(points: np.ndarray) -> tuple[float, float]:
    """Smallest and largest distance between two of ``points`` (shape ``(n, dim)``, ``n >= 2``).

    Extremes are taken on squared distances (the square root is monotone).
    """
    p = np.ascontiguousarray(points, dtype=np.float64)
    lo = np.empty(len(p))
    hi = np.empty(len(p))
    _range_rows(p, lo, hi)
    return float(np.sqrt(lo.min())), float(np.sqrt(hi.max()))


@njit(**PJIT)
def _within_rows(p, threshold, first):
    n = p.shape[0]
    for i in prange(n):
        first[i] = -1
        for j in range(n):
            if j != i and _dist(p, i, j) <= threshold:
                first[i] = j
                break


def first_pair_within(points: np.ndarray, threshold: float) -> tuple[int, int] | None:
    """First pair ``(i, j)``, ``i != j``, in row-major order with ``||p_i - p_j|| <= threshold``."""
    p = np.ascontiguousarray(points, dtype=np.float64)
    first = np.empty(len(p), dtype=np.int64)
    _within_rows(p, float(threshold), first)
    rows = np.flatnonzero(first >= 0)
    if len(rows) == 0:
        return None
    return int(rows[0]), int(first[rows[0]])


@njit(**PJIT)
def _rows(p, start, out):
    n = p.shape[0]
    for r in prange(out.shape[0]):
        for j in range(n):
            out[r, j] = _dist(p, start + r, j)


def distance_rows(points: np.ndarray, start: int, stop: int) -> np.ndarray:
    """Rows ``start:stop`` of the distance matrix of ``points``, shape ``(stop - start, n)``."""
    p = np.ascontiguousarray(points, dtype=np.float64)
    out = np.empty((max(stop - start, 0), len(p)))
    _rows(p, int(start), out)
    return out


@njit(**PJIT)
def _neighbour_sums(adj, c, out):
    n, dim = c.shape
    for i in prange(n):
        for k in range(dim):
            s = 0.0
            for j in range(n):
                if adj[i, j]:
                    s += c[j, k]
            out[i, k] = s


def neighbour_sums(adjacency: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``out[i] = sum_j adjacency[i, j] values[j]``, each row summed in index order.

    Parameters
    ----------
    adjacency : ndarray of bool, shape (n, n)
    values : ndarray, shape (n, dim)

    Returns
    -------
    ndarray, shape (n, dim)
    """
    c = np.ascontiguousarray(values, dtype=np.float64)
    out = np.empty_like(c)
    _neighbour_sums(np.ascontiguousarray(adjacency, dtype=np.bool_), c, out)
    return out


@njit(**PJIT)
def _pair_error_rows(x, p, dist, adj, out):
    n_trials, n, dim = x.shape
    for i in prange(n):
        for t in range(n_trials):
            s = 0.0
            for j in range(i + 1, n):
                if adj[i, j]:
                    r = 0.0
                    for k in range(dim):
                        c = x[t, i, k] - x[t, j, k]
                        r += c * c
                    if dist.shape[0]:
                        d = dist[i, j]
                    else:
                        d = _dist(p, i, j)
                    s += abs(np.sqrt(r) - d)
            out[t, i] = s


def pair_error_sums(positions: np.ndarray, points: np.ndarray, distances, adjacency) -> np.ndarray:
    """Sum over the pairs ``i < j`` with ``adjacency[i, j]`` of ``| ||x_i - x_j|| - d_ij |``.

    Parameters
    ----------
    positions : ndarray, shape (n_trials, n, dim)
    points : ndarray, shape (n, dim)
        The template; ``d_ij = ||p_i - p_j||`` when ``distances`` is None.
    distances : ndarray, shape (n, n), or None
    adjacency : ndarray of bool, shape (n, n)

    Returns
    -------
    ndarray, shape (n_trials,)
        Each trial's sum, the rows' sums (each in index order) added in row order.
    """
    x = np.ascontiguousarray(positions, dtype=np.float64)
    p = np.ascontiguousarray(points, dtype=np.float64)
    d = np.zeros((0, 0)) if distances is None else np.ascontiguousarray(distances, dtype=np.float64)
    out = np.empty(x.shape[:2])
    _pair_error_rows(x, p, d, np.ascontiguousarray(adjacency, dtype=np.bool_), out)
    return np.cumsum(out, axis=1)[:, -1]
