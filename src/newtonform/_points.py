"""Compiled pair scans over a point set, for formations too large for a distance matrix."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["distance_range", "first_pair_within", "distance_rows"]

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
