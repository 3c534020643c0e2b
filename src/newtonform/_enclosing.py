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
from numba import njit

from ._threads import run_ranges

__all__ = ["placed_radii", "minimax_angles_2d"]

#: Blocks of placements that the threads share out (:func:`newtonform._threads.run_ranges`).
_BLOCKS = 256

JIT = dict(cache=True, nogil=True, error_model="numpy")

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

    Pass writable arrays: numba compiles a read-only one as another signature.
    """
    total = trial.shape[0]
    n_blocks = min(total, _BLOCKS)
    kernel = _placed_radii_plane if c.shape[1] == 2 else _placed_radii
    run_ranges(kernel, n_blocks, n_blocks, x, c, order, trial, rot, radius, centre)


@njit(**JIT)
def _placed_radii(b0, b1, n_blocks, x, c, order, trial, rot, radius, centre):
    """:func:`placed_radii` of the blocks ``b0 .. b1 - 1`` of ``n_blocks``."""
    n, d = c.shape
    total = trial.shape[0]
    for b in range(b0, b1):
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


@njit(inline="always", **JIT)
def _outside2(px, py, cx, cy, r):
    d = np.sqrt((px - cx) ** 2 + (py - cy) ** 2)
    return d > r * (1.0 + _EPS) + _EPS


@njit(inline="always", **JIT)
def _circle3(ax, ay, bx, by, qx, qy):
    """:func:`_ball3` of three points with z = 0, with its arithmetic (the same bits, and z = 0)."""
    ux, uy = bx - ax, by - ay
    vx, vy = qx - ax, qy - ay
    wz = ux * vy - uy * vx
    ww = wz * wz
    uu = ux * ux + uy * uy
    vv = vx * vx + vy * vy
    if ww <= 1e-28 * (uu * vv + 1e-300):  # collinear: the widest pair
        best = _ball2(ax, ay, 0.0, bx, by, 0.0)
        other = _ball2(ax, ay, 0.0, qx, qy, 0.0)
        if other[3] > best[3]:
            best = other
        other = _ball2(bx, by, 0.0, qx, qy, 0.0)
        if other[3] > best[3]:
            best = other
        return best[0], best[1], best[3]
    ox = ((-(wz * uy)) * vv + (vy * wz) * uu) / (2.0 * ww)
    oy = ((wz * ux) * vv + (-(vx * wz)) * uu) / (2.0 * ww)
    return ax + ox, ay + oy, np.sqrt(ox * ox + oy * oy)


@njit(**JIT)
def _enclosing_2d(p):
    """:func:`_enclosing` of points in the plane (``p[:, 2] == 0``): centre ``(cx, cy)`` and radius.

    The same bits as :func:`_enclosing`: with every z zero its z terms add exact zeros, and
    four points in a plane never make a sphere (:func:`_ball4` keeps the circle through three).
    """
    n = p.shape[0]
    cx, cy, r = p[0, 0], p[0, 1], 0.0
    for i in range(1, n):
        if not _outside2(p[i, 0], p[i, 1], cx, cy, r):
            continue
        cx, cy, r = p[i, 0], p[i, 1], 0.0
        for j in range(i):
            if not _outside2(p[j, 0], p[j, 1], cx, cy, r):
                continue
            b = _ball2(p[i, 0], p[i, 1], 0.0, p[j, 0], p[j, 1], 0.0)
            cx, cy, r = b[0], b[1], b[3]
            for k in range(j):
                if not _outside2(p[k, 0], p[k, 1], cx, cy, r):
                    continue
                cx, cy, r = _circle3(p[i, 0], p[i, 1], p[j, 0], p[j, 1], p[k, 0], p[k, 1])
    r = 0.0
    for i in range(n):
        d = np.sqrt((p[i, 0] - cx) ** 2 + (p[i, 1] - cy) ** 2)
        if d > r:
            r = d
    return cx, cy, r


@njit(**JIT)
def _placed_radii_plane(b0, b1, n_blocks, x, c, order, trial, rot, radius, centre):
    """:func:`_placed_radii` in 2-D, through :func:`_enclosing_2d` (the same bits, less to compile)."""
    n = c.shape[0]
    total = trial.shape[0]
    for b in range(b0, b1):
        p = np.zeros((n, 3))
        for k in range(b * total // n_blocks, (b + 1) * total // n_blocks):
            t = trial[k]
            for a in range(n):
                q = order[a]
                for u in range(2):
                    s = x[t, q, u]
                    for v in range(2):
                        s -= rot[k, u, v] * c[q, v]
                    p[a, u] = s
            cx, cy, r = _enclosing_2d(p)
            radius[k] = r
            centre[k, 0] = cx
            centre[k, 1] = cy


def minimax_angles_2d(x, c, order, rho, tol, n0, arg_theta, arg_sign):
    """The certified branch and bound of :mod:`newtonform.alignment` over the angle, every trial.

    For trial ``t`` the cells start as ``n0`` angles ``(k + 0.5) 2 pi / n0`` per reflection
    (``sign`` +1, then -1), half-width ``h = pi / n0``. Each round evaluates every cell's
    enclosing radius ``f`` (:func:`_placed_radius_2d`) and lowers ``best``; the cells with
    ``f - rho[t] h < best - tol`` survive, ``h`` becomes ``h / 3`` and each survivor ``theta``
    splits into ``theta - 2h, theta, theta + 2h``. The first cell (in that order) with
    the smallest ``f`` gives ``arg_theta[t]`` and ``arg_sign[t]``.

    Parameters
    ----------
    x : (n_trials, n, 2) float
    c : (n, 2) float, centred on its enclosing centre
    order : (n,) int
    rho : float or (n_trials,) float
        A Lipschitz constant of the enclosing radius in the angle, per trial (the smaller
        of the template's and the start's enclosing radius, :mod:`newtonform.alignment`).
    tol : float
    n0 : int
    arg_theta, arg_sign : (n_trials,) float, out
    """
    n_trials = x.shape[0]
    rho = np.ascontiguousarray(np.broadcast_to(np.asarray(rho, dtype=np.float64), (n_trials,))).copy()
    run_ranges(_minimax_angles_2d, n_trials, x, c, order, rho, tol, n0, arg_theta, arg_sign)


@njit(**JIT)
def _placed_radius_2d(x, t, c, order, theta, sign, p):
    """Enclosing radius of ``x[t] - rot(theta) diag(1, sign) c`` (``p``: ``(n, 3)`` scratch, z = 0)."""
    co, si = np.cos(theta), np.sin(theta)
    for a in range(c.shape[0]):
        q = order[a]
        cx, cy = c[q, 0], sign * c[q, 1]
        p[a, 0] = x[t, q, 0] - (co * cx - si * cy)
        p[a, 1] = x[t, q, 1] - (si * cx + co * cy)
    return _enclosing_2d(p)[2]


@njit(**JIT)
def _minimax_angles_2d(t0, t1, x, c, order, rho, tol, n0, arg_theta, arg_sign):
    """:func:`minimax_angles_2d` of trials ``t0 .. t1 - 1``."""
    p = np.zeros((c.shape[0], 3))
    for t in range(t0, t1):
        hw = np.pi / n0
        m = 2 * n0
        theta = np.empty(m)
        sign = np.empty(m)
        for k in range(m):
            theta[k] = ((k % n0) + 0.5) * 2.0 * hw
            sign[k] = 1.0 if k < n0 else -1.0
        best = np.inf
        bt, bs = 0.0, 1.0
        while m > 0:
            f = np.empty(m)
            for k in range(m):
                f[k] = _placed_radius_2d(x, t, c, order, theta[k], sign[k], p)
                if f[k] < best:
                    best, bt, bs = f[k], theta[k], sign[k]
            cut = best - tol
            margin = rho[t] * hw
            hw /= 3.0
            lo, hi = -2.0 * hw, 2.0 * hw
            alive = 0
            for k in range(m):
                alive += f[k] - margin < cut
            nt = np.empty(3 * alive)
            ns = np.empty(3 * alive)
            j = 0
            for k in range(m):
                if f[k] - margin < cut:
                    nt[j], nt[j + 1], nt[j + 2] = theta[k] + lo, theta[k] + 0.0, theta[k] + hi
                    ns[j] = ns[j + 1] = ns[j + 2] = sign[k]
                    j += 3
            theta, sign, m = nt, ns, 3 * alive
        arg_theta[t] = bt
        arg_sign[t] = bs
