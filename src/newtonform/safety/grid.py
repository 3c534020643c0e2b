"""Cell-grid neighbour lists: the robot pairs closer than a cutoff in O(n) time, compiled.

The barrier-QP filter keeps a pair row only when the pair is within the pruning
cutoff (:func:`pair_cutoff`, ``docs/safety.md`` "Exact pruning"); every other pair row is
redundant. Testing all ``n (n - 1) / 2`` pairs costs O(n^2) per step. A cell grid of side
``cutoff`` puts every robot in one cell; a pair within the cutoff lies in the same or in
adjacent cells (``3^dim`` cells per robot), so the candidates cost O(n) for a swarm of
bounded density.

Cells are numbered ``c_0 + n_0 (c_1 + n_1 c_2)`` from the bounding box and the robots
sorted by cell number; each robot looks up its neighbouring cells by binary search. The
result is a CSR list: robot ``i``'s neighbours are ``nbr[start[i]:start[i + 1]]`` in
ascending order (both directions: ``j`` in ``i``'s list iff ``i`` in ``j``'s), every pair
with ``||p_i - p_j|| <= cutoff`` and no other.

Arrays: positions ``(n_robots, dim)``, dim 1 to 3; ``start (n_robots + 1,)`` and ``nbr``
int64.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["neighbor_lists", "neighbor_lists_brute", "pair_cutoff"]

JIT = dict(cache=True, nogil=True, error_model="numpy")


def pair_cutoff(robot_radius: float, margin: float, gamma: float, max_radius: float) -> float:
    """The distance beyond which a pair row of the barrier QP is always pruned.

    A pair row is kept iff ``gamma (d^2 - D_s^2) <= 2 d (R_i + R_j)`` (``D_s = 2 r + margin``,
    ``R_i`` the speed bound of robot ``i``). With ``R_i + R_j <= 2 R`` (``R = max_radius``)
    every kept pair has ``d <= (2 R + sqrt(4 R^2 + gamma^2 D_s^2)) / gamma``; the same bound
    holds for the decentralized rows (``gamma h / 4 d <= R_i``).
    """
    ds = 2.0 * robot_radius + margin
    r = float(max_radius)
    return (2.0 * r + math.sqrt(4.0 * r * r + gamma * gamma * ds * ds)) / gamma


@njit(**JIT)
def _cell_keys(p, cutoff, keys, dims):
    n, dim = p.shape
    lo = np.empty(dim)
    for c in range(dim):
        lo[c] = np.inf
        hi = -np.inf
        for i in range(n):
            lo[c] = min(lo[c], p[i, c])
            hi = max(hi, p[i, c])
        dims[c] = int((hi - lo[c]) / cutoff) + 1
    for i in range(n):
        k = 0
        stride = 1
        for c in range(dim):
            cell = int((p[i, c] - lo[c]) / cutoff)
            if cell >= dims[c]:
                cell = dims[c] - 1
            k += cell * stride
            stride *= dims[c]
        keys[i] = k
    return lo


@njit(**JIT)
def _search(sorted_keys, key, left):
    lo = 0
    hi = sorted_keys.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if sorted_keys[mid] < key or (not left and sorted_keys[mid] == key):
            lo = mid + 1
        else:
            hi = mid
    return lo


def neighbor_lists(positions, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """Every pair closer than ``cutoff`` (inclusive) through a cell grid, as CSR lists.

    Parameters
    ----------
    positions : (n_robots, dim) float64, dim 1 to 3, finite
    cutoff : float > 0

    Returns
    -------
    start : (n_robots + 1,) int64
    nbr : (start[-1],) int64
        Robot ``i``'s neighbours, ascending, are ``nbr[start[i]:start[i + 1]]``.
    """
    p = np.ascontiguousarray(positions, dtype=np.float64)
    n = p.shape[0]
    start = np.zeros(n + 1, dtype=np.int64)
    cut = float(cutoff)
    if n == 0 or not np.isfinite(cut):
        return _dense(n)
    # A cell count beyond int64 (robots far apart on a tiny cutoff): coarser cells are still exact.
    extent = float(np.max(np.ptp(p, axis=0))) if n else 0.0
    cut_cells = max(cut, extent / 2.0e5)
    _neighbors_count(p, cut_cells, cut, start)
    np.cumsum(start, out=start)
    nbr = np.empty(int(start[-1]), dtype=np.int64)
    _neighbors_fill(p, cut_cells, cut, start, nbr)
    return start, nbr


@njit(**JIT)
def _filter_range(p, cell, cutoff, fill, start, nbr):
    # Cells of side ``cell >= cutoff``: candidates from adjacent cells, kept within ``cutoff``.
    n, dim = p.shape
    keys = np.empty(n, dtype=np.int64)
    dims = np.ones(3, dtype=np.int64)
    lo = _cell_keys(p, cell, keys, dims)
    order = np.argsort(keys, kind="mergesort")
    sk = keys[order]
    c2 = cutoff * cutoff
    cells = np.empty(3, dtype=np.int64)
    n_off = 3**dim
    for i in range(n):
        for c in range(dim):
            cc = int((p[i, c] - lo[c]) / cell)
            if cc >= dims[c]:
                cc = dims[c] - 1
            cells[c] = cc
        w = start[i] if fill else 0
        first = w
        for o in range(n_off):
            code = o
            key = 0
            stride = 1
            ok = True
            for c in range(dim):
                cc = cells[c] + (code % 3) - 1
                code //= 3
                if cc < 0 or cc >= dims[c]:
                    ok = False
                    break
                key += cc * stride
                stride *= dims[c]
            if not ok:
                continue
            a = _search(sk, key, True)
            b = _search(sk, key, False)
            for t in range(a, b):
                j = order[t]
                if j == i:
                    continue
                d2 = 0.0
                for c in range(dim):
                    v = p[i, c] - p[j, c]
                    d2 += v * v
                if d2 <= c2:
                    if fill:
                        nbr[w] = j
                    w += 1
        if fill:
            nbr[first:w].sort()
        else:
            start[i + 1] = w


def _neighbors_count(p, cell, cutoff, start):
    _filter_range(p, cell, cutoff, False, start, np.empty(0, dtype=np.int64))


def _neighbors_fill(p, cell, cutoff, start, nbr):
    _filter_range(p, cell, cutoff, True, start, nbr)


def _dense(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Every other robot as a neighbour (an infinite cutoff)."""
    start = np.arange(n + 1, dtype=np.int64) * max(n - 1, 0)
    nbr = np.array([j for i in range(n) for j in range(n) if j != i], dtype=np.int64)
    return start, nbr


def neighbor_lists_brute(positions, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """The same lists as :func:`neighbor_lists` by testing every pair (NumPy, O(n^2); for tests)."""
    p = np.asarray(positions, dtype=float)
    n = p.shape[0]
    d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(axis=-1)
    close = (d2 <= float(cutoff) ** 2) & ~np.eye(n, dtype=bool)
    start = np.r_[0, np.cumsum(close.sum(axis=1))].astype(np.int64)
    nbr = np.nonzero(close)[1].astype(np.int64)
    return start, nbr
