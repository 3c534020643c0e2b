"""Discrete-time barrier QP safety filter for single-integrator robots, compiled with numba.

The filter sits between a step-capped formation law and the robots. For one trial
(one formation of ``n_robots`` robots at positions ``p`` with nominal moves ``u_nom``
and step sizes ``lam``) it solves the Robotarium-style barrier QP in its discrete-time
form, over the moves ``u`` (shape ``(n_robots, dim)``) of one step::

    minimize    ||u - u_nom||^2
    subject to  -2 (p_i - p_j)^T (u_i - u_j) <= gamma h_ij,   h_ij = ||p_i - p_j||^2 - D_s^2,   i < j
                -g_io^T u_i                  <= gamma h_io,   h_io = s_o(p_i) - (robot_radius + margin)
                n_f^T u_i                    <= c lam_i,      every face f of the speed polytope

with ``D_s = 2 robot_radius + margin``, ``s_o`` the signed distance to convex obstacle
``o`` (negative inside, :mod:`newtonform.world`) and ``g_io`` its unit (sub)gradient at
``p_i``.

Guarantee (exact arithmetic). Both barriers are convex functions of the move:
``h_ij(p + u) = h_ij + 2 d^T w + ||w||^2`` with ``d = p_i - p_j`` and ``w = u_i - u_j``
(the dropped second-order term ``||w||^2`` is never negative), and the signed distance
of a convex set is convex, ``s_o(p_i + u_i) >= s_o(p_i) + g_io^T u_i``. The rows are
these global linear under-estimators, so any ``u`` that satisfies them gives, for every
pair and every robot-obstacle pair and for any step length::

    h(k + 1) >= (1 - gamma) h(k),       0 < gamma <= 1.

Hence from a safe state (all ``h >= 0``) the next state is safe, and so is every point
of the straight moves between them (the rows hold for ``t u``, ``0 <= t <= 1``). ``u = 0``
is then feasible, so the QP never becomes infeasible along a safe trajectory and the
fallback (stop) is itself safe. From an unsafe state a feasible ``u`` shrinks every
violation by the factor ``1 - gamma``. The second-order term cannot be kept exactly in a
convex QP: ``||d + w||^2 >= ||d||^2 - gamma h`` is the outside of a ball in ``w``, a
non-convex set, and ``||u_i|| <= lam`` does not make it convex. The row used here drops
the non-negative ``||w||^2``; it is sufficient but not tangent to that ball. The largest
half-space with normal ``d`` inside the exact condition is the tangent one,
``-(d / ||d||)^T w <= ||d|| - sqrt(||d||^2 - gamma h)``, whose right side exceeds
``gamma h / (2 ||d||)`` by about ``(gamma h)^2 / (8 ||d||^3)``: it would be exact for relative
moves along ``d`` and is a possible refinement; the reference QP would have to follow it.
The speed rows play no part in safety; they keep the step short and make pruning exact.
With the solver's tolerance ``tol`` the rows hold up to ``tol * scale`` (``scale`` the
largest step) and the bound becomes ``h(k + 1) >= (1 - gamma) h(k) - 2 ||d|| tol scale``
for pairs (``- tol scale`` for obstacles): choose ``margin`` above that.

Speed polytope. In 2-D a regular polygon with ``n_faces`` faces (8: an octagon, faces at
angles ``2 pi f / n_faces``), in 3-D the 26 directions of the 3x3x3 grid (or 14, 6).
``speed="outer"`` puts every face at distance ``lam_i`` (the disc of radius ``lam_i`` is
inside, so a nominal move of length ``lam_i`` is never changed by these rows; a filtered
move may be up to ``vertex_ratio lam_i`` long: ``1/cos(pi/8) = 1.0824`` for the octagon,
1.1281 for the 26 directions); ``speed="inner"`` puts the vertices on the circle of radius
``lam_i`` (faces at ``lam_i / vertex_ratio``) so ``||u_i|| <= lam_i`` always, at the cost
of shortening nominal moves that point between vertices. The Robotarium octagon
(``create_si_barrier_certificate``) is neither: its first face (``v_x <= limit``) uses
the limit and the other seven ``limit * cos(pi/8)``.

Exact pruning. Let ``R_i = vertex_ratio * face_scale * lam_i`` bound ``||u_i||`` over the
speed polytope. A pair row, normalized to ``c^T w <= beta`` with ``c = -d / ||d||`` and
``beta = gamma h_ij / (2 ||d||)``, has ``|c^T w| <= ||u_i|| + ||u_j|| <= R_i + R_j`` for
every ``u`` that satisfies the speed rows. If ``beta > R_i + R_j`` (that is,
``gamma h_ij > 2 ||d|| (R_i + R_j)``, or ``> 4 ||d|| lam`` for equal outer speed bounds up
to the vertex ratio) the row holds strictly at every speed-feasible ``u``: it is
redundant, the feasible set and hence the (unique, strictly convex) minimizer are the
same without it. Likewise an obstacle row is redundant when ``gamma h_io > R_i``. A robot
left in no row is decoupled: its QP is the projection of ``u_nom_i`` on its polytope,
``u_nom_i`` itself when that is inside; only robots in a kept row or with ``u_nom_i``
outside their polytope keep their speed rows. Conversely a row with ``beta < -(R_i +
R_j)`` (``< -R_i``) cannot be met by any speed-feasible ``u``: the QP is infeasible.

Solver. Hildreth's dual coordinate ascent on the normalized rows: with multipliers
``mu >= 0`` and ``u = u_nom - A^T mu``, each row in turn gets
``mu_k <- max(0, mu_k + (a_k^T u - b_k) / ||a_k||^2)``. After each sweep the KKT
conditions are checked: stationarity holds by construction, ``mu >= 0`` by the update,
and the status is OK once the largest violation is ``<= tol * scale`` and the largest
complementarity product ``mu_k (b_k - a_k^T u)`` is ``<= tol * scale^2``. Infeasibility
is detected by a Farkas certificate from the diverging multipliers: for any feasible
``u``, ``mu^T b >= mu^T A u >= -||A^T mu|| ||u|| >= -||u_nom - u|| R`` with
``R = sqrt(sum_i R_i^2)``, so ``mu^T b + ||u_nom - u|| R < 0`` proves that no feasible
``u`` exists. Otherwise the sweeps stop at ``max_sweeps`` with status MAX_ITER: the
solver never returns an unconverged move as if it were the solution (the lesson of
bardhh/cbfkit PR #356, where a coordinate-descent QP failed silently).

Exact finish and relaxation. When the sweeps reach ``max_sweeps`` or find a Farkas
certificate, the exact solver of :mod:`newtonform.safety.exact` solves the same rows
(so MAX_ITER no longer ends a trial, and infeasibility is confirmed exactly); with
``relax`` an infeasible QP has its violated rows relaxed minimally (status RELAXED, the
robots move). Other class-K functions, per-family gains, walls and the Robotarium's
octagon: :func:`barrier_filter_trial` and ``docs/safety.md``.

Fallback. On INFEASIBLE (``relax`` off) or INVALID every robot of the trial gets
``u = 0`` (stop); the caller counts these trials from the status. In the decentralized
variant only the robot whose own QP failed stops (safe: see :func:`cbf_filter_trial`).

Arrays: positions and moves ``(n_robots, dim)``; batches ``(n_trials, n_robots, dim)``;
step sizes ``(n_robots,)`` / ``(n_trials, n_robots)``.
"""

from __future__ import annotations

import enum
import functools
import itertools
import math

import numpy as np
from numba import njit

from .._validation import check_array, check_choice, check_float, check_int
from ..exceptions import InputError
from .exact import exact_solve

__all__ = [
    "face_bounds",
    "kexp_of",
    "OK",
    "INFEASIBLE",
    "MAX_ITER",
    "INVALID",
    "RELAXED",
    "CLASS_K",
    "barrier_filter_trial",
    "INFO_SIZE",
    "FilterStatus",
    "speed_polytope",
    "workspace",
    "cbf_filter_trial",
    "cbf_filter_trial_listed",
    "filter_moves",
    "GRID_MIN_ROBOTS",
    "obstacle_distance",
]

#: Compilation options of every kernel here (float64 throughout, no Python objects).
JIT = dict(cache=True, nogil=True, error_model="numpy")

#: Status codes returned by :func:`cbf_filter_trial` (see :class:`FilterStatus`).
OK = 0
INFEASIBLE = 1
MAX_ITER = 2
INVALID = 3
RELAXED = 4

#: Over-relaxation factor of the Hildreth updates (1: plain coordinate ascent; any value in
#: (0, 2) converges).
OMEGA = 1.0

#: From this many robots per trial :func:`filter_moves` finds the candidate pairs on a cell
#: grid (``pairs="auto"``).
GRID_MIN_ROBOTS = 64

#: Length of the ``info`` array of :func:`cbf_filter_trial`: rows kept after pruning,
#: rows of the unpruned QP, sweeps, rows with a positive multiplier, robots stopped,
#: QPs finished by the exact solver (:mod:`newtonform.safety.exact`), QPs relaxed.
INFO_SIZE = 7

#: Class-K functions of the barrier rows (``alpha(h) = gain h^e``, odd extension) by name,
#: with their exponent (``power`` takes the exponent given).
CLASS_K = {"linear": 1.0, "cubic": 3.0, "power": None}


class FilterStatus(enum.IntEnum):
    """Outcome of one filtered trial (the integer codes of :func:`cbf_filter_trial`)."""

    OK = OK
    INFEASIBLE = INFEASIBLE
    MAX_ITER = MAX_ITER
    INVALID = INVALID
    RELAXED = RELAXED

    @property
    def message(self) -> str:
        return {
            FilterStatus.OK: "solved: the KKT conditions hold to the tolerance",
            FilterStatus.INFEASIBLE: (
                "infeasible: no move within the step sizes satisfies the barrier rows (the state is "
                "unsafe: robots overlap each other or an obstacle); the robots were stopped"
            ),
            FilterStatus.MAX_ITER: (
                "not converged within max_sweeps; the robots were stopped (raise max_sweeps or tol)"
            ),
            FilterStatus.INVALID: (
                "non-finite position or move, or a negative step size; the robots were stopped"
            ),
            FilterStatus.RELAXED: (
                "relaxed: the rows were infeasible; the violated rows' right sides were scaled by the "
                "largest factor in [0, 1] that makes them feasible, and the robots moved"
            ),
        }[self]


# ---------------------------------------------------------------------- speed polytope
@functools.cache
def speed_polytope(dim: int, n_faces: int | None = None) -> tuple[np.ndarray, float]:
    """Unit face normals of the speed polytope and its vertex ratio.

    Parameters
    ----------
    dim : int
        2 or 3.
    n_faces : int or None
        2-D: any ``n_faces >= 3`` (default 8: faces at angles ``2 pi f / n_faces``).
        3-D: 6 (cube), 14 (cube and octahedron directions) or 26 (default: all
        non-zero directions of ``{-1, 0, 1}^3``).

    Returns
    -------
    normals : (n_faces, dim)
        Read-only unit normals; the polytope is ``{v : normals @ v <= 1}``.
    vertex_ratio : float
        Its circumradius (largest ``||v||``): ``1 / cos(pi / n_faces)`` in 2-D,
        ``sqrt(3)``, 1.2393 and 1.1281 in 3-D.
    """
    if dim == 2:
        m = 8 if n_faces is None else n_faces
        if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 3:
            raise InputError(f"The 'n_faces' parameter must be an int >= 3 in 2-D. Got {n_faces!r} instead.")
        a = 2.0 * np.pi * np.arange(m) / m
        normals = np.stack([np.cos(a), np.sin(a)], axis=1)
        ratio = 1.0 / math.cos(math.pi / m)
    elif dim == 3:
        m = 26 if n_faces is None else n_faces
        keep = {6: (1,), 14: (1, 3), 26: (1, 2, 3)}
        if m not in keep:
            raise InputError(f"The 'n_faces' parameter must be 6, 14 or 26 in 3-D. Got {n_faces!r} instead.")
        vs = [v for v in itertools.product((-1.0, 0.0, 1.0), repeat=3) if np.count_nonzero(v) in keep[m]]
        normals = np.array(vs) / np.linalg.norm(vs, axis=1)[:, None]
        ratio = 0.0
        for tri in itertools.combinations(range(m), 3):
            mat = normals[list(tri)]
            if abs(np.linalg.det(mat)) < 1e-9:
                continue
            v = np.linalg.solve(mat, np.ones(3))
            if np.all(normals @ v <= 1.0 + 1e-9):
                ratio = max(ratio, float(np.linalg.norm(v)))
    else:
        raise InputError(f"The safety filter works in 2 or 3 dimensions. Got dim = {dim!r}.")
    normals = np.ascontiguousarray(normals, dtype=float)
    normals.setflags(write=False)
    return normals, ratio


def workspace(
    n_robots: int, dim: int, n_obstacles: int, n_faces: int, decentralized: bool = False, n_pairs=None
):
    """Work arrays ``(iwork, fwork)`` for :func:`cbf_filter_trial` (reusable across calls).

    ``n_obstacles`` counts all obstacles (balls, boxes and polygons) and walls; ``n_faces`` is the
    number of rows of the speed polytope. ``n_pairs``: the candidate pairs of
    :func:`cbf_filter_trial_listed` (``len(nbr) // 2``); default every pair.
    """
    if decentralized:
        m = max(n_robots - 1, 0) + n_obstacles + n_faces
    elif n_pairs is not None:
        m = (2 * int(n_pairs) + 1) // 2 + n_robots * (n_obstacles + n_faces)
    else:
        m = n_robots * (n_robots - 1) // 2 + n_robots * (n_obstacles + n_faces)
    return np.empty(2 * m + n_robots, dtype=np.int64), np.empty(m * (dim + 3) + n_robots + dim)


# ---------------------------------------------------------------------- geometry kernels
@njit(**JIT)
def _ball_sd(p, ball, g):
    dim = p.shape[0]
    s2 = 0.0
    for c in range(dim):
        v = p[c] - ball[c]
        s2 += v * v
    r = np.sqrt(s2)
    if r > 0.0:
        for c in range(dim):
            g[c] = (p[c] - ball[c]) / r
    else:
        for c in range(dim):
            g[c] = 0.0
        g[0] = 1.0
    return r - ball[dim]


@njit(**JIT)
def _box_sd(p, box, g):
    dim = p.shape[0]
    out2 = 0.0
    for c in range(dim):
        v = 0.0
        if p[c] < box[0, c]:
            v = p[c] - box[0, c]
        elif p[c] > box[1, c]:
            v = p[c] - box[1, c]
        g[c] = v
        out2 += v * v
    if out2 > 0.0:
        r = np.sqrt(out2)
        for c in range(dim):
            g[c] /= r
        return r
    best = -np.inf
    kb = 0
    for k in range(2 * dim):
        c = k % dim
        f = box[0, c] - p[c] if k < dim else p[c] - box[1, c]
        if f > best:
            best = f
            kb = k
    for c in range(dim):
        g[c] = 0.0
    g[kb % dim] = -1.0 if kb < dim else 1.0
    return best


@njit(**JIT)
def _polygon_sd(p, verts, count, g):
    fmax = -np.inf
    gx = gy = 0.0
    dmin2 = np.inf
    qx = qy = 0.0
    for k in range(count):
        k1 = k + 1 if k + 1 < count else 0
        ex = verts[k1, 0] - verts[k, 0]
        ey = verts[k1, 1] - verts[k, 1]
        ln2 = ex * ex + ey * ey
        ln = np.sqrt(ln2)
        nx = ey / ln
        ny = -ex / ln
        rx = p[0] - verts[k, 0]
        ry = p[1] - verts[k, 1]
        f = rx * nx + ry * ny
        if f > fmax:
            fmax = f
            gx = nx
            gy = ny
        t = (rx * ex + ry * ey) / ln2
        t = min(max(t, 0.0), 1.0)
        dx = rx - t * ex
        dy = ry - t * ey
        d2 = dx * dx + dy * dy
        if d2 < dmin2:
            dmin2 = d2
            qx = dx
            qy = dy
    if fmax <= 0.0:
        g[0] = gx
        g[1] = gy
        return fmax
    d = np.sqrt(dmin2)
    g[0] = qx / d
    g[1] = qy / d
    return d


@njit(**JIT)
def _obstacle_sd(p, k, balls, boxes, polys, counts, g):
    """Signed distance of ``p`` to obstacle ``k`` (balls, then boxes, then polygons); unit normal to ``g``."""
    nb = balls.shape[0]
    nx = boxes.shape[0]
    if k < nb:
        return _ball_sd(p, balls[k], g)
    if k < nb + nx:
        return _box_sd(p, boxes[k - nb], g)
    return _polygon_sd(p, polys[k - nb - nx], counts[k - nb - nx], g)


@njit(**JIT)
def obstacle_distance(points, balls, boxes, polys, counts, out_s, out_g):
    """Compiled signed distances and normals of ``points`` (m, dim) to every obstacle.

    ``out_s`` (m, n_obstacles), ``out_g`` (m, n_obstacles, dim); obstacles in kernel
    order: balls, boxes, polygons (:meth:`newtonform.world.World.kernel_arrays`).
    """
    n_obs = balls.shape[0] + boxes.shape[0] + counts.shape[0]
    for a in range(points.shape[0]):
        for k in range(n_obs):
            out_s[a, k] = _obstacle_sd(points[a], k, balls, boxes, polys, counts, out_g[a, k])


# ---------------------------------------------------------------------- solver
@njit(**JIT)
def _row_dot(k, ri, rj, coef, u):
    i = ri[k]
    j = rj[k]
    ax = 0.0
    for c in range(u.shape[1]):
        ax += coef[k, c] * u[i, c]
    if j >= 0:
        for c in range(u.shape[1]):
            ax -= coef[k, c] * u[j, c]
    return ax


@njit(**JIT)
def _speed_block_idle(k, nf, i, face, mu, u):
    """Whether the ``nf`` speed rows from ``k`` (robot ``i``) are all slack with zero multipliers.

    ``||u_i|| <= face`` puts ``u_i`` in the polytope's inscribed ball, so no face is
    violated and, with zero multipliers, a sweep over them would change nothing.
    """
    for f in range(nf):
        if mu[k + f] != 0.0:
            return False
    s2 = 0.0
    for c in range(u.shape[1]):
        s2 += u[i, c] * u[i, c]
    return s2 <= face * face


@njit(**JIT)
def _hildreth(
    m, ri, rj, coef, b, nrm2, mu, u, u0, act, rad, tol_v, tol_c, max_sweeps, farkas, nf, fmin, info
):
    """Dual coordinate ascent for ``min ||u - u0||^2`` s.t. the ``m`` rows; ``u`` starts at ``u0``.

    Speed rows come in blocks of ``nf`` rows of one robot, marked ``rj = -2`` on the
    first row and ``-3`` on the others; ``fmin`` is the smallest face of a block over its
    first (the speed polytope's inradius over the first face's distance). The KKT check
    runs after sweeps whose largest
    multiplier change is below ``sqrt(tol_c)`` and every 8th sweep. Returns OK,
    INFEASIBLE (Farkas certificate) or MAX_ITER; ``info[2]`` the sweeps, ``info[3]``
    the rows with a positive multiplier.
    """
    dim = u.shape[1]
    n = u.shape[0]
    for k in range(m):
        mu[k] = 0.0
    r_tot = 0.0
    for i in range(n):
        if act[i]:
            r_tot += rad[i] * rad[i]
    r_tot = np.sqrt(r_tot)
    status = MAX_ITER
    sweeps = 0
    gate = np.sqrt(tol_c)
    for sweep in range(max_sweeps):
        sweeps = sweep + 1
        big = 0.0
        k = 0
        while k < m:
            if rj[k] == -2 and _speed_block_idle(k, nf, ri[k], b[k] * fmin, mu, u):
                k += nf
                continue
            delta = OMEGA * (_row_dot(k, ri, rj, coef, u) - b[k]) / nrm2[k]
            if delta < -mu[k]:
                delta = -mu[k]
            if delta != 0.0:
                mu[k] += delta
                big = max(big, abs(delta))
                i = ri[k]
                j = rj[k]
                for c in range(dim):
                    u[i, c] -= delta * coef[k, c]
                if j >= 0:
                    for c in range(dim):
                        u[j, c] += delta * coef[k, c]
            k += 1
        if big > gate and (sweep & 7) != 7:
            continue
        viol = 0.0
        comp = 0.0
        k = 0
        while k < m:
            if rj[k] == -2 and _speed_block_idle(k, nf, ri[k], b[k] * fmin, mu, u):
                k += nf
                continue
            r = _row_dot(k, ri, rj, coef, u) - b[k]
            if r > viol:
                viol = r
            elif mu[k] * -r > comp:
                comp = mu[k] * -r
            k += 1
        if viol <= tol_v and comp <= tol_c:
            status = OK
            break
        if farkas and viol > tol_v and (sweep & 7) == 7:
            mub = 0.0
            mub_abs = 0.0
            for k in range(m):
                mub += mu[k] * b[k]
                mub_abs += mu[k] * abs(b[k])
            v2 = 0.0
            for i in range(n):
                if act[i]:
                    for c in range(dim):
                        dv = u0[i, c] - u[i, c]
                        v2 += dv * dv
            bound = np.sqrt(v2) * r_tot
            if mub + bound < -1e-9 * (mub_abs + bound):
                status = INFEASIBLE
                break
    n_act = 0
    for k in range(m):
        n_act += mu[k] > 0.0
    info[2] = max(info[2], sweeps)
    info[3] += n_act
    return status


@njit(**JIT)
def _split_work(m_max, n, dim, iwork, fwork):
    ri = iwork[:m_max]
    rj = iwork[m_max : 2 * m_max]
    act = iwork[2 * m_max : 2 * m_max + n]
    coef = fwork[: m_max * dim].reshape((m_max, dim))
    o = m_max * dim
    b = fwork[o : o + m_max]
    nrm2 = fwork[o + m_max : o + 2 * m_max]
    mu = fwork[o + 2 * m_max : o + 3 * m_max]
    rad = fwork[o + 3 * m_max : o + 3 * m_max + n]
    g = fwork[o + 3 * m_max + n : o + 3 * m_max + n + dim]
    return ri, rj, act, coef, b, nrm2, mu, rad, g


@njit(**JIT)
def _outside_polytope(v, dirs, face):
    for f in range(dirs.shape[0]):
        s = 0.0
        for c in range(v.shape[0]):
            s += dirs[f, c] * v[c]
        if s > face:
            return True
    return False


@njit(**JIT)
def _class_k(gain, h, e):
    """``alpha(h) = gain h^e`` extended as an odd function (negative for ``h < 0``)."""
    if e == 1.0:
        return gain * h
    if e == 3.0:
        return gain * (h * h * h)
    a = abs(h) ** e
    return gain * a if h >= 0.0 else -gain * a


@njit(**JIT)
def _finish(status, m, ri, rj, coef, b, u0, scale, relax, out_u, info):
    """After Hildreth: solve exactly what it left (MAX_ITER or INFEASIBLE), relaxing if asked.

    Returns OK, RELAXED or INFEASIBLE (:mod:`newtonform.safety.exact`).
    """
    if status == OK:
        return OK
    info[5] += 1
    ok, theta = exact_solve(m, ri, rj, coef, b, u0, scale, relax, out_u)
    if not ok:
        return INFEASIBLE
    if theta < 1.0:
        info[6] += 1
        return RELAXED
    return OK


@njit(**JIT)
def _coincident(coincident, relax, status, info):
    """A coincident pair with ``h < 0`` has no row (no direction to separate along): its QP is
    INFEASIBLE without ``relax``; with it, a solved QP counts as RELAXED."""
    if not coincident:
        return status
    if not relax:
        return INFEASIBLE
    if status == OK:
        info[6] += 1
        return RELAXED
    return status


@njit(**JIT)
def _central(
    p,
    u_nom,
    lam,
    ds,
    clear,
    kexp,
    g_pair,
    g_obs,
    g_wall,
    balls,
    boxes,
    polys,
    counts,
    walls,
    dirs,
    face_b,
    vratio,
    prune,
    relax,
    tol,
    max_sweeps,
    out_u,
    iwork,
    fwork,
    info,
    start,
    nbr,
):
    n, dim = p.shape
    n_obs = balls.shape[0] + boxes.shape[0] + counts.shape[0]
    n_w = walls.shape[0]
    nf = dirs.shape[0]
    listed = start.shape[0] == n + 1
    if listed:
        m_max = (nbr.shape[0] + 1) // 2 + n * (n_obs + n_w + nf)
    else:
        m_max = n * (n - 1) // 2 + n * (n_obs + n_w + nf)
    ri, rj, act, coef, b, nrm2, mu, rad, g = _split_work(m_max, n, dim, iwork, fwork)
    fmax = 0.0
    fmin = np.inf
    for f in range(nf):
        fmax = max(fmax, face_b[f])
        fmin = min(fmin, face_b[f])
    for i in range(n):
        rad[i] = vratio * fmax * lam[i]
        act[i] = 0 if prune else 1
    m = 0
    impossible = False
    coincident = False
    for i in range(n):
        a0 = start[i] if listed else i + 1
        a1 = start[i + 1] if listed else n
        for a in range(a0, a1):
            j = nbr[a] if listed else a
            if j <= i:
                continue
            dn2 = 0.0
            for c in range(dim):
                dv = p[i, c] - p[j, c]
                dn2 += dv * dv
            h = dn2 - ds * ds
            dn = np.sqrt(dn2)
            if dn == 0.0:
                coincident = coincident or h < 0.0
                continue
            beta = _class_k(g_pair, h, kexp) / (2.0 * dn)
            if prune and beta > rad[i] + rad[j]:
                continue
            impossible = impossible or beta < -(rad[i] + rad[j])
            ri[m] = i
            rj[m] = j
            for c in range(dim):
                coef[m, c] = -(p[i, c] - p[j, c]) / dn
            b[m] = beta
            nrm2[m] = 2.0
            act[i] = 1
            act[j] = 1
            m += 1
        for k in range(n_obs):
            s = _obstacle_sd(p[i], k, balls, boxes, polys, counts, g)
            beta = _class_k(g_obs, s - clear, kexp)
            if prune and beta > rad[i]:
                continue
            impossible = impossible or beta < -rad[i]
            ri[m] = i
            rj[m] = -1
            for c in range(dim):
                coef[m, c] = -g[c]
            b[m] = beta
            nrm2[m] = 1.0
            act[i] = 1
            m += 1
        for k in range(n_w):
            s = walls[k, dim]
            for c in range(dim):
                s -= walls[k, c] * p[i, c]
            beta = _class_k(g_wall, s - clear, kexp)
            if prune and beta > rad[i]:
                continue
            impossible = impossible or beta < -rad[i]
            ri[m] = i
            rj[m] = -1
            for c in range(dim):
                coef[m, c] = walls[k, c]
            b[m] = beta
            nrm2[m] = 1.0
            act[i] = 1
            m += 1
    scale = 0.0
    for i in range(n):
        if not act[i]:
            for f in range(nf):
                v = 0.0
                for c in range(dim):
                    v += dirs[f, c] * u_nom[i, c]
                if v > face_b[f] * lam[i]:
                    act[i] = 1
        if act[i]:
            scale = max(scale, rad[i])
            for c in range(dim):
                scale = max(scale, abs(u_nom[i, c]))
            for f in range(nf):
                ri[m] = i
                rj[m] = -2 if f == 0 else -3
                for c in range(dim):
                    coef[m, c] = dirs[f, c]
                b[m] = face_b[f] * lam[i]
                nrm2[m] = 1.0
                m += 1
    info[0] = m
    info[1] = n * (n - 1) // 2 + n * (n_obs + n_w + nf)
    for i in range(n):
        for c in range(dim):
            out_u[i, c] = u_nom[i, c]
    if m == 0 or scale == 0.0:
        if impossible:
            return INFEASIBLE
        return _coincident(coincident, relax, OK, info)
    if impossible:
        status = INFEASIBLE
    else:
        status = _hildreth(
            m,
            ri,
            rj,
            coef,
            b,
            nrm2,
            mu,
            out_u,
            u_nom,
            act,
            rad,
            tol * scale,
            tol * scale * scale,
            max_sweeps,
            True,
            nf,
            fmin / face_b[0] if face_b[0] > 0.0 else 0.0,
            info,
        )
    return _coincident(
        coincident, relax, _finish(status, m, ri, rj, coef, b, u_nom, scale, relax, out_u, info), info
    )


@njit(**JIT)
def _decentral(
    p,
    u_nom,
    lam,
    ds,
    clear,
    kexp,
    g_pair,
    g_obs,
    g_wall,
    balls,
    boxes,
    polys,
    counts,
    walls,
    dirs,
    face_b,
    vratio,
    prune,
    relax,
    tol,
    max_sweeps,
    out_u,
    iwork,
    fwork,
    info,
    start,
    nbr,
):
    n, dim = p.shape
    n_obs = balls.shape[0] + boxes.shape[0] + counts.shape[0]
    n_w = walls.shape[0]
    nf = dirs.shape[0]
    listed = start.shape[0] == n + 1
    m_max = max(n - 1, 0) + n_obs + n_w + nf
    ri, rj, act, coef, b, nrm2, mu, rad, g = _split_work(m_max, n, dim, iwork, fwork)
    fmax = 0.0
    fmin = np.inf
    for f in range(nf):
        fmax = max(fmax, face_b[f])
        fmin = min(fmin, face_b[f])
    worst = OK
    info[1] = n * (n - 1 + n_obs + n_w + nf)
    for i in range(n):
        for c in range(dim):
            out_u[i, c] = u_nom[i, c]
        rad[i] = vratio * fmax * lam[i]
    for i in range(n):
        for a in range(n):
            act[a] = 0
        m = 0
        impossible = False
        coincident = False
        a0 = start[i] if listed else 0
        a1 = start[i + 1] if listed else n
        for a in range(a0, a1):
            j = nbr[a] if listed else a
            if j == i:
                continue
            dn2 = 0.0
            for c in range(dim):
                dv = p[i, c] - p[j, c]
                dn2 += dv * dv
            h = dn2 - ds * ds
            dn = np.sqrt(dn2)
            if dn == 0.0:
                coincident = coincident or h < 0.0
                continue
            beta = _class_k(g_pair, h, kexp) / (4.0 * dn)
            if prune and beta > rad[i]:
                continue
            impossible = impossible or beta < -rad[i]
            ri[m] = i
            rj[m] = -1
            for c in range(dim):
                coef[m, c] = -(p[i, c] - p[j, c]) / dn
            b[m] = beta
            nrm2[m] = 1.0
            m += 1
        for k in range(n_obs):
            s = _obstacle_sd(p[i], k, balls, boxes, polys, counts, g)
            beta = _class_k(g_obs, s - clear, kexp)
            if prune and beta > rad[i]:
                continue
            impossible = impossible or beta < -rad[i]
            ri[m] = i
            rj[m] = -1
            for c in range(dim):
                coef[m, c] = -g[c]
            b[m] = beta
            nrm2[m] = 1.0
            m += 1
        for k in range(n_w):
            s = walls[k, dim]
            for c in range(dim):
                s -= walls[k, c] * p[i, c]
            beta = _class_k(g_wall, s - clear, kexp)
            if prune and beta > rad[i]:
                continue
            impossible = impossible or beta < -rad[i]
            ri[m] = i
            rj[m] = -1
            for c in range(dim):
                coef[m, c] = walls[k, c]
            b[m] = beta
            nrm2[m] = 1.0
            m += 1
        outside = False
        for f in range(nf):
            v = 0.0
            for c in range(dim):
                v += dirs[f, c] * u_nom[i, c]
            if v > face_b[f] * lam[i]:
                outside = True
        if m > 0 or not prune or outside:
            act[i] = 1
            for f in range(nf):
                ri[m] = i
                rj[m] = -2 if f == 0 else -3
                for c in range(dim):
                    coef[m, c] = dirs[f, c]
                b[m] = face_b[f] * lam[i]
                nrm2[m] = 1.0
                m += 1
        info[0] += m
        status = OK
        scale = rad[i]
        for c in range(dim):
            scale = max(scale, abs(u_nom[i, c]))
        if impossible:
            status = INFEASIBLE
        elif m > 0 and scale > 0.0:
            status = _hildreth(
                m,
                ri,
                rj,
                coef,
                b,
                nrm2,
                mu,
                out_u,
                u_nom,
                act,
                rad,
                tol * scale,
                tol * scale * scale,
                max_sweeps,
                True,
                nf,
                fmin / face_b[0] if face_b[0] > 0.0 else 0.0,
                info,
            )
        if m > 0 and scale > 0.0:
            status = _finish(status, m, ri, rj, coef, b, u_nom, scale, relax, out_u, info)
        status = _coincident(coincident, relax, status, info)
        if status == RELAXED and worst == OK:
            worst = RELAXED
        if status != OK and status != RELAXED:
            for c in range(dim):
                out_u[i, c] = 0.0
            info[4] += 1
            if worst in (OK, RELAXED) or status == INFEASIBLE:
                worst = status
    return worst


@njit(**JIT)
def barrier_filter_trial(
    p,
    u_nom,
    lam,
    ds,
    clear,
    kexp,
    g_pair,
    g_obs,
    g_wall,
    balls,
    boxes,
    polys,
    counts,
    walls,
    dirs,
    face_b,
    vertex_ratio,
    prune,
    decentralized,
    relax,
    tol,
    max_sweeps,
    out_u,
    iwork,
    fwork,
    info,
    start,
    nbr,
):
    """Filter the moves of one trial: the general barrier QP (class-K function, walls, faces).

    Rows (``docs/safety.md``), with ``alpha_g(h) = g sign(h) |h|^kexp``::

        -(d_ij / |d_ij|)^T (u_i - u_j) <= alpha_{g_pair}(|d_ij|^2 - ds^2) / (2 |d_ij|)
        -g_io^T u_i                   <= alpha_{g_obs}(s_o(p_i) - clear)
        n_w^T u_i                     <= alpha_{g_wall}(c_w - n_w^T p_i - clear)
        dirs_f^T u_i                  <= face_b[f] lam_i

    Parameters
    ----------
    p, u_nom : (n_robots, dim) float64
    lam : (n_robots,) float64
    ds, clear : float
        Centre distance kept between robots; distance kept from obstacles and walls.
    kexp : float > 0
        Exponent of the class-K function (1 linear, 3 cubic).
    g_pair, g_obs, g_wall : float > 0
        Gains of the pair, obstacle and wall rows (per step: moves per step).
    balls, boxes, polys, counts
        Obstacles (:meth:`newtonform.world.World.kernel_arrays`).
    walls : (n_walls, dim + 1)
        Half-planes ``n^T x <= c`` (unit ``n``) the robots stay in, rows ``[n, c]``
        (:meth:`newtonform.world.World.wall_arrays`).
    dirs : (n_faces, dim)
        Unit normals of the speed polytope.
    face_b : (n_faces,)
        Face ``f`` at ``face_b[f] lam_i``.
    vertex_ratio : float
        Circumradius of ``{v : dirs v <= 1}``.
    prune, decentralized, tol, max_sweeps, out_u, iwork, fwork, start, nbr
        As in :func:`cbf_filter_trial_listed` (``iwork``, ``fwork`` from
        :func:`workspace` with the walls counted in ``n_obstacles``).
    relax : bool
        Infeasible rows: relax the violated rows minimally (status RELAXED) instead of
        stopping (status INFEASIBLE) (:mod:`newtonform.safety.exact`).
    info : (INFO_SIZE,) int64

    Returns
    -------
    status : int
        OK, RELAXED, INFEASIBLE or INVALID. MAX_ITER no longer ends a trial: the exact
        solver finishes the QPs that Hildreth's sweeps leave unconverged.
    """
    n, dim = p.shape
    for k in range(info.shape[0]):
        info[k] = 0
    finite = np.isfinite(ds) and np.isfinite(clear) and np.isfinite(g_pair)
    finite = finite and np.isfinite(g_obs) and np.isfinite(g_wall) and np.isfinite(kexp)
    for i in range(n):
        finite = finite and np.isfinite(lam[i]) and lam[i] >= 0.0
        for c in range(dim):
            finite = finite and np.isfinite(p[i, c]) and np.isfinite(u_nom[i, c])
    if not finite:
        for i in range(n):
            for c in range(dim):
                out_u[i, c] = 0.0
        info[4] = n
        return INVALID
    if decentralized:
        return _decentral(
            p, u_nom, lam, ds, clear, kexp, g_pair, g_obs, g_wall, balls, boxes, polys, counts, walls,
            dirs, face_b, vertex_ratio, prune, relax, tol, max_sweeps, out_u, iwork, fwork, info, start, nbr,
        )  # fmt: skip
    status = _central(
        p, u_nom, lam, ds, clear, kexp, g_pair, g_obs, g_wall, balls, boxes, polys, counts, walls,
        dirs, face_b, vertex_ratio, prune, relax, tol, max_sweeps, out_u, iwork, fwork, info, start, nbr,
    )  # fmt: skip
    if status != OK and status != RELAXED:
        for i in range(n):
            for c in range(dim):
                out_u[i, c] = 0.0
        info[4] = n
    return status


@njit(**JIT)
def cbf_filter_trial_listed(
    p,
    u_nom,
    lam,
    robot_radius,
    margin,
    gamma,
    balls,
    boxes,
    polys,
    counts,
    dirs,
    face_scale,
    vertex_ratio,
    prune,
    decentralized,
    tol,
    max_sweeps,
    out_u,
    iwork,
    fwork,
    info,
    start,
    nbr,
):
    """:func:`cbf_filter_trial` with the candidate pairs given as neighbour lists.

    ``start`` (n_robots + 1,) and ``nbr`` int64 are the CSR lists of
    :func:`newtonform.safety.grid.neighbor_lists` (every pair within
    :func:`newtonform.safety.grid.pair_cutoff`, both directions); pairs outside them are
    taken as pruned, which is exact when ``prune`` is True and the lists cover the cutoff.
    ``start`` of another length than ``n_robots + 1`` (an empty array) means every pair.
    The work arrays come from :func:`workspace` with ``n_pairs = len(nbr) // 2``.
    The other arguments and the result are those of :func:`cbf_filter_trial`.

    Parameters
    ----------
    p, u_nom : (n_robots, dim) float64
        Positions and nominal moves (the law's step, ``||u_nom_i|| <= lam_i`` normally).
    lam : (n_robots,) float64
        Step sizes, ``>= 0``.
    robot_radius, margin, gamma : float
        ``D_s = 2 robot_radius + margin``, obstacle clearance ``robot_radius + margin``,
        barrier gain ``0 < gamma <= 1``.
    balls : (n_balls, dim + 1)
        Circles (2-D) or spheres (3-D), rows ``[c_1, ..., c_dim, r]``.
    boxes : (n_boxes, 2, dim)
        Axis-aligned boxes, ``[lo, hi]``.
    polys : (n_polygons, max_vertices, 2)
        Convex polygons, counter-clockwise, zero-padded (2-D only; ``(0, 1, 2)`` otherwise).
    counts : (n_polygons,) int64
        Vertices of each polygon.
    dirs : (n_faces, dim)
        Unit normals of the speed polytope (:func:`speed_polytope`).
    face_scale, vertex_ratio : float
        Faces at ``face_scale * lam_i`` (1 outer, ``1 / vertex_ratio`` inner); the
        polytope's circumradius over its inradius.
    prune : bool
        Drop the rows that cannot bind (exact, module docstring).
    decentralized : bool
        Each robot solves its own QP with the other robots' moves fixed at 0 and half
        the pair budget, ``-2 d_ij^T u_i <= gamma h_ij / 2`` (obstacle rows unchanged).
        The two halves add up to the centralized pair row, so the guarantee is the same,
        and a robot whose QP fails stops alone: with ``u_i = 0`` the pair row still holds
        through the other robot's half.
    tol : float
        Relative KKT tolerance (1e-12).
    max_sweeps : int
        Cap on Hildreth sweeps (per robot when decentralized).
    out_u : (n_robots, dim)
        Out: the filtered moves (zero for the robots stopped by the fallback).
    iwork, fwork : int64 and float64 1-D work arrays from :func:`workspace`.
    info : (INFO_SIZE,) int64
        Out: rows kept, rows of the unpruned QP, sweeps (max), rows with a positive
        multiplier, robots stopped.

    Returns
    -------
    status : int
        OK, INFEASIBLE or INVALID (non-finite input or negative step size); a QP that
        Hildreth's sweeps leave unconverged after ``max_sweeps`` is finished by the exact
        solver (:mod:`newtonform.safety.exact`), so MAX_ITER is no longer returned.
    """
    nf = dirs.shape[0]
    return barrier_filter_trial(
        p, u_nom, lam, 2.0 * robot_radius + margin, robot_radius + margin, 1.0, gamma, gamma, gamma,
        balls, boxes, polys, counts, np.zeros((0, p.shape[1] + 1)), dirs, np.full(nf, face_scale),
        vertex_ratio, prune, decentralized, False, tol, max_sweeps, out_u, iwork, fwork, info, start, nbr,
    )  # fmt: skip


@njit(**JIT)
def cbf_filter_trial(
    p,
    u_nom,
    lam,
    robot_radius,
    margin,
    gamma,
    balls,
    boxes,
    polys,
    counts,
    dirs,
    face_scale,
    vertex_ratio,
    prune,
    decentralized,
    tol,
    max_sweeps,
    out_u,
    iwork,
    fwork,
    info,
):
    """Filter the moves of one trial; the compiled entry point for the engine.

    Parameters
    ----------
    p, u_nom : (n_robots, dim) float64
        Positions and nominal moves (the law's step, ``||u_nom_i|| <= lam_i`` normally).
    lam : (n_robots,) float64
        Step sizes, ``>= 0``.
    robot_radius, margin, gamma : float
        ``D_s = 2 robot_radius + margin``, obstacle clearance ``robot_radius + margin``,
        barrier gain ``0 < gamma <= 1``.
    balls : (n_balls, dim + 1)
        Circles (2-D) or spheres (3-D), rows ``[c_1, ..., c_dim, r]``.
    boxes : (n_boxes, 2, dim)
        Axis-aligned boxes, ``[lo, hi]``.
    polys : (n_polygons, max_vertices, 2)
        Convex polygons, counter-clockwise, zero-padded (2-D only; ``(0, 1, 2)`` otherwise).
    counts : (n_polygons,) int64
        Vertices of each polygon.
    dirs : (n_faces, dim)
        Unit normals of the speed polytope (:func:`speed_polytope`).
    face_scale, vertex_ratio : float
        Faces at ``face_scale * lam_i`` (1 outer, ``1 / vertex_ratio`` inner); the
        polytope's circumradius over its inradius.
    prune : bool
        Drop the rows that cannot bind (exact, module docstring).
    decentralized : bool
        Each robot solves its own QP with the other robots' moves fixed at 0 and half
        the pair budget, ``-2 d_ij^T u_i <= gamma h_ij / 2`` (obstacle rows unchanged).
        The two halves add up to the centralized pair row, so the guarantee is the same,
        and a robot whose QP fails stops alone: with ``u_i = 0`` the pair row still holds
        through the other robot's half.
    tol : float
        Relative KKT tolerance (1e-12).
    max_sweeps : int
        Cap on Hildreth sweeps (per robot when decentralized).
    out_u : (n_robots, dim)
        Out: the filtered moves (zero for the robots stopped by the fallback).
    iwork, fwork : int64 and float64 1-D work arrays from :func:`workspace`.
    info : (INFO_SIZE,) int64
        Out: rows kept, rows of the unpruned QP, sweeps (max), rows with a positive
        multiplier, robots stopped.

    Returns
    -------
    status : int
        OK, INFEASIBLE, MAX_ITER or INVALID (non-finite input or negative step size).
    """
    return cbf_filter_trial_listed(
        p,
        u_nom,
        lam,
        robot_radius,
        margin,
        gamma,
        balls,
        boxes,
        polys,
        counts,
        dirs,
        face_scale,
        vertex_ratio,
        prune,
        decentralized,
        tol,
        max_sweeps,
        out_u,
        iwork,
        fwork,
        info,
        np.empty(0, dtype=np.int64),
        np.empty(0, dtype=np.int64),
    )


@njit(**JIT)
def _filter_batch(
    pos, nom, lam, ds, clear, kexp, g_pair, g_obs, g_wall, balls, boxes, polys, counts, walls, dirs,
    face_b, vertex_ratio, prune, decentralized, relax, tol, max_sweeps, moves, status, infos, iwork, fwork,
):  # fmt: skip
    empty = np.empty(0, dtype=np.int64)
    for t in range(pos.shape[0]):
        status[t] = barrier_filter_trial(
            pos[t], nom[t], lam[t], ds, clear, kexp, g_pair, g_obs, g_wall, balls, boxes, polys, counts,
            walls, dirs, face_b, vertex_ratio, prune, decentralized, relax, tol, max_sweeps, moves[t],
            iwork, fwork, infos[t], empty, empty,
        )  # fmt: skip


# ---------------------------------------------------------------------- NumPy-facing API
def _empty_obstacles(dim):
    return (np.zeros((0, dim + 1)), np.zeros((0, 2, dim)), np.zeros((0, 1, 2)), np.zeros(0, dtype=np.int64))


#: Speed polytopes by name: faces at ``lam`` (outer), vertices at ``lam`` (inner), or the
#: Robotarium's octagon (its first face ``v_x <= lam``, the other seven at ``lam cos(pi / 8)``,
#: ``create_si_barrier_certificate``).
SPEED_POLYTOPES = ("outer", "inner", "rps")


def face_bounds(speed: str, dim: int, n_faces: int | None):
    """The speed polytope's normals ``(n_faces, dim)``, vertex ratio and face distances ``(n_faces,)``.

    Face ``f`` is at ``face_b[f] * lam_i`` (see :data:`SPEED_POLYTOPES`).
    """
    dirs, ratio = speed_polytope(dim, n_faces)
    if speed == "outer":
        fb = np.ones(dirs.shape[0])
    elif speed == "inner":
        fb = np.full(dirs.shape[0], 1.0 / ratio)
    else:
        if dim != 2 or dirs.shape[0] != 8:
            raise InputError(
                f"speed='rps' is the Robotarium's 2-D octagon (n_faces 8). Got dim {dim}, {n_faces!r}."
            )
        fb = np.full(8, math.cos(math.pi / 8))
        fb[0] = 1.0
    return dirs, ratio, fb


def _prepare(where, positions, nominal, step_sizes, robot_radius, margin, gamma, world, speed, n_faces,
             class_k="linear", dt=None):  # fmt: skip
    """Validate the common arguments of the filters; return arrays and the speed polytope."""
    pos = check_array(positions, "positions", where, shape=(None, None, None))
    n_trials, n, dim = pos.shape
    if dim not in (2, 3):
        raise InputError(f"The 'positions' parameter of {where} must be 2-D or 3-D. Got dim = {dim}.")
    nom = check_array(nominal, "nominal", where, shape=(n_trials, n, dim))
    lam = check_array(step_sizes, "step_sizes", where, shape=(n_trials, n))
    if np.any(lam < 0):
        bad = np.argwhere(lam < 0)[0]
        raise InputError(
            f"The 'step_sizes' parameter of {where} must be >= 0. Got {float(lam[tuple(bad)])!r} at index "
            f"{tuple(int(x) for x in bad)}."
        )
    r = check_float(robot_radius, "robot_radius", where, low=0.0)
    mg = check_float(margin, "margin", where, low=0.0)
    per_step_linear = class_k == "linear" and dt is None
    gm = check_float(gamma, "gamma", where, low=0.0, high=1.0 if per_step_linear else None, low_open=True)
    check_choice(speed, "speed", where, SPEED_POLYTOPES)
    if world is not None:
        from ..world import World

        if not isinstance(world, World):
            raise InputError(f"The 'world' parameter of {where} must be a World or None. Got {world!r}.")
        if world.dim != dim:
            raise InputError(f"The world of {where} is {world.dim}-D but the positions are {dim}-D.")
    dirs, ratio, fb = face_bounds(speed, dim, n_faces)
    face_scale = float(fb.min())
    return pos, nom, lam, r, mg, gm, dirs, ratio, face_scale


def kexp_of(class_k: str, exponent, where: str) -> float:
    """The exponent of the class-K function ``class_k`` (:data:`CLASS_K`), validated."""
    check_choice(class_k, "class_k", where, tuple(CLASS_K))
    if class_k == "power":
        if exponent is None:
            raise InputError(f"class_k='power' of {where} needs an exponent (class_k_exponent > 0).")
        return check_float(exponent, "class_k_exponent", where, low=0.0, low_open=True)
    if exponent is not None and float(exponent) != CLASS_K[class_k]:
        raise InputError(
            f"The 'class_k_exponent' parameter of {where} is for class_k='power'; class_k={class_k!r} has "
            f"exponent {CLASS_K[class_k]:g}. Got {exponent!r}."
        )
    return CLASS_K[class_k]


def filter_moves(
    positions,
    nominal,
    step_sizes,
    *,
    robot_radius: float,
    margin: float = 0.0,
    gamma: float = 0.5,
    world=None,
    speed: str = "outer",
    n_faces: int | None = None,
    decentralized: bool = False,
    prune: bool = True,
    tol: float = 1e-12,
    max_sweeps: int = 10_000,
    return_info: bool = False,
    pairs: str = "auto",
    class_k: str = "linear",
    class_k_exponent: float | None = None,
    obstacle_gain: float | None = None,
    wall_gain: float | None = None,
    dt: float | None = None,
    relax: bool = True,
    safe_distance: float | None = None,
    clearance: float | None = None,
):
    """Filter the nominal moves of a batch of trials through the barrier QP.

    Parameters
    ----------
    positions, nominal : (n_trials, n_robots, dim)
        Positions and nominal moves (dim 2 or 3).
    step_sizes : (n_trials, n_robots)
        ``lam_i >= 0``, the step cap of each robot.
    robot_radius : float
    margin : float
        Extra distance: pairs keep ``D_s = 2 robot_radius + margin`` between centres,
        robots keep ``robot_radius + margin`` from obstacles and walls.
    gamma : float > 0
        Gain of the pair rows. Linear, per step (``dt`` None): in (0, 1], and
        ``h(k + 1) >= (1 - gamma) h(k)``.
    world : newtonform.world.World or None
        Obstacles and walls (an arena is four walls).
    speed : {"outer", "inner", "rps"}
        Speed polytope around the disc ``||u_i|| <= lam_i`` (:data:`SPEED_POLYTOPES`).
    n_faces : int or None
        Faces of the speed polytope (:func:`speed_polytope`).
    decentralized : bool
        One QP per robot (see :func:`cbf_filter_trial`).
    prune : bool
        Exact pruning of the rows that cannot bind.
    tol : float
        Relative KKT tolerance.
    max_sweeps : int
        Hildreth sweeps before the exact solver finishes the QP.
    return_info : bool
        Also return ``info`` (n_trials, INFO_SIZE): rows kept, rows unpruned, sweeps,
        rows with a positive multiplier, robots stopped, exact solves, relaxed QPs.
    pairs : {"auto", "all", "grid"}
        How the candidate pairs are found: ``"all"`` tests every pair (O(n^2) per
        trial), ``"grid"`` takes them from a cell grid of side
        :func:`newtonform.safety.grid.pair_cutoff` (O(n); exact with ``prune``, the
        same moves; linear class-K only), ``"auto"`` the grid from
        :data:`GRID_MIN_ROBOTS` robots on (linear class-K only).
    class_k : {"linear", "cubic", "power"}
        ``alpha(h) = gain h^e`` (odd extension to ``h < 0``) with ``e`` 1, 3 or
        ``class_k_exponent``: the rows are ``-2 d^T (u_i - u_j) <= alpha(h)``.
    class_k_exponent : float, optional
        ``e`` of ``class_k="power"``.
    obstacle_gain, wall_gain : float, optional
        Gains of the obstacle and wall rows (default ``gamma``).
    dt : float, optional
        Velocity form: the gains are per second and the rows are posed on the
        velocities ``u / dt`` (``-2 d^T (v_i - v_j) <= alpha(h)`` in m/s), that is on
        the moves with every gain times ``dt``. Step sizes stay moves per step
        (a speed limit ``v_max`` is ``lam = v_max dt``).
    relax : bool
        Infeasible QPs: relax the violated rows minimally and move (status RELAXED)
        instead of stopping the trial (status INFEASIBLE) (:mod:`newtonform.safety.exact`).
    safe_distance, clearance : float, optional
        Override ``D_s`` and the obstacle/wall clearance (the Robotarium keeps
        ``safety_radius`` between centres and ``safety_radius / 2`` from its walls).

    Returns
    -------
    moves : (n_trials, n_robots, dim)
        Filtered moves; all zero for a trial whose status is INFEASIBLE or INVALID.
    status : (n_trials,) int64
        :class:`FilterStatus` codes.
    """
    where = "filter_moves"
    if dt is not None:
        dt = check_float(dt, "dt", where, low=0.0, low_open=True)
    pos, nom, lam, r, mg, gm, dirs, ratio, _ = _prepare(
        where, positions, nominal, step_sizes, robot_radius, margin, gamma, world, speed, n_faces, class_k, dt
    )
    kexp = kexp_of(class_k, class_k_exponent, where)
    _, _, face_b = face_bounds(speed, pos.shape[2], n_faces)
    g_obs = (
        gm
        if obstacle_gain is None
        else check_float(obstacle_gain, "obstacle_gain", where, low=0.0, low_open=True)
    )
    g_wall = gm if wall_gain is None else check_float(wall_gain, "wall_gain", where, low=0.0, low_open=True)
    g_pair = gm
    if dt is not None:
        g_pair, g_obs, g_wall = g_pair * dt, g_obs * dt, g_wall * dt
    ds = (
        2.0 * r + mg if safe_distance is None else check_float(safe_distance, "safe_distance", where, low=0.0)
    )
    clear = r + mg if clearance is None else check_float(clearance, "clearance", where)
    tol = check_float(tol, "tol", where, low=0.0, low_open=True)
    max_sweeps = check_int(max_sweeps, "max_sweeps", where, low=1)
    check_choice(pairs, "pairs", where, ("auto", "all", "grid"))
    n_trials, n, dim = pos.shape
    obs = _empty_obstacles(dim) if world is None else world.kernel_arrays()
    walls = np.zeros((0, dim + 1)) if world is None else world.wall_arrays()
    n_obs = (0 if world is None else world.n_obstacles) + walls.shape[0]
    moves = np.empty_like(pos)
    status = np.empty(n_trials, dtype=np.int64)
    infos = np.zeros((n_trials, INFO_SIZE), dtype=np.int64)
    linear = kexp == 1.0
    if pairs == "grid" and not linear:
        raise InputError(
            f"pairs='grid' of {where} needs the linear class-K function. Got class_k={class_k!r}."
        )
    use_grid = bool(prune) and linear and (pairs == "grid" or (pairs == "auto" and n >= GRID_MIN_ROBOTS))
    args = (kexp, g_pair, g_obs, g_wall, *obs, walls, dirs, face_b, ratio, bool(prune), bool(decentralized))
    if use_grid:
        from .grid import neighbor_lists, pair_cutoff

        for t in range(n_trials):
            lam_t = np.ascontiguousarray(lam[t])
            if not (np.all(np.isfinite(pos[t])) and np.all(np.isfinite(lam_t))):
                start = nbr = np.empty(0, dtype=np.int64)  # INVALID: the kernel stops the trial
            else:
                cut = pair_cutoff(
                    ds / 2.0, 0.0, g_pair, ratio * float(face_b.max()) * float(lam_t.max(initial=0.0))
                )
                start, nbr = neighbor_lists(pos[t], cut * (1.0 + 1e-9) + 1e-300)
            iwork, fwork = workspace(n, dim, n_obs, dirs.shape[0], bool(decentralized), n_pairs=len(nbr) // 2)
            status[t] = barrier_filter_trial(
                np.ascontiguousarray(pos[t]), np.ascontiguousarray(nom[t]), lam_t, ds, clear, *args,
                bool(relax), tol, max_sweeps, moves[t], iwork, fwork, infos[t], start, nbr,
            )  # fmt: skip
        if return_info:
            return moves, status, infos
        return moves, status
    iwork, fwork = workspace(n, dim, n_obs, dirs.shape[0], bool(decentralized))
    _filter_batch(
        np.ascontiguousarray(pos), np.ascontiguousarray(nom), np.ascontiguousarray(lam), ds, clear, *args,
        bool(relax), tol, max_sweeps, moves, status, infos, iwork, fwork,
    )  # fmt: skip
    if return_info:
        return moves, status, infos
    return moves, status
