"""Compiled minimum enclosing circles (2-D) and balls (3-D) of placed-template offsets.

For start ``x_t (n, d)``, template ``c (n, d)`` and an orthogonal ``R``, the offsets
``o_i = x_t,i - R c_i`` are what each robot must travel if the template is placed with
``R`` and translated by ``t``; the best ``t`` is the centre of the minimum enclosing
circle (ball) of the offsets and the largest travel is its radius
(:mod:`newtonform.alignment`).

The enclosing circle (ball) is the randomized incremental algorithm of Welzl in its
iterative form: the nested loops keep 1, 2, 3 (and in 3-D 4) points on the boundary.
The final radius is the largest distance from the final centre to the points, so the
returned value is always attained by that centre (an upper bound that equals the
minimum up to rounding). Imported only by :mod:`newtonform.alignment`, when needed.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["placed_radii", "placed_radii_2d", "segment_best"]

JIT = dict(cache=True, nogil=True, error_model="numpy")
PJIT = dict(JIT, parallel=True)

_EPS = 1e-12


@njit(**JIT)
def _outside(px, py, pz, cx, cy, cz, r):
    d = np.sqrt((px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2)
    return d > r * (1.0 + _EPS) + _EPS


@njit(**JIT)
def _ball2(ax, ay, az, bx, by, bz):
    cx, cy, cz = 0.5 * (ax + bx), 0.5 * (ay + by), 0.5 * (az + bz)
    return cx, cy, cz, 0.5 * np.sqrt((ax - bx) ** 2 + (ay - by) ** 2 + (az - bz) ** 2)


@njit(**JIT)
def _ball3(ax, ay, az, bx, by, bz, qx, qy, qz):
    """Smallest ball with three points on its boundary: the circumcircle in their plane."""
    ux, uy, uz = bx - ax, by - ay, bz - az
    vx, vy, vz = qx - ax, qy - ay, qz - az
    wx, wy, wz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    ww = wx * wx + wy * wy + wz * wz
    uu = ux * ux + uy * uy + uz * uz
    vv = vx * vx + vy * vy + vz * vz
    if ww <= 1e-28 * (uu * vv + 1e-300):  # collinear: the widest pair
        best = _ball2(ax, ay, az, bx, by, bz)
        other = _ball2(ax, ay, az, qx, qy, qz)
        if other[3] > best[3]:
            best = other
        other = _ball2(bx, by, bz, qx, qy, qz)
        if other[3] > best[3]:
            best = other
        return best
    # centre = a + ((w x u) |v|^2 + (v x w) |u|^2) / (2 |w|^2)
    ox = ((wy * uz - wz * uy) * vv + (vy * wz - vz * wy) * uu) / (2.0 * ww)
    oy = ((wz * ux - wx * uz) * vv + (vz * wx - vx * wz) * uu) / (2.0 * ww)
    oz = ((wx * uy - wy * ux) * vv + (vx * wy - vy * wx) * uu) / (2.0 * ww)
    return ax + ox, ay + oy, az + oz, np.sqrt(ox * ox + oy * oy + oz * oz)


@njit(**JIT)
def _ball4(p, i, j, k, m, fallback):
    """The sphere through four points (3-D, Cramer's rule); ``fallback`` when they are (nearly) coplanar."""
    a00, a01, a02 = p[j, 0] - p[i, 0], p[j, 1] - p[i, 1], p[j, 2] - p[i, 2]
    a10, a11, a12 = p[k, 0] - p[i, 0], p[k, 1] - p[i, 1], p[k, 2] - p[i, 2]
    a20, a21, a22 = p[m, 0] - p[i, 0], p[m, 1] - p[i, 1], p[m, 2] - p[i, 2]
    b0 = 0.5 * (a00 * a00 + a01 * a01 + a02 * a02)
    b1 = 0.5 * (a10 * a10 + a11 * a11 + a12 * a12)
    b2 = 0.5 * (a20 * a20 + a21 * a21 + a22 * a22)
    c00, c01, c02 = a11 * a22 - a12 * a21, a12 * a20 - a10 * a22, a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    scale = 2.0 * (b0 + b1 + b2) + 1e-300
    if abs(det) <= 1e-12 * scale**1.5:
        return fallback
    # x = adj(A) b / det, adj(A) the transposed cofactor matrix
    x0 = (c00 * b0 + (a02 * a21 - a01 * a22) * b1 + (a01 * a12 - a02 * a11) * b2) / det
    x1 = (c01 * b0 + (a00 * a22 - a02 * a20) * b1 + (a02 * a10 - a00 * a12) * b2) / det
    x2 = (c02 * b0 + (a01 * a20 - a00 * a21) * b1 + (a00 * a11 - a01 * a10) * b2) / det
    return p[i, 0] + x0, p[i, 1] + x1, p[i, 2] + x2, np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)


@njit(**JIT)
def _enclosing(p):
    """Centre ``(3,)`` and radius of the minimum enclosing ball of ``p (n, 3)`` (z = 0 in 2-D)."""
    n = p.shape[0]
    cx, cy, cz, r = p[0, 0], p[0, 1], p[0, 2], 0.0
    for i in range(1, n):
        if not _outside(p[i, 0], p[i, 1], p[i, 2], cx, cy, cz, r):
            continue
        cx, cy, cz, r = p[i, 0], p[i, 1], p[i, 2], 0.0
        for j in range(i):
            if not _outside(p[j, 0], p[j, 1], p[j, 2], cx, cy, cz, r):
                continue
            cx, cy, cz, r = _ball2(p[i, 0], p[i, 1], p[i, 2], p[j, 0], p[j, 1], p[j, 2])
            for k in range(j):
                if not _outside(p[k, 0], p[k, 1], p[k, 2], cx, cy, cz, r):
                    continue
                cx, cy, cz, r = _ball3(
                    p[i, 0], p[i, 1], p[i, 2], p[j, 0], p[j, 1], p[j, 2], p[k, 0], p[k, 1], p[k, 2]
                )
                for m in range(k):
                    if not _outside(p[m, 0], p[m, 1], p[m, 2], cx, cy, cz, r):
                        continue
                    cx, cy, cz, r = _ball4(p, i, j, k, m, (cx, cy, cz, r))
    r = 0.0
    for i in range(n):
        d = np.sqrt((p[i, 0] - cx) ** 2 + (p[i, 1] - cy) ** 2 + (p[i, 2] - cz) ** 2)
        if d > r:
            r = d
    return cx, cy, cz, r


@njit(**PJIT)
def placed_radii(x, c, order, trial, rot, radius, centre):
    """Enclosing radius and centre of the offsets ``x[trial[k]] - rot[k] @ c`` for every ``k``.

    Parameters
    ----------
    x : (n_trials, n, d) float, d 2 or 3
    c : (n, d) float
    order : (n,) int
        The order in which the points enter the incremental algorithm (a random
        permutation keeps its expected time linear).
    trial : (K,) int
    rot : (K, d, d) float
    radius : (K,) float, out
    centre : (K, d) float, out
    """
    n, d = c.shape
    total = trial.shape[0]
    n_blocks = min(total, 256)
    for b in prange(n_blocks):
        p = np.zeros((n, 3))
        for k in range(b * total // n_blocks, (b + 1) * total // n_blocks):
            t = trial[k]
            for a in range(n):
                q = order[a]
                for u in range(d):
                    s = x[t, q, u]
                    for v in range(d):
                        s -= rot[k, u, v] * c[q, v]
                    p[a, u] = s
            cx, cy, cz, r = _enclosing(p)
            radius[k] = r
            centre[k, 0] = cx
            centre[k, 1] = cy
            if d == 3:
                centre[k, 2] = cz


@njit(**PJIT)
def placed_radii_2d(x, c, order, trial, theta, sign, radius):
    """:func:`placed_radii` in 2-D with ``rot[k] = rot(theta[k]) @ diag(1, sign[k])``."""
    n = c.shape[0]
    total = trial.shape[0]
    n_blocks = min(total, 256)
    for b in prange(n_blocks):
        p = np.zeros((n, 3))
        for k in range(b * total // n_blocks, (b + 1) * total // n_blocks):
            t = trial[k]
            co, si, sg = np.cos(theta[k]), np.sin(theta[k]), sign[k]
            for a in range(n):
                q = order[a]
                cx, cy = c[q, 0], sg * c[q, 1]
                p[a, 0] = x[t, q, 0] - (co * cx - si * cy)
                p[a, 1] = x[t, q, 1] - (si * cx + co * cy)
            radius[k] = _enclosing(p)[3]


@njit(**JIT)
def segment_best(trial, f, best, arg):
    """For ``trial`` sorted: ``best[t] = min(best[t], f over trial == t)``; ``arg[t]`` its index, else -1."""
    for k in range(trial.shape[0]):
        t = trial[k]
        if f[k] < best[t]:
            best[t] = f[k]
            arg[t] = k
