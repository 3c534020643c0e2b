"""Compiled statistics of a final window of positions, for :mod:`newtonform.metrics`.

* :func:`pair_swings`: the largest half peak-to-peak swing of a controlled pair's
  distance over the window (``oscillation_amplitude``);
* :func:`travel`: how far the robots moved over it (``failure_classes``): the largest
  distance a robot travelled along the window, the largest distance of a robot from
  where it started the window, and that distance at its end.

One pass over the window per trial, no temporaries of its size. The arithmetic is that
of the NumPy formulas in :mod:`newtonform.metrics`, operation for operation: squares
summed over the coordinates in index order, IEEE rounding (no fast-math flags), sums over
the window in record order, maxima that propagate NaN like ``numpy.maximum``; so the
results are the same bits. Windows of 8 or more coordinates are left to NumPy (which sums
that many terms in another order).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._threads import run_ranges

__all__ = ["pair_swings", "travel", "MAX_DIM"]

JIT = dict(cache=True, nogil=True, error_model="numpy")

#: Coordinates up to which NumPy sums squares in index order (the kernels' order).
MAX_DIM = 7


def pair_swings(window: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """``max(0, max_e (max_k d_e(k) - min_k d_e(k)) / 2)`` per trial, ``d_e(k)`` pair ``e``'s distance.

    Parameters
    ----------
    window : ndarray, shape (n_trials, m, n, dim), C-contiguous float64, dim <= MAX_DIM
    rows, cols : ndarray of int64, shape (n_edges,)
        The pairs ``(rows[e], cols[e])``, in the order the maximum over pairs runs.

    Returns
    -------
    ndarray, shape (n_trials,)
    """
    out = np.empty(window.shape[0])
    run_ranges(_pair_swings, window.shape[0], window, rows, cols, out)
    return out


def travel(window: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``path, reach, net`` per trial (see :func:`newtonform.metrics.failure_classes`).

    Parameters
    ----------
    window : ndarray, shape (n_trials, m, n, dim), C-contiguous float64, m >= 1, n >= 2, dim <= MAX_DIM
        (one robot's steps NumPy sums pairwise, not in order)

    Returns
    -------
    path, reach, net : ndarray, shape (n_trials,)
    """
    t = window.shape[0]
    path, reach, net = np.empty(t), np.empty(t), np.empty(t)
    run_ranges(_travel, t, window, path, reach, net)
    return path, reach, net


@njit(inline="always", **JIT)
def _max(a, b):
    """``numpy.maximum(a, b)``: NaN if either is NaN."""
    if a != a:
        return a
    return a if a >= b else b


@njit(inline="always", **JIT)
def _min(a, b):
    """``numpy.minimum(a, b)``: NaN if either is NaN."""
    if a != a:
        return a
    return a if a <= b else b


@njit(**JIT)
def _pair_swings(t0, t1, w, rows, cols, out):
    m, dim = w.shape[1], w.shape[3]
    n_edges = rows.shape[0]
    hi = np.empty(n_edges)
    lo = np.empty(n_edges)
    for t in range(t0, t1):
        for k in range(m):
            for e in range(n_edges):
                i, j = rows[e], cols[e]
                sq = 0.0
                for c in range(dim):
                    d = w[t, k, i, c] - w[t, k, j, c]
                    sq += d * d
                dist = np.sqrt(sq)
                if k == 0:
                    hi[e] = dist
                    lo[e] = dist
                else:
                    hi[e] = _max(hi[e], dist)
                    lo[e] = _min(lo[e], dist)
        o = 0.0
        for e in range(n_edges):
            o = _max(o, (hi[e] - lo[e]) / 2.0)
        out[t] = o


@njit(inline="always", **JIT)
def _norm(w, t, k, k0, i):
    """``||w[t, k, i] - w[t, k0, i]||``, the squares summed in coordinate order."""
    s = 0.0
    for c in range(w.shape[3]):
        d = w[t, k, i, c] - w[t, k0, i, c]
        s += d * d
    return np.sqrt(s)


@njit(**JIT)
def _travel(t0, t1, w, path, reach, net):
    m, n = w.shape[1], w.shape[2]
    along = np.empty(n)
    for t in range(t0, t1):
        r = -np.inf  # the distance from the start at record 0: 0, or NaN where a position is
        for i in range(n):
            along[i] = 0.0
            r = _max(r, _norm(w, t, 0, 0, i))
        last = r
        for k in range(1, m):
            far = -np.inf
            for i in range(n):
                along[i] += _norm(w, t, k, k - 1, i)
                far = _max(far, _norm(w, t, k, 0, i))
            r = _max(r, far)
            last = far
        p = -np.inf
        for i in range(n):
            p = _max(p, along[i])
        path[t] = p
        reach[t] = r
        net[t] = last
