"""The compiled loops: one robot's pair sums, the parallel step and the fused engine.

They share one file, with their compilation flags and intrinsics, on purpose:
numba's disk cache is invalidated per source file, and a cached caller keeps an
inlined copy of a callee from another file even after that file changed.

Compilation: disk cache on, float64, numpy error model (a division by zero
gives inf instead of raising, so loops can vectorize; the loops never let such
a value through) and the fast-math flags ``reassoc`` (a loop's sums may be split
into SIMD lanes) and ``contract`` (fused multiply-add). The order of those
partial sums depends only on the compiled loop and the number of robots, never
on threads or on the batch, so results are bit-reproducible. Maxima and minima
of non-negative doubles are taken on their IEEE bit patterns (:func:`f64_bits`):
for non-negative numbers the integer order is the float order, and integer
max/min reductions vectorize where float ones do not.

Layout: ``xs`` is a tuple of ``dim`` arrays of shape ``(n_trials, n_robots)``,
coordinate ``k`` of robot ``j`` in trial ``t`` at ``xs[k][t, j]``, so the loop
over the other robots ``j`` reads contiguous memory and compiles to SIMD code.
``dim`` is the tuple's length, a compile-time constant: the loops over
coordinates unroll. Desired distances come either from a matrix row
(``dist[i]``, shape ``(n_robots, n_robots)``) or, when ``dist`` is None, from the
template (``cs``, a tuple of ``dim`` arrays of shape ``(n_robots,)``), computed
pair by pair so that no ``(n_robots, n_robots)`` array is needed.

The pair loops have no branches: a pair that contributes nothing (not a
neighbour, singular, on target, the robot itself) gets a zero factor, an
infinite denominator or a zero multiplier, every other term being finite, so
no NaN or inf is formed and the loops vectorize. Each robot function
returns the first two components of its direction and writes components
``2..dim-1`` to ``hi``.

:func:`robots_step` is the parallel loop over work items, an item being a block
of consecutive robots of one trial; :func:`run_trials` and :func:`run_blocks`
are the fused engine behind :func:`newtonform.simulate_batch`. A robot's result depends only on its own
trial's positions, never on the block it falls in, on the thread that runs it or
on the other trials, so every blocking and thread count gives the same bits.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, prange, types
from numba.extending import intrinsic

__all__ = [
    "JIT",
    "PJIT",
    "W_ERROR",
    "W_INVERSE",
    "W_SUM",
    "newton_robot",
    "gradient_robot",
    "consensus_robot",
    "robust_robot",
    "robots_step",
    "newton_robot_sparse",
    "gradient_robot_sparse",
    "consensus_robot_sparse",
    "all_pairs_min",
    "run_trials",
    "run_blocks",
    "f32_bits",
    "bits_f32",
    "lane_bits",
    "lane_uniform",
    "lane_normals",
    "run_lanes",
]

#: Options of every serial kernel.
JIT = dict(cache=True, nogil=True, error_model="numpy", fastmath={"reassoc", "contract"})
#: Options of the serial kernels whose arithmetic must round like NumPy's (no fused
#: multiply-add, sums in index order): the true statistics recorded under sensing
#: conditions equal ``newtonform.metrics`` on the same positions, bit for bit.
JIT_EXACT = dict(JIT, fastmath={"reassoc"})
#: Options of the functions whose every float operation rounds as IEEE says, in any caller:
#: the Gaussian deviates of the conditions (equal to newtonform._rng's, bit for bit).
JIT_IEEE = dict(JIT, fastmath=False)
#: Options of the kernels that run in parallel over trials or robots.
PJIT = dict(JIT, parallel=True)

#: Bit pattern of +inf: the start value of a minimum over non-negative doubles.
BITS_INF = 0x7FF0000000000000


@intrinsic
def f64_bits(typingctx, x):
    """The IEEE-754 bits of a float64 as an int64 (order-preserving for ``x >= 0``)."""
    if not (isinstance(x, types.Float) and x.bitwidth == 64):
        return None

    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def bits_f64(typingctx, x):
    """The float64 whose IEEE-754 bits are the int64 ``x`` (inverse of :func:`f64_bits`)."""
    if not (isinstance(x, types.Integer) and x.bitwidth == 64):
        return None

    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


@intrinsic
def fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (LLVM's ``llvm.fma``: a fused multiply-add by definition).

    For a float sum whose rounding must not depend on the code path: under
    ``fastmath`` contraction LLVM fuses ``x * x + y * y`` either way round, and its
    vectorized loop and the scalar remainder of the same loop may choose differently.
    """
    f64 = types.float64
    if not all(isinstance(v, types.Float) and v.bitwidth == 64 for v in (a, b, c)):
        return None

    def codegen(context, builder, sig, args):
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return f64(f64, f64, f64), codegen


@njit(**JIT_IEEE)
def _sq_add(v, s):
    """``v * v + s`` rounded once: :func:`fma` compiled without fast-math flags (numba puts
    its function's flags on the intrinsic's call too), inlined by LLVM into its callers."""
    return fma(v, v, s)


#: Weighting codes of eq. 19, 17 and 12/14.
W_ERROR, W_INVERSE, W_SUM = 0, 1, 2


@njit(**JIT)
def _other(xs, obs, k, t, i, j):
    """Coordinate ``k`` of robot ``j`` as robot ``i`` knows it (its true one when ``obs`` is None)."""
    if obs is None:
        return xs[k][t, j]
    return obs[k][t, i, j]


@njit(**JIT_EXACT)
def _template_distance(cs, i, j):
    """``||c_i - c_j||`` for the template tuple ``cs`` (exact differences).

    Compiled without fused multiply-adds and summed in coordinate order, so it rounds like
    :func:`newtonform.formation.pairwise_distances` and the distance matrix: a law gives the
    same numbers whether its formation stores the matrix or only the template.
    """
    s = 0.0
    for k in range(len(cs)):
        c = cs[k][i] - cs[k][j]
        s += c * c
    return np.sqrt(s)


@njit(**JIT)
def newton_robot(t, i, xs, dist, cs, adjrow, weighting, singular_tol, on_target_tol, coincide_tol, hi, obs):
    """``A_i`` of eq. 12/17/19 for robot ``i`` of trial ``t``, and its pair statistics.

    With ``delta = ||X_i - X_j||``, ``gap = d_ij - delta`` and ``u`` the difference
    ``X_i - X_j`` (or the coincident-robot direction ``+-e_1`` with ``delta``
    replaced by 1), the moving target gives ``e = gap u / delta`` and eq. 14's
    ``A_ij = [e_1 / (1 - e_2), e_2, ..., e_n]``. Writing ``D = delta (1 - e_2) =
    delta - gap u_2`` and ``H = u_1^2 delta^2 + (u_2^2 + ... + u_n^2) D^2``,

        ||A_ij||^2 = gap^2 H / (delta^2 D^2)
        sum      (eq. 12/14):  A_ij      = gap [u_1 / D, u_2 / delta, ...]
        inverse  (eq. 17):     A_ij / ||A_ij||^2 = [D delta^2 u_1, D^2 delta u_2, ...] / (gap H)
        error    (eq. 19):     xi_ij times the inverse weighting, xi_ij = |gap| (eq. 18)

    so each pair costs one square root and one division. Singular pairs
    (``|1 - e_2| <= singular_tol``, i.e. ``|D| <= singular_tol delta``) and pairs
    on target (``||A_ij|| <= on_target_tol``) contribute nothing.

    The loop runs without the coincident-robot rule; only if some robot lies
    within ``coincide_tol`` of robot ``i`` is it run again with the rule
    (:func:`_newton_robot_coincident`).

    Returns
    -------
    a0, a1 : float
        Components 0 and 1 of ``A_i`` (components 2.. in ``hi``).
    max_error : float
        ``max_j xi_ij`` over the neighbours (0 if none).
    min_distance : float
        ``min_j delta_ij`` over all ``j != i``.
    n_degenerate : int
        Neighbours that are coincident or give a singular Jacobian.
    """
    tol2 = on_target_tol * on_target_tol
    werr = weighting == W_ERROR
    wsum = weighting == W_SUM
    dim = len(xs)
    if obs is None:
        x0 = xs[0][t]
        x1 = xs[1][t]
    else:  # robot i's knowledge of the others; its own position on the diagonal
        x0 = obs[0][t, i]
        x1 = obs[1][t, i]
    n = x0.shape[0]
    xi0 = x0[i]
    xi1 = x1[i]
    if dist is not None:
        drow = dist[i]
    for k in range(dim - 2):
        hi[k] = 0.0
    acc0 = 0.0
    acc1 = 0.0
    err_bits = 0
    dmin_bits = BITS_INF
    n_deg = 0
    for j in range(n):
        dx0 = xi0 - x0[j]
        dx1 = xi1 - x1[j]
        s = dx1 * dx1
        for k in range(2, dim):
            dk = xs[k][t, i] - _other(xs, obs, k, t, i, j)
            s += dk * dk
        r2 = dx0 * dx0 + s
        delta = np.sqrt(r2)
        d = 0.0
        if dist is not None:
            d = drow[j]
        if cs is not None:
            d = _template_distance(cs, i, j)
        gap = d - delta
        nb = adjrow[j]
        c0, ck, singular = _newton_pair(gap, dx0, dx1, s, delta, r2, nb, werr, wsum, singular_tol, tol2)
        acc0 += c0
        acc1 += ck * dx1
        for k in range(2, dim):
            hi[k - 2] += ck * (xs[k][t, i] - _other(xs, obs, k, t, i, j))
        err_bits = max(err_bits, f64_bits(abs(gap)) if nb else 0)
        dmin_bits = min(dmin_bits, f64_bits(delta) if j != i else BITS_INF)
        n_deg += np.int64(nb and singular)
    if bits_f64(dmin_bits) < coincide_tol:
        return _newton_robot_coincident(
            t, i, xs, dist, cs, adjrow, werr, wsum, singular_tol, tol2, coincide_tol, hi, obs
        )
    return acc0, acc1, bits_f64(err_bits), bits_f64(dmin_bits), n_deg


@njit(inline="always", **JIT)
def _newton_pair(gap, u0, u1, se, de, r2e, nb, werr, wsum, singular_tol, tol2):
    """One pair's terms of :func:`newton_robot`: ``(c0, ck, singular)``.

    The pair adds ``c0`` to component 0 of ``A_i`` and ``ck u_k`` to component
    ``k >= 1``; ``u`` is the (possibly coincident-rule) difference, ``se`` the
    sum of ``u_k^2`` over ``k >= 1``, ``de`` and ``r2e`` its length and squared length.
    """
    den = de - gap * u1
    den2 = den * den
    h = u0 * u0 * r2e + se * den2
    singular = abs(den) <= singular_tol * de
    use = nb & (not singular) & (gap * gap * h > tol2 * r2e * den2)  # no short circuit: vectorizes
    if wsum:
        p = gap
        q = den * de
        r0 = de
        rk = den
    else:
        p = (1.0 if gap >= 0.0 else -1.0) if werr else 1.0
        q = h if werr else gap * h
        r0 = den * r2e
        rk = den2 * de
    c = p / (q if use else np.inf)
    return c * r0 * u0, c * rk, singular


@njit(**JIT)
def _newton_robot_coincident(
    t, i, xs, dist, cs, adjrow, werr, wsum, singular_tol, tol2, coincide_tol, hi, obs
):
    """:func:`newton_robot` with the coincident-robot rule, for robots that need it."""
    dim = len(xs)
    if obs is None:
        x0 = xs[0][t]
        x1 = xs[1][t]
    else:  # robot i's knowledge of the others; its own position on the diagonal
        x0 = obs[0][t, i]
        x1 = obs[1][t, i]
    n = x0.shape[0]
    xi0 = x0[i]
    xi1 = x1[i]
    if dist is not None:
        drow = dist[i]
    for k in range(dim - 2):
        hi[k] = 0.0
    acc0 = 0.0
    acc1 = 0.0
    err_bits = 0
    dmin_bits = BITS_INF
    n_deg = 0
    for j in range(n):
        dx0 = xi0 - x0[j]
        dx1 = xi1 - x1[j]
        s = dx1 * dx1
        for k in range(2, dim):
            dk = xs[k][t, i] - _other(xs, obs, k, t, i, j)
            s += dk * dk
        r2 = dx0 * dx0 + s
        delta = np.sqrt(r2)
        d = 0.0
        if dist is not None:
            d = drow[j]
        if cs is not None:
            d = _template_distance(cs, i, j)
        gap = d - delta
        nb = adjrow[j]
        coinc = delta < coincide_tol
        u0 = (1.0 if j < i else -1.0) if coinc else dx0
        u1 = 0.0 if coinc else dx1
        c0, ck, singular = _newton_pair(
            gap,
            u0,
            u1,
            0.0 if coinc else s,
            1.0 if coinc else delta,
            1.0 if coinc else r2,
            nb,
            werr,
            wsum,
            singular_tol,
            tol2,
        )
        acc0 += c0
        acc1 += ck * u1
        for k in range(2, dim):
            hi[k - 2] += ck * (0.0 if coinc else xs[k][t, i] - _other(xs, obs, k, t, i, j))
        err_bits = max(err_bits, f64_bits(abs(gap)) if nb else 0)
        dmin_bits = min(dmin_bits, f64_bits(delta) if j != i else BITS_INF)
        n_deg += np.int64(nb and (singular or coinc))
    return acc0, acc1, bits_f64(err_bits), bits_f64(dmin_bits), n_deg


@njit(**JIT)
def gradient_robot(t, i, xs, dist, cs, adjrow, squared, coincide_tol, hi, obs):
    """``u_i`` of the gradient laws for robot ``i`` of trial ``t``.

    ``squared``: ``u_i = -sum_j (delta^2 - d^2) (X_i - X_j)``; otherwise
    ``u_i = sum_j (d - delta) (X_i - X_j) / delta``. Coincident robots use the
    unit direction ``+-e_1`` (with ``delta`` in place of ``X_i - X_j``'s length).

    Returns ``(u0, u1, max_error, min_distance, n_degenerate)`` as
    :func:`newton_robot`, components 2.. in ``hi``; degenerate pairs are the
    coincident neighbours.
    """
    dim = len(xs)
    if obs is None:
        x0 = xs[0][t]
        x1 = xs[1][t]
    else:  # robot i's knowledge of the others; its own position on the diagonal
        x0 = obs[0][t, i]
        x1 = obs[1][t, i]
    n = x0.shape[0]
    xi0 = x0[i]
    xi1 = x1[i]
    if dist is not None:
        drow = dist[i]
    for k in range(dim - 2):
        hi[k] = 0.0
    acc0 = 0.0
    acc1 = 0.0
    err_bits = 0
    dmin_bits = BITS_INF
    n_deg = 0
    for j in range(n):
        dx0 = xi0 - x0[j]
        dx1 = xi1 - x1[j]
        s = dx1 * dx1
        for k in range(2, dim):
            dk = xs[k][t, i] - _other(xs, obs, k, t, i, j)
            s += dk * dk
        delta = np.sqrt(dx0 * dx0 + s)
        d = 0.0
        if dist is not None:
            d = drow[j]
        if cs is not None:
            d = _template_distance(cs, i, j)
        nb = adjrow[j]
        coinc = delta < coincide_tol
        u0 = (1.0 if j < i else -1.0) if coinc else dx0
        u1 = 0.0 if coinc else dx1
        c_sq = -(delta * delta - d * d) * (delta if coinc else 1.0)
        c_dist = (d - delta) / (1.0 if coinc else delta)
        c = (c_sq if squared else c_dist) * np.float64(nb)
        acc0 += c * u0
        acc1 += c * u1
        for k in range(2, dim):
            hi[k - 2] += c * (0.0 if coinc else xs[k][t, i] - _other(xs, obs, k, t, i, j))
        err_bits = max(err_bits, f64_bits(abs(d - delta)) if nb else 0)
        dmin_bits = min(dmin_bits, f64_bits(delta) if j != i else BITS_INF)
        n_deg += np.int64(nb and coinc)
    return acc0, acc1, bits_f64(err_bits), bits_f64(dmin_bits), n_deg


@njit(**JIT)
def consensus_robot(t, i, xs, dist, cs, adjrow, offset, hi, obs):
    """``u_i = offset_i - sum_j a_ij (X_i - X_j)`` for robot ``i`` of trial ``t``.

    ``offset`` (shape ``(n_robots, dim)``) is ``sum_j a_ij (c_i - c_j)`` of the
    template. Returns ``(u0, u1, max_error, min_distance, 0)`` as
    :func:`newton_robot`, components 2.. in ``hi``.
    """
    dim = len(xs)
    if obs is None:
        x0 = xs[0][t]
        x1 = xs[1][t]
    else:  # robot i's knowledge of the others; its own position on the diagonal
        x0 = obs[0][t, i]
        x1 = obs[1][t, i]
    n = x0.shape[0]
    xi0 = x0[i]
    xi1 = x1[i]
    if dist is not None:
        drow = dist[i]
    for k in range(dim - 2):
        hi[k] = 0.0
    acc0 = 0.0
    acc1 = 0.0
    err_bits = 0
    dmin_bits = BITS_INF
    for j in range(n):
        dx0 = xi0 - x0[j]
        dx1 = xi1 - x1[j]
        s = dx1 * dx1
        for k in range(2, dim):
            dk = xs[k][t, i] - _other(xs, obs, k, t, i, j)
            s += dk * dk
        delta = np.sqrt(dx0 * dx0 + s)
        d = 0.0
        if dist is not None:
            d = drow[j]
        if cs is not None:
            d = _template_distance(cs, i, j)
        nb = adjrow[j]
        m = np.float64(nb)
        acc0 += dx0 * m
        acc1 += dx1 * m
        for k in range(2, dim):
            hi[k - 2] += (xs[k][t, i] - _other(xs, obs, k, t, i, j)) * m
        err_bits = max(err_bits, f64_bits(abs(d - delta)) if nb else 0)
        dmin_bits = min(dmin_bits, f64_bits(delta) if j != i else BITS_INF)
    for k in range(dim - 2):
        hi[k] = offset[i, k + 2] - hi[k]
    return offset[i, 0] - acc0, offset[i, 1] - acc1, bits_f64(err_bits), bits_f64(dmin_bits), 0


# -- newton-robust: the Newton step towards each robot's Procrustes-fitted target -----------
#
# Robot i fits the centred template to its table of observations over O(dim) by least
# squares (newtonform.laws.newton_robust). Its sums are taken in coordinates relative to
# itself, ``r_j = Y_j - X_i`` and ``e_j = c_j - c_i``, in one pass over the others:
# ``W = 1 + sum_j w_j``, ``sc = sum_j w_j e_j``, ``sr = r_self + sum_j w_j r_j`` and
# ``S = sum_j w_j e_j r_j^T`` (the robot's own term has ``e = 0``), so that
# ``M = S - sc sr^T / W`` and ``A_i = -sc Q / W + sr / W`` with ``Q`` the best orthogonal
# matrix for ``M``. A robot that fits no neighbour (``W = 1``) does not move.


@njit(**JIT_IEEE)
def _hypot(x, y):
    """``sqrt(x^2 + y^2)`` rounded as NumPy rounds it (no fused multiply-add): unlike ``hypot``
    (a library call), it vectorizes. No overflow below 1e154, which ``MAX_COORDINATE`` keeps."""
    return np.sqrt(x * x + y * y)


@njit(inline="always", **JIT)
def _polar2(m00, m01, m10, m11):
    """The best orthogonal ``Q`` (row placement ``c Q``) for the 2 x 2 ``M``: ``argmax tr(Q M^T)``.

    Rotation ``[[C, -S], [S, C]]`` along ``(m00 + m11, m10 - m01)`` or reflection
    ``[[C, S], [S, -C]]`` along ``(m00 - m11, m01 + m10)``, whichever attains more (the
    rotation on a tie); the identity when ``M = 0``. Returns ``(q00, q01, q10, q11)``.
    """
    rc = m00 + m11
    rs = m10 - m01
    fc = m00 - m11
    fs = m01 + m10
    p = _hypot(rc, rs)
    q = _hypot(fc, fs)
    rot = p >= q
    r = p if rot else q
    if not r > 0.0:
        return 1.0, 0.0, 0.0, 1.0
    co = (rc if rot else fc) / r
    si = (rs if rot else fs) / r
    if rot:
        return co, -si, si, co
    return co, si, si, -co


@njit(**JIT)
def _polar_nd(m):
    """The best orthogonal ``Q`` for the ``(dim, dim)`` array ``m``: ``U V^T`` of ``m = U S V^T``.

    One-sided (Hestenes) Jacobi SVD, no LAPACK: plane rotations ``V`` of the columns of
    ``A = m V`` until they are orthogonal, then ``U = A S^-1``. Columns of ``U`` whose
    singular value is negligible (``<= 1e-13`` of the largest) are completed to an
    orthonormal basis by Gram-Schmidt on the unit vectors (any completion is a best ``Q``).
    """
    d = m.shape[0]
    a = m.copy()
    v = np.eye(d)
    for _ in range(60):
        rotated = False
        for p in range(d - 1):
            for q in range(p + 1, d):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for k in range(d):
                    alpha += a[k, p] * a[k, p]
                    beta += a[k, q] * a[k, q]
                    gamma += a[k, p] * a[k, q]
                if gamma == 0.0 or abs(gamma) <= 1e-15 * np.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                tn = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                cs = 1.0 / np.sqrt(1.0 + tn * tn)
                sn = cs * tn
                for k in range(d):
                    ap = a[k, p]
                    aq = a[k, q]
                    a[k, p] = cs * ap - sn * aq
                    a[k, q] = sn * ap + cs * aq
                    vp = v[k, p]
                    vq = v[k, q]
                    v[k, p] = cs * vp - sn * vq
                    v[k, q] = sn * vp + cs * vq
        if not rotated:
            break
    sig = np.empty(d)
    smax = 0.0
    for j in range(d):
        s2 = 0.0
        for k in range(d):
            s2 += a[k, j] * a[k, j]
        sig[j] = np.sqrt(s2)
        smax = max(smax, sig[j])
    u = np.zeros((d, d))
    ok = np.empty(d, dtype=np.bool_)
    for j in range(d):
        ok[j] = sig[j] > 1e-13 * smax and sig[j] > 0.0
        if ok[j]:
            for k in range(d):
                u[k, j] = a[k, j] / sig[j]
    for j in range(d):
        if ok[j]:
            continue
        for e in range(d):  # the first unit vector that is independent of the columns so far
            w = np.zeros(d)
            w[e] = 1.0
            for jj in range(d):
                if ok[jj]:
                    dot = 0.0
                    for k in range(d):
                        dot += u[k, jj] * w[k]
                    for k in range(d):
                        w[k] -= dot * u[k, jj]
            nw = 0.0
            for k in range(d):
                nw += w[k] * w[k]
            nw = np.sqrt(nw)
            if nw > 0.5:
                for k in range(d):
                    u[k, j] = w[k] / nw
                ok[j] = True
                break
    q = np.zeros((d, d))
    for r in range(d):
        for c in range(d):
            acc = 0.0
            for k in range(d):
                acc += u[r, k] * v[c, k]
            q[r, c] = acc
    return q


@njit(**JIT)
def _own_offset(xs, own, c, t, i):
    """Coordinate ``c`` of robot ``i``'s fitted own position minus its present one (0 without ``own``)."""
    if own is None:
        return 0.0
    return own[c, t, i] - xs[c][t, i]


@njit(**JIT)
def robust_robot(t, i, xs, dist, cs, adjrow, robust, hi, obs):
    """``A_i = Z_i - X_i`` of ``newton-robust`` for robot ``i`` of trial ``t``.

    ``robust = (gain, template, snapshot, own)`` (:func:`newtonform.kernels.step.law_args`):
    ``template`` the centred template ``(dim, n_robots)``, ``own`` None or each robot's own
    fitted position ``(dim, n_trials, n_robots)``. Returns ``(a0, a1, max_error,
    min_distance, n_degenerate)`` as :func:`newton_robot`, components 2.. in ``hi``; a
    robot is degenerate when its cross-covariance is zero.
    """
    dim = len(xs)
    tc = robust[1]
    own = robust[3]
    if obs is None:
        x0 = xs[0][t]
        x1 = xs[1][t]
    else:  # robot i's knowledge of the others; its own position on the diagonal
        x0 = obs[0][t, i]
        x1 = obs[1][t, i]
    n = x0.shape[0]
    xi0 = xs[0][t, i]
    xi1 = xs[1][t, i]
    ci0 = tc[0, i]
    ci1 = tc[1, i]
    if dist is not None:
        drow = dist[i]
    err_bits = 0
    dmin_bits = BITS_INF
    if dim == 2:
        w_s = 1.0
        sc0 = sc1 = 0.0
        sr0 = _own_offset(xs, own, 0, t, i)
        sr1 = _own_offset(xs, own, 1, t, i)
        s00 = s01 = s10 = s11 = 0.0
        for j in range(n):
            r0 = x0[j] - xi0
            r1 = x1[j] - xi1
            delta = np.sqrt(r0 * r0 + r1 * r1)
            d = 0.0
            if dist is not None:
                d = drow[j]
            if cs is not None:
                d = _template_distance(cs, i, j)
            nb = adjrow[j]
            w = np.float64(nb)
            e0 = (tc[0, j] - ci0) * w
            e1 = (tc[1, j] - ci1) * w
            w_s += w
            sc0 += e0
            sc1 += e1
            sr0 += r0 * w
            sr1 += r1 * w
            s00 += e0 * r0
            s01 += e0 * r1
            s10 += e1 * r0
            s11 += e1 * r1
            err_bits = max(err_bits, f64_bits(abs(d - delta)) if nb else 0)
            dmin_bits = min(dmin_bits, f64_bits(delta) if j != i else BITS_INF)
        if w_s <= 1.0:
            return 0.0, 0.0, bits_f64(err_bits), bits_f64(dmin_bits), 0
        m00 = s00 - sc0 * sr0 / w_s
        m01 = s01 - sc0 * sr1 / w_s
        m10 = s10 - sc1 * sr0 / w_s
        m11 = s11 - sc1 * sr1 / w_s
        q00, q01, q10, q11 = _polar2(m00, m01, m10, m11)
        a0 = (sr0 - (sc0 * q00 + sc1 * q10)) / w_s
        a1 = (sr1 - (sc0 * q01 + sc1 * q11)) / w_s
        zero = m00 == 0.0 and m01 == 0.0 and m10 == 0.0 and m11 == 0.0
        return a0, a1, bits_f64(err_bits), bits_f64(dmin_bits), np.int64(zero)
    w_s = 1.0
    sc = np.zeros(dim)
    sr = np.empty(dim)
    s = np.zeros((dim, dim))
    r = np.empty(dim)
    e = np.empty(dim)
    for c in range(dim):
        sr[c] = _own_offset(xs, own, c, t, i)
    for j in range(n):
        r2 = 0.0
        for c in range(dim):
            r[c] = _other(xs, obs, c, t, i, j) - xs[c][t, i]
            r2 += r[c] * r[c]
        delta = np.sqrt(r2)
        d = 0.0
        if dist is not None:
            d = drow[j]
        if cs is not None:
            d = _template_distance(cs, i, j)
        nb = adjrow[j]
        w = np.float64(nb)
        w_s += w
        for a in range(dim):
            e[a] = (tc[a, j] - tc[a, i]) * w
            sc[a] += e[a]
            sr[a] += r[a] * w
        for a in range(dim):
            for b in range(dim):
                s[a, b] += e[a] * r[b]
        err_bits = max(err_bits, f64_bits(abs(d - delta)) if nb else 0)
        dmin_bits = min(dmin_bits, f64_bits(delta) if j != i else BITS_INF)
    for k in range(dim - 2):
        hi[k] = 0.0
    if w_s <= 1.0:
        return 0.0, 0.0, bits_f64(err_bits), bits_f64(dmin_bits), 0
    zero = True
    for a in range(dim):
        for b in range(dim):
            s[a, b] -= sc[a] * sr[b] / w_s
            zero = zero and s[a, b] == 0.0
    q = _polar_nd(s)
    out = np.empty(dim)
    for b in range(dim):
        acc = 0.0
        for a in range(dim):
            acc += sc[a] * q[a, b]
        out[b] = (sr[b] - acc) / w_s
    for k in range(dim - 2):
        hi[k] = out[k + 2]
    return out[0], out[1], bits_f64(err_bits), bits_f64(dmin_bits), np.int64(zero)


@njit(**JIT)
def _robot_block(
    item,
    per_trial,
    xs,
    lam,
    dist,
    cs,
    adj,
    csr,
    newton,
    gradient,
    consensus,
    robust,
    coincide_tol,
    block,
    direction,
    move,
    max_error,
    min_distance,
    n_degenerate,
    bad,
    scratch,
    obs,
    vis,
):
    """Work item ``item`` of :func:`robots_step`: robots ``lo..hi-1`` of one trial.

    ``obs`` (what each robot knows of the others) and ``vis`` (the pairs each
    robot uses this step) come from the sensing pass; None for the paper's
    ideal sensing (every robot sees the others' exact current positions).
    """
    dim = len(xs)
    n = xs[0].shape[1]
    t = item // per_trial
    lo = (item % per_trial) * block
    hi = min(n, lo + block)
    acc = scratch[item]
    for i in range(lo, hi):
        a0 = a1 = emax = dmin = 0.0
        ndeg = 0
        scale = 1.0
        # numba prunes a branch on ``x is None`` only when ``x`` is None: a sparse call passes
        # ``adj=None`` so that the dense calls are pruned, a dense one ``csr=None``.
        if csr is None:
            if adj is not None:
                adjrow = adj[i] if vis is None else vis[t, i]
        if newton is not None:
            if csr is None:
                if adj is not None:
                    a0, a1, emax, dmin, ndeg = newton_robot(
                        t,
                        i,
                        xs,
                        dist,
                        cs,
                        adjrow,
                        newton[0],
                        newton[1],
                        newton[2],
                        coincide_tol,
                        acc,
                        obs,
                    )
            else:
                a0, a1, emax, dmin, ndeg = newton_robot_sparse(
                    t, i, xs, csr, newton[0], newton[1], newton[2], coincide_tol, acc, obs, vis
                )
        if gradient is not None:
            if csr is None:
                if adj is not None:
                    a0, a1, emax, dmin, ndeg = gradient_robot(
                        t, i, xs, dist, cs, adjrow, gradient[0], coincide_tol, acc, obs
                    )
            else:
                a0, a1, emax, dmin, ndeg = gradient_robot_sparse(
                    t, i, xs, csr, gradient[0], coincide_tol, acc, obs, vis
                )
            scale = gradient[1]
        if consensus is not None:
            if csr is None:
                if adj is not None:
                    a0, a1, emax, dmin, ndeg = consensus_robot(
                        t, i, xs, dist, cs, adjrow, consensus[0], acc, obs
                    )
            else:
                a0, a1, emax, dmin, ndeg = consensus_robot_sparse(t, i, xs, csr, consensus[0], acc, obs, vis)
            scale = consensus[1]
        if robust is not None:  # dense rows only: the engine never gives it neighbour lists
            if csr is None:
                if adj is not None:
                    a0, a1, emax, dmin, ndeg = robust_robot(t, i, xs, dist, cs, adjrow, robust, acc, obs)
            scale = robust[0]
        v0 = scale * a0
        v1 = scale * a1
        norm2 = v0 * v0 + v1 * v1
        for k in range(dim - 2):
            norm2 += (scale * acc[k]) * (scale * acc[k])
        finite = np.isfinite(norm2)
        if not finite:
            a0 = 0.0
            a1 = 0.0
            for k in range(dim - 2):
                acc[k] = 0.0
            v0 = 0.0
            v1 = 0.0
            norm2 = 0.0
            ndeg += 1
        bad[t, i] = not finite
        norm = np.sqrt(norm2)
        if newton is not None:
            f = lam[t, i] / norm if norm2 > 0.0 else 0.0
        else:
            f = lam[t, i] / norm if norm > lam[t, i] else 1.0
        direction[0, t, i] = a0
        direction[1, t, i] = a1
        move[0, t, i] = v0 * f
        move[1, t, i] = v1 * f
        for k in range(dim - 2):
            direction[k + 2, t, i] = acc[k]
            move[k + 2, t, i] = (scale * acc[k]) * f
        max_error[t, i] = emax
        min_distance[t, i] = dmin
        n_degenerate[t, i] = ndeg


@njit(**PJIT)
def robots_step(
    xs,
    lam,
    dist,
    cs,
    adj,
    csr,
    newton,
    gradient,
    consensus,
    robust,
    coincide_tol,
    block,
    direction,
    move,
    max_error,
    min_distance,
    n_degenerate,
    bad,
    scratch,
    obs,
    vis,
):
    """One step of every robot of every trial (no state is changed).

    Parameters
    ----------
    xs : tuple of dim arrays, each (n_trials, n_robots)
        Positions, coordinate-major (see the module docstring).
    lam : (n_trials, n_robots)
        Step sizes ``lambda_i`` (eq. 15).
    dist : (n_robots, n_robots) or None
        Desired distances; None to compute them from ``cs``.
    cs : tuple of dim arrays (n_robots,) or None
        Template coordinates, used when ``dist`` is None.
    adj : (n_robots, n_robots) bool, or None
        The graph; None exactly when ``csr`` is given.
    csr : tuple or None
        The neighbour lists of a sparse formation (see the section "sparse
        formations" below); then ``dist``, ``cs`` and ``adj`` are not read, ``obs``
        and ``vis`` are per edge (``(n_trials, n_edges)``), and ``min_distance`` is
        the minimum over each robot's neighbours. Not with ``robust`` (dense rows only).
    newton, gradient, consensus, robust : tuple or None
        The law, exactly one not None (the others' code is not compiled):
        ``newton = (weighting, singular_tol, on_target_tol)``,
        ``gradient = (squared, gain)``, ``consensus = (offset, gain)`` with
        ``offset`` of shape ``(n_robots, dim)``, ``robust = (gain, template,
        snapshot, own)`` (:func:`robust_robot`).
    coincide_tol : float
    block : int
        Robots per work item.
    direction, move : (dim, n_trials, n_robots)
        Out: the direction (``A_i`` or ``u_i``) and the move of each robot:
        ``lambda_i A_i / ||A_i||`` (eq. 15-16) for Newton, ``gain u_i``
        shortened to ``lambda_i`` for the baselines and ``newton-robust``.
    max_error, min_distance : (n_trials, n_robots)
        Out: ``max_j xi_ij`` over the pairs used and ``min_j delta_ij`` over ``j != i``
        (from what each robot knows).
    n_degenerate : (n_trials, n_robots) int64
        Out: degenerate pairs of each robot.
    bad : (n_trials, n_robots) bool
        Out: the robot's direction overflowed (its move is set to zero).
    scratch : (n_items, max(dim - 2, 1))
        Work space, ``n_items = n_trials * ceil(n_robots / block)``.
    obs : tuple of dim arrays (n_trials, n_robots, n_robots), or None
        ``obs[c][t, i, j]``: coordinate ``c`` of robot ``j`` as robot ``i`` knows it.
    vis : (n_trials, n_robots, n_robots) bool, or None
        Pairs used this step (neighbours in range); None: ``adj``.
    """
    n_trials, n = xs[0].shape
    per_trial = (n + block - 1) // block
    for item in prange(n_trials * per_trial):
        _robot_block(
            np.int64(item),
            per_trial,
            xs,
            lam,
            dist,
            cs,
            adj,
            csr,
            newton,
            gradient,
            consensus,
            robust,
            coincide_tol,
            block,
            direction,
            move,
            max_error,
            min_distance,
            n_degenerate,
            bad,
            scratch,
            obs,
            vis,
        )


# -- random numbers (the same functions as newtonform._rng, for numba) --------------------
_G1 = np.uint64(0x9E3779B97F4A7C15)
_G2 = np.uint64(0xD1B54A32D192ED03)
_G3 = np.uint64(0xAEF17502108EF2D9)
_G4 = np.uint64(0xF1357AEA2E62A9C5)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_U8 = np.uint64(8)
#: Streams, as in newtonform._rng.
STREAM_NOISE, STREAM_LOSS, STREAM_SCHEDULE, STREAM_RANGE = 1, 2, 3, 4


@njit(inline="always", **JIT)
def _mix(z):
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


# -- the conditions: sensing, true statistics, schedule ------------------------------------
@njit(**JIT)
def _sense_history(t, k, xs, hist, delay):
    """Store the step-``k`` positions of trial ``t`` in the delay ring buffer (slot ``k % (D + 1)``)."""
    if delay == 0:
        return
    slot = k % (delay + 1)
    for c in range(len(xs)):
        for j in range(xs[c].shape[1]):
            hist[slot, c, t, j] = xs[c][t, j]


@njit(**JIT)
def _sense_rows(t, k, lo, hi, xs, adj, sens, key, hist, x_init, obs, vis):
    """What robots ``lo..hi-1`` of trial ``t`` know of the others at step ``k`` (see newtonform.sensing).

    ``sens = (noise_std, range_noise_std, delay_steps, loss_prob, sensing_radius^2)``.
    Fills ``obs[c][t, i, :]`` (kept where an update is lost) and ``vis[t, i, :]``. Each
    condition is one loop over the observed robots, so that every loop vectorizes.
    """
    noise, rnoise, delay, loss, r2max = sens
    dim = len(xs)
    n = xs[0].shape[1]
    slot = (k - delay) % (delay + 1)
    buf = np.empty((dim, n))
    z = np.empty((2, n), dtype=np.float32)
    got = np.empty(n)
    for i in range(lo, hi):
        for c in range(dim):
            if delay == 0:
                src = xs[c][t]
            elif k < delay:
                src = x_init[c, t]
            else:
                src = hist[slot, c, t]
            for j in range(n):
                buf[c, j] = src[j]
        if noise > 0.0:
            for q in range((dim + 1) // 2):
                _row_normals(key, k, i, STREAM_NOISE + 8 * q, z)
                if 2 * q + 1 < dim:
                    for j in range(n):
                        buf[2 * q, j] += noise * np.float64(z[0, j])
                        buf[2 * q + 1, j] += noise * np.float64(z[1, j])
                else:
                    for j in range(n):
                        buf[2 * q, j] += noise * np.float64(z[0, j])
        if rnoise > 0.0:
            _row_normals(key, k, i, STREAM_RANGE, z)
            for j in range(n):
                r2 = 0.0
                for c in range(dim):
                    e = buf[c, j] - xs[c][t, i]
                    r2 += e * e
                r = np.sqrt(r2)
                eps = rnoise * np.float64(z[0, j])
                s = (r + eps) / r if r > 0.0 else 1.0
                for c in range(dim):
                    buf[c, j] = xs[c][t, i] + s * (buf[c, j] - xs[c][t, i])
        if loss > 0.0 and k > 0:
            thr = u24_threshold(loss)
            for j in range(n):  # the draws and the selects in loops of their own (as the lanes)
                got[j] = np.float64(lane_u24(key, k, i, j, STREAM_LOSS) >= thr)
            for c in range(dim):
                row = obs[c][t, i]
                for j in range(n):
                    h = row[j]
                    row[j] = buf[c, j] if got[j] != 0.0 else h
        else:
            for c in range(dim):
                row = obs[c][t, i]
                for j in range(n):
                    row[j] = buf[c, j]
        for c in range(dim):
            obs[c][t, i, i] = xs[c][t, i]  # a robot's own position is exact
        if r2max < np.inf:
            for j in range(n):
                d2 = 0.0
                for c in range(dim):
                    e = xs[c][t, i] - xs[c][t, j]
                    d2 += e * e
                vis[t, i, j] = adj[i, j] & (d2 <= r2max)
        else:
            for j in range(n):
                vis[t, i, j] = adj[i, j]
        vis[t, i, i] = False


@njit(**JIT)
def _robust_stamp(t, k, xs, hist, x_init, delay, own):
    """``newton-robust``'s snapshot: ``own[c, t, i] = X_i(k - D)`` (``X_i(0)`` while ``k < D``)."""
    if own is None:
        return
    n = xs[0].shape[1]
    slot = (k - delay) % (delay + 1)
    for c in range(len(xs)):
        for j in range(n):
            if delay == 0:
                own[c, t, j] = xs[c][t, j]
            elif k < delay:
                own[c, t, j] = x_init[c, t, j]
            else:
                own[c, t, j] = hist[slot, c, t, j]


@njit(**JIT_EXACT)
def _true_rows(t, lo, hi, xs, dist, cs, adj, err_out, dmin_out):
    """True ``max_j xi_ij`` over neighbours and ``min_j delta_ij`` of robots ``lo..hi-1`` of trial ``t``."""
    dim = len(xs)
    n = xs[0].shape[1]
    for i in range(lo, hi):
        emax = 0.0
        dmin = np.inf
        for j in range(n):  # branch-free, so that it vectorizes (adj[i, i] is False)
            s = 0.0
            for c in range(dim):
                e = xs[c][t, i] - xs[c][t, j]
                s += e * e
            delta = np.sqrt(s)
            d = 0.0
            if dist is not None:
                d = dist[i, j]
            if cs is not None:
                d = _template_distance(cs, i, j)
            emax = max(emax, abs(d - delta) if adj[i, j] else 0.0)
            dmin = min(dmin, delta if j != i else np.inf)
        err_out[t, i] = emax
        dmin_out[t, i] = dmin


# == sparse formations: the pair loops over neighbour lists =================================
#
# ``csr = (indptr, indices, edist, grid_head, grid_next)``: the neighbours of robot ``i``
# are ``indices[e]`` for ``e`` in ``indptr[i] .. indptr[i + 1] - 1`` (increasing), with the
# desired distances ``edist[e]``; ``grid_head`` ``(n_trials, M)`` and ``grid_next``
# ``(n_trials, n_robots)`` int64 are the work space of the exact all-pairs minimum distance
# (:func:`_grid_min`, ``M`` a power of two). Under sensing conditions ``obs[c][t, e]`` and
# ``vis[t, e]`` are per edge. Each pair's arithmetic is that of the dense loops; only the
# order of the sums differs (the dense loops' SIMD partial sums over all robots).


@njit(**JIT)
def _nbr(xs, obs, k, t, j, e):
    """Coordinate ``k`` of neighbour ``j`` (edge ``e``) as the robot knows it."""
    if obs is None:
        return xs[k][t, j]
    return obs[k][t, e]


@njit(**JIT)
def newton_robot_sparse(t, i, xs, csr, weighting, singular_tol, on_target_tol, coincide_tol, hi, obs, vis):
    """:func:`newton_robot` over robot ``i``'s neighbours only (``min_distance`` over them too)."""
    indptr, indices, edist = csr[0], csr[1], csr[2]
    tol2 = on_target_tol * on_target_tol
    werr = weighting == W_ERROR
    wsum = weighting == W_SUM
    dim = len(xs)
    xi0 = xs[0][t, i]
    xi1 = xs[1][t, i]
    for k in range(dim - 2):
        hi[k] = 0.0
    acc0 = 0.0
    acc1 = 0.0
    err_bits = 0
    dmin_bits = BITS_INF
    n_deg = 0
    for e in range(indptr[i], indptr[i + 1]):
        j = indices[e]
        dx0 = xi0 - _nbr(xs, obs, 0, t, j, e)
        dx1 = xi1 - _nbr(xs, obs, 1, t, j, e)
        s = dx1 * dx1
        for k in range(2, dim):
            dk = xs[k][t, i] - _nbr(xs, obs, k, t, j, e)
            s += dk * dk
        r2 = dx0 * dx0 + s
        delta = np.sqrt(r2)
        gap = edist[e] - delta
        nb = True
        if vis is not None:
            nb = vis[t, e]
        c0, ck, singular = _newton_pair(gap, dx0, dx1, s, delta, r2, nb, werr, wsum, singular_tol, tol2)
        acc0 += c0
        acc1 += ck * dx1
        for k in range(2, dim):
            hi[k - 2] += ck * (xs[k][t, i] - _nbr(xs, obs, k, t, j, e))
        err_bits = max(err_bits, f64_bits(abs(gap)) if nb else 0)
        dmin_bits = min(dmin_bits, f64_bits(delta))
        n_deg += np.int64(nb and singular)
    if bits_f64(dmin_bits) < coincide_tol:
        return _newton_robot_coincident_sparse(
            t, i, xs, csr, werr, wsum, singular_tol, tol2, coincide_tol, hi, obs, vis
        )
    return acc0, acc1, bits_f64(err_bits), bits_f64(dmin_bits), n_deg


@njit(**JIT)
def _newton_robot_coincident_sparse(
    t, i, xs, csr, werr, wsum, singular_tol, tol2, coincide_tol, hi, obs, vis
):
    """:func:`newton_robot_sparse` with the coincident-robot rule."""
    indptr, indices, edist = csr[0], csr[1], csr[2]
    dim = len(xs)
    xi0 = xs[0][t, i]
    xi1 = xs[1][t, i]
    for k in range(dim - 2):
        hi[k] = 0.0
    acc0 = 0.0
    acc1 = 0.0
    err_bits = 0
    dmin_bits = BITS_INF
    n_deg = 0
    for e in range(indptr[i], indptr[i + 1]):
        j = indices[e]
        dx0 = xi0 - _nbr(xs, obs, 0, t, j, e)
        dx1 = xi1 - _nbr(xs, obs, 1, t, j, e)
        s = dx1 * dx1
        for k in range(2, dim):
            dk = xs[k][t, i] - _nbr(xs, obs, k, t, j, e)
            s += dk * dk
        r2 = dx0 * dx0 + s
        delta = np.sqrt(r2)
        gap = edist[e] - delta
        nb = True
        if vis is not None:
            nb = vis[t, e]
        coinc = delta < coincide_tol
        u0 = (1.0 if j < i else -1.0) if coinc else dx0
        u1 = 0.0 if coinc else dx1
        c0, ck, singular = _newton_pair(
            gap,
            u0,
            u1,
            0.0 if coinc else s,
            1.0 if coinc else delta,
            1.0 if coinc else r2,
            nb,
            werr,
            wsum,
            singular_tol,
            tol2,
        )
        acc0 += c0
        acc1 += ck * u1
        for k in range(2, dim):
            hi[k - 2] += ck * (0.0 if coinc else xs[k][t, i] - _nbr(xs, obs, k, t, j, e))
        err_bits = max(err_bits, f64_bits(abs(gap)) if nb else 0)
        dmin_bits = min(dmin_bits, f64_bits(delta))
        n_deg += np.int64(nb and (singular or coinc))
    return acc0, acc1, bits_f64(err_bits), bits_f64(dmin_bits), n_deg


@njit(**JIT)
def gradient_robot_sparse(t, i, xs, csr, squared, coincide_tol, hi, obs, vis):
    """:func:`gradient_robot` over robot ``i``'s neighbours only."""
    indptr, indices, edist = csr[0], csr[1], csr[2]
    dim = len(xs)
    xi0 = xs[0][t, i]
    xi1 = xs[1][t, i]
    for k in range(dim - 2):
        hi[k] = 0.0
    acc0 = 0.0
    acc1 = 0.0
    err_bits = 0
    dmin_bits = BITS_INF
    n_deg = 0
    for e in range(indptr[i], indptr[i + 1]):
        j = indices[e]
        dx0 = xi0 - _nbr(xs, obs, 0, t, j, e)
        dx1 = xi1 - _nbr(xs, obs, 1, t, j, e)
        s = dx1 * dx1
        for k in range(2, dim):
            dk = xs[k][t, i] - _nbr(xs, obs, k, t, j, e)
            s += dk * dk
        delta = np.sqrt(dx0 * dx0 + s)
        d = edist[e]
        nb = True
        if vis is not None:
            nb = vis[t, e]
        coinc = delta < coincide_tol
        u0 = (1.0 if j < i else -1.0) if coinc else dx0
        u1 = 0.0 if coinc else dx1
        c_sq = -(delta * delta - d * d) * (delta if coinc else 1.0)
        c_dist = (d - delta) / (1.0 if coinc else delta)
        c = (c_sq if squared else c_dist) * np.float64(nb)
        acc0 += c * u0
        acc1 += c * u1
        for k in range(2, dim):
            hi[k - 2] += c * (0.0 if coinc else xs[k][t, i] - _nbr(xs, obs, k, t, j, e))
        err_bits = max(err_bits, f64_bits(abs(d - delta)) if nb else 0)
        dmin_bits = min(dmin_bits, f64_bits(delta))
        n_deg += np.int64(nb and coinc)
    return acc0, acc1, bits_f64(err_bits), bits_f64(dmin_bits), n_deg


@njit(**JIT)
def consensus_robot_sparse(t, i, xs, csr, offset, hi, obs, vis):
    """:func:`consensus_robot` over robot ``i``'s neighbours only."""
    indptr, indices, edist = csr[0], csr[1], csr[2]
    dim = len(xs)
    xi0 = xs[0][t, i]
    xi1 = xs[1][t, i]
    for k in range(dim - 2):
        hi[k] = 0.0
    acc0 = 0.0
    acc1 = 0.0
    err_bits = 0
    dmin_bits = BITS_INF
    for e in range(indptr[i], indptr[i + 1]):
        j = indices[e]
        dx0 = xi0 - _nbr(xs, obs, 0, t, j, e)
        dx1 = xi1 - _nbr(xs, obs, 1, t, j, e)
        s = dx1 * dx1
        for k in range(2, dim):
            dk = xs[k][t, i] - _nbr(xs, obs, k, t, j, e)
            s += dk * dk
        delta = np.sqrt(dx0 * dx0 + s)
        nb = True
        if vis is not None:
            nb = vis[t, e]
        m = np.float64(nb)
        acc0 += dx0 * m
        acc1 += dx1 * m
        for k in range(2, dim):
            hi[k - 2] += (xs[k][t, i] - _nbr(xs, obs, k, t, j, e)) * m
        err_bits = max(err_bits, f64_bits(abs(edist[e] - delta)) if nb else 0)
        dmin_bits = min(dmin_bits, f64_bits(delta))
    for k in range(dim - 2):
        hi[k] = offset[i, k + 2] - hi[k]
    return offset[i, 0] - acc0, offset[i, 1] - acc1, bits_f64(err_bits), bits_f64(dmin_bits), 0


@njit(**JIT)
def _sense_rows_sparse(t, k, lo, hi, xs, csr, sens, key, hist, x_init, obs, vis):
    """:func:`_sense_rows` per edge: fills ``obs[c][t, e]`` and ``vis[t, e]`` of robots ``lo..hi-1``.

    The same counters, hence the same noise, losses and ranges, as the dense pass.
    """
    indptr, indices = csr[0], csr[1]
    noise, rnoise, delay, loss, r2max = sens
    dim = len(xs)
    slot = (k - delay) % (delay + 1)
    buf = np.empty(dim)
    for i in range(lo, hi):
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            for c in range(dim):
                if delay == 0:
                    buf[c] = xs[c][t, j]
                elif k < delay:
                    buf[c] = x_init[c, t, j]
                else:
                    buf[c] = hist[slot, c, t, j]
            if noise > 0.0:
                for q in range((dim + 1) // 2):
                    n1, n2 = lane_normals(lane_bits(key, k, i, j, STREAM_NOISE + 8 * q))
                    buf[2 * q] += noise * n1
                    if 2 * q + 1 < dim:
                        buf[2 * q + 1] += noise * n2
            if rnoise > 0.0:
                r2 = 0.0
                for c in range(dim):
                    d = buf[c] - xs[c][t, i]
                    r2 += d * d
                r = np.sqrt(r2)
                eps = rnoise * lane_normals(lane_bits(key, k, i, j, STREAM_RANGE))[0]
                s = (r + eps) / r if r > 0.0 else 1.0
                for c in range(dim):
                    buf[c] = xs[c][t, i] + s * (buf[c] - xs[c][t, i])
            got = True
            if loss > 0.0 and k > 0:
                got = lane_uniform(key, k, i, j, STREAM_LOSS) >= loss
            if got:
                for c in range(dim):
                    obs[c][t, e] = buf[c]
            if r2max < np.inf:
                d2 = 0.0
                for c in range(dim):
                    d = xs[c][t, i] - xs[c][t, j]
                    d2 += d * d
                vis[t, e] = d2 <= r2max
            else:
                vis[t, e] = True


@njit(**JIT_EXACT)
def _true_rows_sparse(t, lo, hi, xs, csr, err_out, dmin_out):
    """:func:`_true_rows` over the neighbours: true ``max_j xi_ij`` and ``min_j delta_ij`` of edges."""
    indptr, indices, edist = csr[0], csr[1], csr[2]
    dim = len(xs)
    for i in range(lo, hi):
        emax = 0.0
        dmin = np.inf
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            s = 0.0
            for c in range(dim):
                d = xs[c][t, i] - xs[c][t, j]
                s += d * d
            delta = np.sqrt(s)
            emax = max(emax, abs(edist[e] - delta))
            dmin = min(dmin, delta)
        err_out[t, i] = emax
        dmin_out[t, i] = dmin


@njit(inline="always", **JIT)
def _pair_delta(xs, t, i, j, exact):
    """``||X_i - X_j||`` in the arithmetic of the laws' loops, or of :func:`_true_rows` if ``exact``."""
    dim = len(xs)
    if exact:
        s = 0.0
        for c in range(dim):
            d = xs[c][t, i] - xs[c][t, j]
            s += d * d
        return np.sqrt(s)
    dx0 = xs[0][t, i] - xs[0][t, j]
    dx1 = xs[1][t, i] - xs[1][t, j]
    s = dx1 * dx1
    for k in range(2, dim):
        dk = xs[k][t, i] - xs[k][t, j]
        s += dk * dk
    return np.sqrt(dx0 * dx0 + s)


@njit(inline="always", **JIT)
def _grid_min(t, xs, bound, head, nxt, exact):
    """``min(bound, min_{i != j} ||X_i - X_j||)`` for trial ``t``, exactly, in O(n_robots) expected.

    Only pairs closer than ``bound`` matter, and they lie in the same or adjacent
    cells of a square grid of cell size ``g >= bound`` on the first two coordinates;
    the cells are hashed into ``head[t]`` (linked lists through ``nxt[t]``), each
    robot is compared with the robots already inserted in the 9 cells around it. A
    hash collision only adds comparisons. ``bound`` is an upper bound of the answer
    (the shortest edge, or the running minimum of earlier steps).
    """
    n = xs[0].shape[1]
    if not bound > 0.0:
        return bound
    x0 = xs[0][t]
    x1 = xs[1][t]
    lo0 = x0.min()
    lo1 = x1.min()
    ext = max(x0.max() - lo0, x1.max() - lo1)
    best = bound
    if not (np.isfinite(ext) and np.isfinite(bound)):  # no grid possible: all pairs
        for i in range(n):
            for j in range(i):
                best = min(best, _pair_delta(xs, t, i, j, exact))
        return best
    g = max(bound, ext * 2.0**-20)
    inv = 1.0 / g
    hrow = head[t]
    nrow = nxt[t]
    mask = hrow.shape[0] - 1
    for b in range(hrow.shape[0]):
        hrow[b] = -1
    for i in range(n):
        cx = np.int64((x0[i] - lo0) * inv)
        cy = np.int64((x1[i] - lo1) * inv)
        for ax in range(cx - 1, cx + 2):
            for ay in range(cy - 1, cy + 2):
                j = hrow[((ax * 73856093) ^ (ay * 19349663)) & mask]
                while j >= 0:
                    best = min(best, _pair_delta(xs, t, i, j, exact))
                    j = nrow[j]
        b = ((cx * 73856093) ^ (cy * 19349663)) & mask
        nrow[i] = hrow[b]
        hrow[b] = i
    return best


@njit(**JIT)
def _all_pairs_min_law(t, xs, csr, dmin_i, running):
    """Set ``dmin_i[t, 0]`` so that ``min(running, dmin_i[t].min())`` is the trial's exact all-pairs minimum.

    ``dmin_i[t]`` holds each robot's minimum over its neighbours (the laws' arithmetic).
    """
    bound = running
    for i in range(dmin_i.shape[1]):
        bound = min(bound, dmin_i[t, i])
    dmin_i[t, 0] = min(dmin_i[t, 0], _grid_min(t, xs, bound, csr[3], csr[4], False))


@njit(**JIT_EXACT)
def _all_pairs_min_true(t, xs, csr, dmin_i, running):
    """:func:`_all_pairs_min_law` in the arithmetic of :func:`_true_rows` (the true statistics)."""
    bound = running
    for i in range(dmin_i.shape[1]):
        bound = min(bound, dmin_i[t, i])
    dmin_i[t, 0] = min(dmin_i[t, 0], _grid_min(t, xs, bound, csr[3], csr[4], True))


@njit(**JIT)
def all_pairs_min(xs, csr, dmin_i, running):
    """:func:`_all_pairs_min_law` of every trial; ``running`` ``(n_trials,)``.

    Serial: an O(n_robots) pass per trial is cheaper than the start of a parallel region
    on a loaded machine (the robots' pair loops before it run in parallel).
    """
    for t in range(xs[0].shape[0]):
        _all_pairs_min_law(np.int64(t), xs, csr, dmin_i, running[t])


@njit(**JIT)
def _sense_rows_any(t, k, lo, hi, xs, adj, csr, sens, key, hist, x_init, obs, vis):
    """:func:`_sense_rows`, or :func:`_sense_rows_sparse` when ``csr`` is given."""
    if csr is None:
        if adj is not None:  # None with csr: prunes this branch (see _robot_block)
            _sense_rows(t, k, lo, hi, xs, adj, sens, key, hist, x_init, obs, vis)
    else:
        _sense_rows_sparse(t, k, lo, hi, xs, csr, sens, key, hist, x_init, obs, vis)


@njit(**JIT)
def _true_rows_any(t, lo, hi, xs, dist, cs, adj, csr, err_out, dmin_out):
    """:func:`_true_rows`, or :func:`_true_rows_sparse` when ``csr`` is given."""
    if csr is None:
        if adj is not None:  # None with csr: prunes this branch (see _robot_block)
            _true_rows(t, lo, hi, xs, dist, cs, adj, err_out, dmin_out)
    else:
        _true_rows_sparse(t, lo, hi, xs, csr, err_out, dmin_out)


@njit(**JIT)
def _all_pairs_min_any(t, xs, csr, dmin_i, running, exact):
    """With ``csr``: :func:`_all_pairs_min_true` (``exact``) or :func:`_all_pairs_min_law`."""
    if csr is not None:
        if exact:
            _all_pairs_min_true(t, xs, csr, dmin_i, running)
        else:
            _all_pairs_min_law(t, xs, csr, dmin_i, running)


@njit(**PJIT)
def run_trials(
    xs,
    lam,
    dist,
    cs,
    adj,
    csr,
    newton,
    gradient,
    consensus,
    robust,
    coincide_tol,
    block,
    rule,
    k_start,
    k_stop,
    n_steps,
    rec_index,
    tail_start,
    positions,
    sizes,
    tail_positions,
    max_error,
    min_distance,
    path_length,
    n_degenerate,
    failed,
    direction,
    move,
    err_i,
    dmin_i,
    ndeg_i,
    bad_i,
    scratch,
    sens,
    async_p,
    keys,
    hist,
    x_init,
    obs,
    vis,
    terr_i,
    tdmin_i,
    uni,
    dbl,
    head,
    ps,
    vs,
    rec_head,
    rec_vel,
    n_sat,
    lag,
):
    """Steps ``k_start .. k_stop - 1`` of :func:`newtonform.simulate_batch`, in place.

    Each trial runs all its steps in one thread (for batches of many trials:
    ``block >= n_robots``); :func:`run_blocks` is the same for few trials of many
    robots. Both make each robot's step the same call of :func:`_robot_block`.

    Step ``k``: the sensing pass (when ``sens`` is given) gives what each
    robot knows; the law gives every robot's move from it; ``max_error[:, k]``
    and the running ``min_distance`` are recorded from the true positions;
    unless ``k == n_steps`` the robots that update this step (the schedule)
    move (a trial with an overflowing direction does not move and is marked
    ``failed``), path lengths and degenerate counts grow, the step-size rule
    (``rule`` 1: ``lambda_i`` halves when robot ``i``'s ``max_j xi_ij(k) < 2
    lambda_i``) applies to them, and the step-``k + 1`` positions are recorded in
    slot ``rec_index[k + 1]`` (if ``>= 0``) and in the tail (steps
    ``>= tail_start``). ``xs``, ``lam`` and the conditions' state carry over between calls.

    Parameters
    ----------
    xs ... block
        As in :func:`robots_step`; ``block`` must be ``>= n_robots`` here.
    rule : int
        0 fixed step, 1 the paper's adaptive halving.
    k_start, k_stop, n_steps : int
    rec_index : (n_steps + 1,) int64
    tail_start : int
    positions : (n_trials, n_records, n_robots, dim)
    sizes : (n_trials, n_records, n_robots)
    tail_positions : (n_trials, tail + 1, n_robots, dim), or (n_trials, 0, n_robots, dim)
        for no tail. ``dim`` here is the formation's; ``xs`` may carry one more,
        zero, coordinate (one-dimensional formations).
    max_error : (n_trials, n_steps + 1)
    min_distance : (n_trials,)
    path_length : (n_trials, n_robots)
    n_degenerate : (n_trials,) int64
    failed : (n_trials,) bool
    direction, move, err_i, dmin_i, ndeg_i, bad_i, scratch
        Work arrays of :func:`robots_step`.
    sens : tuple or None
        The sensing conditions as in :func:`_sense_rows`; None: the paper's ideal
        sensing (exact current positions).
    async_p : float or None
        The update probability of the asynchronous schedule; None: synchronous.
    keys, hist, x_init, obs, vis, terr_i, tdmin_i
        The state of the conditions: the trials' random keys (uint64), the delay
        history ``(D + 1, dim, n_trials, n)``, the initial positions ``(dim,
        n_trials, n)``, the knowledge ``obs`` and pairs ``vis`` of
        :func:`robots_step`, and the true per-robot statistics (placeholders
        where a condition is off).
    """
    n_trials = xs[0].shape[0]
    n = xs[0].shape[1]
    has_tail = tail_positions.shape[1] > 0
    for t in prange(n_trials):
        t = np.int64(t)
        for k in range(k_start, k_stop):
            if sens is None:
                _robot_block(
                    t,
                    np.int64(1),
                    xs,
                    lam,
                    dist,
                    cs,
                    adj,
                    csr,
                    newton,
                    gradient,
                    consensus,
                    robust,
                    coincide_tol,
                    block,
                    direction,
                    move,
                    err_i,
                    dmin_i,
                    ndeg_i,
                    bad_i,
                    scratch,
                    None,
                    None,
                )
                _all_pairs_min_any(t, xs, csr, dmin_i, min_distance[t], False)
                terr, tdmin = err_i, dmin_i
                if dbl is not None:
                    _true_rows_any(t, 0, n, ps, dist, cs, adj, csr, terr_i, tdmin_i)
                    _all_pairs_min_any(t, ps, csr, tdmin_i, min_distance[t], True)
                    terr, tdmin = terr_i, tdmin_i
            else:
                _sense_history(t, k, xs, hist, sens[2])
                _sense_rows_any(t, k, 0, n, xs, adj, csr, sens, keys[t], hist, x_init, obs, vis)
                if robust is not None:
                    _robust_stamp(t, k, xs, hist, x_init, sens[2], robust[3])
                _robot_block(
                    t,
                    np.int64(1),
                    xs,
                    lam,
                    dist,
                    cs,
                    adj,
                    csr,
                    newton,
                    gradient,
                    consensus,
                    robust,
                    coincide_tol,
                    block,
                    direction,
                    move,
                    err_i,
                    dmin_i,
                    ndeg_i,
                    bad_i,
                    scratch,
                    obs,
                    vis,
                )
                if dbl is None:
                    _true_rows_any(t, 0, n, xs, dist, cs, adj, csr, terr_i, tdmin_i)
                    _all_pairs_min_any(t, xs, csr, tdmin_i, min_distance[t], True)
                else:
                    _true_rows_any(t, 0, n, ps, dist, cs, adj, csr, terr_i, tdmin_i)
                    _all_pairs_min_any(t, ps, csr, tdmin_i, min_distance[t], True)
                terr, tdmin = terr_i, tdmin_i
            last = k == n_steps
            rec = -1
            if not last:
                rec = rec_index[k + 1]
            slot = -1
            if has_tail:
                slot = k + 1 - tail_start
            _advance_trial(
                t,
                k,
                last,
                rec,
                slot,
                rule,
                xs,
                lam,
                positions,
                sizes,
                tail_positions,
                max_error,
                min_distance,
                path_length,
                n_degenerate,
                failed,
                move,
                err_i,
                terr,
                tdmin,
                ndeg_i,
                bad_i,
                async_p,
                keys,
                uni,
                dbl,
                head,
                ps,
                vs,
                rec_head,
                rec_vel,
                n_sat,
                lag,
            )


@njit(**PJIT)
def _sense_blocks(k, block, xs, adj, sens, keys, hist, x_init, obs, vis, csr):
    """The sensing pass of every trial, in parallel over blocks of robots (per edge with ``csr``)."""
    n_trials, n = xs[0].shape
    for t in range(n_trials):
        _sense_history(t, k, xs, hist, sens[2])
    per_trial = (n + block - 1) // block
    for item in prange(n_trials * per_trial):
        t = item // per_trial
        lo = (item % per_trial) * block
        _sense_rows_any(t, k, lo, min(n, lo + block), xs, adj, csr, sens, keys[t], hist, x_init, obs, vis)


@njit(**PJIT)
def _true_blocks(block, xs, dist, cs, adj, err_out, dmin_out, csr):
    """:func:`_true_rows` of every trial, in parallel over blocks of robots (per edge with ``csr``)."""
    n_trials, n = xs[0].shape
    per_trial = (n + block - 1) // block
    for item in prange(n_trials * per_trial):
        t = item // per_trial
        lo = (item % per_trial) * block
        _true_rows_any(t, lo, min(n, lo + block), xs, dist, cs, adj, csr, err_out, dmin_out)


@njit(**JIT)
def run_blocks(
    xs,
    lam,
    dist,
    cs,
    adj,
    csr,
    newton,
    gradient,
    consensus,
    robust,
    coincide_tol,
    block,
    rule,
    k_start,
    k_stop,
    n_steps,
    rec_index,
    tail_start,
    positions,
    sizes,
    tail_positions,
    max_error,
    min_distance,
    path_length,
    n_degenerate,
    failed,
    direction,
    move,
    err_i,
    dmin_i,
    ndeg_i,
    bad_i,
    scratch,
    sens,
    async_p,
    keys,
    hist,
    x_init,
    obs,
    vis,
    terr_i,
    tdmin_i,
    uni,
    dbl,
    head,
    ps,
    vs,
    rec_head,
    rec_vel,
    n_sat,
    lag,
):
    """:func:`run_trials` for few trials of many robots (any ``block``).

    Every step is a parallel pass over the robot blocks (:func:`robots_step`,
    after the sensing pass when there is one), then the trials' bookkeeping.
    """
    n_trials = xs[0].shape[0]
    has_tail = tail_positions.shape[1] > 0
    for k in range(k_start, k_stop):
        if sens is None:
            robots_step(
                xs,
                lam,
                dist,
                cs,
                adj,
                csr,
                newton,
                gradient,
                consensus,
                robust,
                coincide_tol,
                block,
                direction,
                move,
                err_i,
                dmin_i,
                ndeg_i,
                bad_i,
                scratch,
                None,
                None,
            )
            if csr is not None:
                all_pairs_min(xs, csr, dmin_i, min_distance)
            terr, tdmin = err_i, dmin_i
            if dbl is not None:
                _true_blocks(block, ps, dist, cs, adj, terr_i, tdmin_i, csr)
                for t in range(n_trials):
                    _all_pairs_min_any(np.int64(t), ps, csr, tdmin_i, min_distance[t], True)
                terr, tdmin = terr_i, tdmin_i
        else:
            _sense_blocks(k, block, xs, adj, sens, keys, hist, x_init, obs, vis, csr)
            if robust is not None:
                for t in range(n_trials):
                    _robust_stamp(np.int64(t), k, xs, hist, x_init, sens[2], robust[3])
            robots_step(
                xs,
                lam,
                dist,
                cs,
                adj,
                csr,
                newton,
                gradient,
                consensus,
                robust,
                coincide_tol,
                block,
                direction,
                move,
                err_i,
                dmin_i,
                ndeg_i,
                bad_i,
                scratch,
                obs,
                vis,
            )
            if dbl is None:
                _true_blocks(block, xs, dist, cs, adj, terr_i, tdmin_i, csr)
                for t in range(n_trials):
                    _all_pairs_min_any(np.int64(t), xs, csr, tdmin_i, min_distance[t], True)
            else:
                _true_blocks(block, ps, dist, cs, adj, terr_i, tdmin_i, csr)
                for t in range(n_trials):
                    _all_pairs_min_any(np.int64(t), ps, csr, tdmin_i, min_distance[t], True)
            terr, tdmin = terr_i, tdmin_i
        last = k == n_steps
        rec = -1
        if not last:
            rec = rec_index[k + 1]
        slot = -1
        if has_tail:
            slot = k + 1 - tail_start
        for t in range(n_trials):
            _advance_trial(
                np.int64(t),
                k,
                last,
                rec,
                slot,
                rule,
                xs,
                lam,
                positions,
                sizes,
                tail_positions,
                max_error,
                min_distance,
                path_length,
                n_degenerate,
                failed,
                move,
                err_i,
                terr,
                tdmin,
                ndeg_i,
                bad_i,
                async_p,
                keys,
                uni,
                dbl,
                head,
                ps,
                vs,
                rec_head,
                rec_vel,
                n_sat,
                lag,
            )


@njit(**JIT)
def _advance_trial(
    t,
    k,
    last,
    rec,
    tail_slot,
    rule,
    xs,
    lam,
    positions,
    sizes,
    tail_positions,
    max_error,
    min_distance,
    path_length,
    n_degenerate,
    failed,
    move,
    err_i,
    terr_i,
    tdmin_i,
    ndeg_i,
    bad_i,
    async_p,
    keys,
    uni,
    dbl,
    head,
    ps,
    vs,
    rec_head,
    rec_vel,
    n_sat,
    lag,
):
    """Trial ``t``'s bookkeeping after step ``k`` of :func:`run_trials`.

    ``terr_i``, ``tdmin_i``: the true per-robot statistics (recorded);
    ``err_i``: what each robot measured (the step-size rule's input). The vehicle
    arguments are those of :func:`run_lanes` in the layout of ``xs`` (``head``
    ``(n_trials, n)``, ``ps`` and ``vs`` tuples of ``(n_trials, n)``).
    """
    dim = positions.shape[3]
    n = xs[0].shape[1]
    emax = 0.0
    dmin = np.inf
    ndeg = 0
    frozen = False
    for i in range(n):
        emax = max(emax, terr_i[t, i])
        dmin = min(dmin, tdmin_i[t, i])
        ndeg += ndeg_i[t, i]
        frozen = frozen or bad_i[t, i]
    max_error[t, k] = emax
    min_distance[t] = min(min_distance[t], dmin)
    if last:
        return
    n_degenerate[t] += ndeg
    if frozen:
        failed[t] = True
    for i in range(n):
        active = True
        if async_p is not None:
            active = lane_uniform(keys[t], k, i, 0, STREAM_SCHEDULE) < async_p
        go = active and not frozen
        if uni is not None:
            mx = move[0, t, i] if go else 0.0
            my = move[1, t, i] if go else 0.0
            px, py, th, ds, sat, lg = _unicycle_robot(xs[0][t, i], xs[1][t, i], head[t, i], mx, my, uni)
            xs[0][t, i] = px
            xs[1][t, i] = py
            head[t, i] = th
            path_length[t, i] += ds
            n_sat[t] += sat
            lag[t] = max(lag[t], lg)
        elif dbl is not None:
            dt, kp, kd, amax = dbl
            u2 = 0.0
            for c in range(dim):
                mv = move[c, t, i] if go else 0.0
                u2 += (kd * (mv / dt - vs[c][t, i]) + kp * (xs[c][t, i] - ps[c][t, i])) ** 2
            f = 1.0
            if u2 > amax * amax:
                f = amax / np.sqrt(u2)
                n_sat[t] += 1
            step2 = 0.0
            lag2 = 0.0
            for c in range(dim):
                mv = move[c, t, i] if go else 0.0
                uc = (kd * (mv / dt - vs[c][t, i]) + kp * (xs[c][t, i] - ps[c][t, i])) * f
                xs[c][t, i] += mv
                dp = vs[c][t, i] * dt + 0.5 * uc * dt * dt
                ps[c][t, i] += dp
                vs[c][t, i] += uc * dt
                step2 += dp * dp
                e = ps[c][t, i] - xs[c][t, i]
                lag2 += e * e
            path_length[t, i] += np.sqrt(step2)
            lag[t] = max(lag[t], np.sqrt(lag2))
        elif go:
            step2 = 0.0
            for c in range(dim):
                mv = move[c, t, i]
                step2 += mv * mv
                xs[c][t, i] += mv
            path_length[t, i] += np.sqrt(step2)
        if active:
            if rule == 1 and err_i[t, i] < 2.0 * lam[t, i]:
                lam[t, i] = 0.5 * lam[t, i]
        if rec >= 0:
            sizes[t, rec, i] = lam[t, i]
            for c in range(dim):
                positions[t, rec, i, c] = _trial_body(xs, ps, head, uni, dbl, c, t, i)
            if uni is not None:
                rec_head[t, rec, i] = head[t, i]
            if dbl is not None:
                for c in range(dim):
                    rec_vel[t, rec, i, c] = vs[c][t, i]
        if tail_slot >= 0:
            for c in range(dim):
                tail_positions[t, tail_slot, i, c] = _trial_body(xs, ps, head, uni, dbl, c, t, i)


@njit(**JIT)
def _trial_body(xs, ps, head, uni, dbl, c, t, i):
    """:func:`_lanes_body` in the layout of :func:`run_trials`."""
    if uni is not None:
        if c == 0:
            return xs[0][t, i] - uni[0] * np.cos(head[t, i])
        return xs[1][t, i] - uni[0] * np.sin(head[t, i])
    if dbl is not None:
        return ps[c][t, i]
    return xs[c][t, i]


# == trials in the SIMD lanes: the engine for small formations ==============================
#
# Layout: ``X`` is a tuple of dim arrays of shape ``(n_robots, n_trials)``: coordinate ``c``
# of robot ``j`` in trial ``t`` at ``X[c][j, t]``, so that the loop over a block of trials
# (the lanes) reads contiguous memory and compiles to SIMD code for any number of robots.
# A robot's sums over the other robots run in index order, lane by lane, so a trial's
# bits depend neither on the block it falls in nor on the machine's vector width.
#
# Random numbers of the conditions in the lanes: one SplitMix64 finalizer per counter,
# ``mix64(key ^ (k G1 + i G2 + j G3 + stream G4))``; its 64 bits give two 24-bit uniforms,
# and sensing noise is their Box-Muller transform evaluated in float32 (logarithm and
# sine/cosine by polynomials, so that the lanes stay vectorized): Gaussian deviates
# truncated at sqrt(-2 ln 2^-24) = 5.77 standard deviations. newtonform._rng holds the
# same functions in NumPy.

_F0 = np.float32(0.0)
_F1 = np.float32(1.0)
_F2 = np.float32(2.0)
_FH = np.float32(0.5)
_FQ = np.float32(0.25)
_F4 = np.float32(4.0)
_FM2 = np.float32(-2.0)
_F24 = np.float32(2.0**-24)
_FLN2 = np.float32(0.6931471805599453)
_FSQRT2 = np.float32(1.4142135623730951)
_F2PI = np.float32(6.283185307179586)
_FL3 = np.float32(1.0 / 3.0)
_FL5 = np.float32(1.0 / 5.0)
_FL7 = np.float32(1.0 / 7.0)
_FL9 = np.float32(1.0 / 9.0)
_FS3 = np.float32(-1.0 / 6.0)
_FS5 = np.float32(1.0 / 120.0)
_FS7 = np.float32(-1.0 / 5040.0)
_FS9 = np.float32(1.0 / 362880.0)
_FC2 = np.float32(-0.5)
_FC4 = np.float32(1.0 / 24.0)
_FC6 = np.float32(-1.0 / 720.0)
_FC8 = np.float32(1.0 / 40320.0)
_U24 = np.uint64(0xFFFFFF)
_S8 = np.uint64(8)
_S40 = np.uint64(40)
_I23 = np.int32(23)
_IFF = np.int32(0xFF)
_I127 = np.int32(127)
_I1 = np.int32(1)
_IMANT = np.int32(0x7FFFFF)
_IONE = np.int32(0x3F800000)


@intrinsic
def f32_bits(typingctx, x):
    """The IEEE-754 bits of a float32 as an int32."""
    if not (isinstance(x, types.Float) and x.bitwidth == 32):
        return None

    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.IntType(32))

    return types.int32(types.float32), codegen


@intrinsic
def bits_f32(typingctx, x):
    """The float32 whose IEEE-754 bits are the int32 ``x``."""
    if not (isinstance(x, types.Integer) and x.bitwidth == 32):
        return None

    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.FloatType())

    return types.float32(types.int32), codegen


@njit(inline="always", **JIT)
def _lane(t0, ln):
    """Trial ``t0 + ln`` as an unsigned index. A signed one may be negative for numba, which then
    wraps it around per element: the loads and stores of the lanes become gathers and scatters."""
    return np.uint64(t0 + ln)


@njit(inline="always", **JIT)
def lane_bits(key, k, i, j, stream):
    """64 random bits for the counter ``(k, i, j, stream)`` of ``key`` (one finalizer round)."""
    return _mix(
        key ^ (np.uint64(k) * _G1 + np.uint64(i) * _G2 + np.uint64(j) * _G3 + np.uint64(stream) * _G4)
    )


@njit(inline="always", **JIT)
def lane_uniform(key, k, i, j, stream):
    """A uniform number in ``[0, 1)`` (24 bits, as float64) for the counter ``(k, i, j, stream)``."""
    # through int32: AVX2 converts int32, not uint64, to floating point in one instruction
    return np.float64(np.int32((lane_bits(key, k, i, j, stream) >> _S8) & _U24)) * 2.0**-24


@njit(inline="always", **JIT)
def lane_u24(key, k, i, j, stream):
    """The 24 bits of :func:`lane_uniform` as an int32: ``lane_uniform == lane_u24 * 2**-24``."""
    return np.int32((lane_bits(key, k, i, j, stream) >> _S8) & _U24)


@njit(**JIT)
def u24_threshold(p):
    """``ceil(p 2^24)``: for the integer ``m = lane_u24(...)``, ``m >= it`` exactly when
    ``lane_uniform(...) >= p`` and ``m < it`` exactly when ``lane_uniform(...) < p`` (``p`` in [0, 1])."""
    return np.int32(np.ceil(p * 16777216.0))


@njit(inline="always", **JIT)
def _log32(u):
    """``log(u)`` for float32 ``u > 0``, to about 1e-7 relative (exponent and atanh series)."""
    b = f32_bits(u)
    e = ((b >> _I23) & _IFF) - _I127
    m = bits_f32(np.int32((b & _IMANT) | _IONE))  # in [1, 2)
    big = m > _FSQRT2
    m = m * _FH if big else m
    e = e + 1 if big else e
    s = (m - _F1) / (m + _F1)
    s2 = s * s
    p = _F1 + s2 * (_FL3 + s2 * (_FL5 + s2 * (_FL7 + s2 * _FL9)))
    return np.float32(e) * _FLN2 + _F2 * s * p


@njit(**JIT_IEEE)
def _box_muller32(u1, u2):
    """Two standard normal numbers (float32) from float32 uniforms ``u1`` in (0, 1] and ``u2`` in [0, 1).

    Compiled without fast-math flags and not inlined by numba, so that LLVM, which inlines
    it, keeps every operation as written (no fused multiply-add, no reassociation): the
    numbers do not depend on the loop that draws them, and equal newtonform._rng's.
    """
    r = np.sqrt(_FM2 * _log32(u1))
    q = np.floor(u2 * _F4 + _FH)  # quadrant 0..4
    th = (u2 - q * _FQ) * _F2PI  # in [-pi/4, pi/4]
    t2 = th * th
    sn = th * (_F1 + t2 * (_FS3 + t2 * (_FS5 + t2 * (_FS7 + t2 * _FS9))))
    cs = _F1 + t2 * (_FC2 + t2 * (_FC4 + t2 * (_FC6 + t2 * _FC8)))
    # rotate (cos, sin) of th by q quarter turns, arithmetically (selects would not vectorize)
    qi = np.int32(q)
    swap = np.float32(qi & _I1)
    x = cs + swap * (sn - cs)
    y = sn + swap * (cs - sn)
    sign_c = _F1 - _F2 * np.float32(((qi + _I1) >> _I1) & _I1)
    sign_s = _F1 - _F2 * np.float32((qi >> _I1) & _I1)
    return r * (sign_c * x), r * (sign_s * y)


@njit(inline="always", **JIT)
def _bits_u1(bits):
    """The uniform in (0, 1] (float32) of bits 40..63 of ``bits``."""
    return (np.float32(np.int32((bits >> _S40) & _U24)) + _F1) * _F24


@njit(inline="always", **JIT)
def _bits_u2(bits):
    """The uniform in [0, 1) (float32) of bits 8..31 of ``bits``."""
    return np.float32(np.int32((bits >> _S8) & _U24)) * _F24


@njit(inline="always", **JIT)
def lane_normals(bits):
    """Two standard normal numbers (float32 Box-Muller) from 64 random bits."""
    n1, n2 = _box_muller32(_bits_u1(bits), _bits_u2(bits))
    return np.float64(n1), np.float64(n2)


# The noise passes draw their normals in two loops: the 64-bit hashes and uniforms (4
# lanes per 256-bit vector), then the float32 Box-Muller transform alone, which then
# runs on 8 lanes per vector. The numbers are those of lane_normals, at about half the cost.
@njit(**JIT)
def _uniforms_to_normals(z):
    """Replace the uniforms ``z[0, l]`` in (0, 1] and ``z[1, l]`` in [0, 1) by their Box-Muller pair."""
    for ln in range(z.shape[1]):
        n1, n2 = _box_muller32(z[0, ln], z[1, ln])
        z[0, ln] = n1
        z[1, ln] = n2


@njit(**JIT)
def _trial_normals(keys, t0, k, i, j, s, z):
    """``z[:, l]`` (float32, ``(2, B)``): :func:`lane_normals` of ``lane_bits(keys[t0 + l], k, i, j, s)``."""
    for ln in range(z.shape[1]):
        b = lane_bits(keys[_lane(t0, ln)], k, i, j, s)
        z[0, ln] = _bits_u1(b)
        z[1, ln] = _bits_u2(b)
    _uniforms_to_normals(z)


@njit(**JIT)
def _row_normals(key, k, i, stream, z):
    """``z[:, j]`` (float32, ``(2, n)``): :func:`lane_normals` of ``lane_bits(key, k, i, j, stream)``."""
    for j in range(z.shape[1]):
        b = lane_bits(key, k, i, j, stream)
        z[0, j] = _bits_u1(b)
        z[1, j] = _bits_u2(b)
    _uniforms_to_normals(z)


@njit(inline="always", **JIT)
def _base(X, hist, x_init, delay, k, c, j, t):
    """``X_j(k - D)`` (``X_j(0)`` while ``k < D``), coordinate ``c``, in the lane layout."""
    if delay == 0:
        return X[c][j, t]
    if k < delay:
        return x_init[c, j, t]
    return hist[(k - delay) % (delay + 1), c, j, t]


@njit(**JIT)
def _lanes_knowledge(k, i, j, t0, t1, X, sens, keys, hist, x_init, held, nbuf):
    """Robot ``i``'s knowledge of robot ``j`` in trials ``t0..t1-1`` at step ``k``, into ``nbuf``.

    ``nbuf[c, ln]`` gets coordinate ``c`` for lane ``ln``; lost updates keep ``held``. Each
    condition is one loop over the lanes, so that every loop vectorizes.
    """
    noise, rnoise, delay, loss, _ = sens
    dim = len(X)
    B = t1 - t0
    if delay == 0:
        for c in range(dim):
            src = X[c][j]
            for ln in range(B):
                nbuf[c, ln] = src[_lane(t0, ln)]
    elif k < delay:
        for c in range(dim):
            for ln in range(B):
                nbuf[c, ln] = x_init[c, j, _lane(t0, ln)]
    else:
        slot = (k - delay) % (delay + 1)
        for c in range(dim):
            for ln in range(B):
                nbuf[c, ln] = hist[slot, c, j, _lane(t0, ln)]
    if noise > 0.0:
        z = nbuf[dim].view(np.float32).reshape((2, B))  # the spare row as float32 scratch
        for q in range((dim + 1) // 2):
            _trial_normals(keys, t0, k, i, j, STREAM_NOISE + 8 * q, z)
            if 2 * q + 1 < dim:
                for ln in range(B):
                    nbuf[2 * q, ln] += noise * np.float64(z[0, ln])
                    nbuf[2 * q + 1, ln] += noise * np.float64(z[1, ln])
            else:
                for ln in range(B):
                    nbuf[2 * q, ln] += noise * np.float64(z[0, ln])
    if rnoise > 0.0:
        z = nbuf[dim].view(np.float32).reshape((2, B))
        _trial_normals(keys, t0, k, i, j, STREAM_RANGE, z)
        for ln in range(B):
            r2 = 0.0
            for c in range(dim):
                e = nbuf[c, ln] - X[c][i, _lane(t0, ln)]
                r2 += e * e
            r = np.sqrt(r2)
            eps = rnoise * np.float64(z[0, ln])
            s = (r + eps) / r if r > 0.0 else 1.0
            for c in range(dim):
                nbuf[c, ln] = X[c][i, _lane(t0, ln)] + s * (nbuf[c, ln] - X[c][i, _lane(t0, ln)])
    if loss > 0.0:
        if k == 0:
            for c in range(dim):
                for ln in range(B):
                    held[c, i, j, _lane(t0, ln)] = nbuf[c, ln]
        else:
            # the draws in one loop and the selects in another: together in one loop, the
            # two did not vectorize (2.6x slower)
            thr = u24_threshold(loss)
            got = nbuf[dim]  # the spare row: 1.0 where the update arrives
            for ln in range(B):
                got[ln] = np.float64(lane_u24(keys[_lane(t0, ln)], k, i, j, STREAM_LOSS) >= thr)
            for c in range(dim):
                hrow = held[c, i, j]
                for ln in range(B):
                    h = hrow[_lane(t0, ln)]
                    v = nbuf[c, ln] if got[ln] != 0.0 else h
                    hrow[_lane(t0, ln)] = v
                    nbuf[c, ln] = v


@njit(**JIT)
def _known(know, nbuf, X, c, j, ln, t):
    """Coordinate ``c`` of robot ``j`` as the lane's observer knows it (exact when ``know`` is None).

    Like every helper here that branches on an argument being None, this is a separate
    function, not ``inline="always"``: numba prunes the branch when it compiles the helper
    for ``know`` None, and LLVM inlines what is left. Inlined by numba, the branch stays in
    the caller's loop, which then does not vectorize (the lanes ran scalar, 2.5x slower).
    """
    if know is None:
        return X[c][j, t]
    return nbuf[c, ln]


#: Row stride of newton-robust's sums in the lanes (at least its lane width): rows a
#: constant distance apart need no run-time overlap checks, so the loop that adds to
#: its nine rows vectorizes (with a row stride known only at run time it did not).
_RS = 256


@njit(**JIT)
def _lanes_robust_start(k, i, t0, t1, X, robust, know, hist, x_init):
    """``newton-robust``'s sums of robot ``i`` in trials ``t0..t1-1`` before the other robots.

    Returns the flat sums, row ``r`` of lane ``ln`` at ``r * _RS + ln`` (``B <= _RS``:
    kernels.engine.lane_width caps newton-robust's blocks there). Rows: ``W``, ``sc``
    (dim), ``sr`` (dim), ``S`` (dim x dim, row-major), as in :func:`robust_robot`; the
    robot's own term is ``W = 1`` and, with the snapshot under a delay,
    ``sr = X_i(k - D) - X_i(k)``.
    """
    dim = len(X)
    B = t1 - t0
    if B > _RS:  # the rows of a wider block would overlap
        raise ValueError("newton-robust's lane blocks hold at most _RS trials")
    racc = np.zeros((1 + 2 * dim + dim * dim) * _RS)
    for ln in range(B):
        racc[ln] = 1.0
    if know is not None:
        if robust[2] and know[2] > 0:
            for c in range(dim):
                for ln in range(B):
                    t = _lane(t0, ln)
                    racc[(1 + dim + c) * _RS + ln] = _base(X, hist, x_init, know[2], k, c, i, t) - X[c][i, t]
    return racc


@njit(**JIT)
def _lanes_robust_finish(B, dim, racc, acc, ndeg):
    """``A_i`` of ``newton-robust`` per lane from the sums of :func:`_lanes_robust_start`, into ``acc``."""
    if dim == 2:  # in scalars, so that the loop over the lanes vectorizes
        for ln in range(B):
            w_s = racc[ln]
            ok = w_s > 1.0
            m00 = racc[5 * _RS + ln] - racc[1 * _RS + ln] * racc[3 * _RS + ln] / w_s
            m01 = racc[6 * _RS + ln] - racc[1 * _RS + ln] * racc[4 * _RS + ln] / w_s
            m10 = racc[7 * _RS + ln] - racc[2 * _RS + ln] * racc[3 * _RS + ln] / w_s
            m11 = racc[8 * _RS + ln] - racc[2 * _RS + ln] * racc[4 * _RS + ln] / w_s
            zero = (m00 == 0.0) & (m01 == 0.0) & (m10 == 0.0) & (m11 == 0.0)
            ndeg[ln] += np.int64(ok & zero)
            q00, q01, q10, q11 = _polar2(m00, m01, m10, m11)
            a0 = (racc[3 * _RS + ln] - (racc[1 * _RS + ln] * q00 + racc[2 * _RS + ln] * q10)) / w_s
            a1 = (racc[4 * _RS + ln] - (racc[1 * _RS + ln] * q01 + racc[2 * _RS + ln] * q11)) / w_s
            acc[0, ln] = a0 if ok else 0.0
            acc[1, ln] = a1 if ok else 0.0
        return
    m = np.empty((dim, dim))
    for ln in range(B):
        w_s = racc[ln]
        if w_s <= 1.0:
            for c in range(dim):
                acc[c, ln] = 0.0
            continue
        zero = True
        for a in range(dim):
            for b in range(dim):
                s_ab = racc[(1 + 2 * dim + a * dim + b) * _RS + ln]
                v = s_ab - racc[(1 + a) * _RS + ln] * racc[(1 + dim + b) * _RS + ln] / w_s
                m[a, b] = v
                zero = zero and v == 0.0
        ndeg[ln] += np.int64(zero)
        q = _polar_nd(m)
        for b in range(dim):
            sq = 0.0
            for a in range(dim):
                sq += racc[(1 + a) * _RS + ln] * q[a, b]
            acc[b, ln] = (racc[(1 + dim + b) * _RS + ln] - sq) / w_s


@njit(**JIT)
def _lanes_robot(
    k,
    i,
    t0,
    t1,
    X,
    lam,
    dist,
    cs,
    adj,
    newton,
    gradient,
    consensus,
    robust,
    coincide_tol,
    know,
    radius2,
    keys,
    hist,
    x_init,
    held,
    acc,
    nbuf,
    err,
    dmin,
    ndeg,
    move,
    err_i,
    dmin_i,
    ndeg_i,
    bad_i,
    rule_pass,
):
    """The law's move of robot ``i`` in trials ``t0..t1-1`` (lanes) at step ``k``.

    ``know``: the sensing conditions that change what robots know (delay, noise, loss;
    None: exact positions); ``radius2``: the squared sensing radius (None: unlimited);
    ``rule_pass``: None, or True to apply the coincident-robot rule (second pass of the
    Newton law for lanes where robot ``i`` has a robot within ``coincide_tol``). Each is
    None or not at compile time, so each combination compiles to straight SIMD loops.
    """
    dim = len(X)
    n = X[0].shape[0]
    B = t1 - t0
    # coordinates 0 and 1 as plain integers: as literals, each compiled _known once more
    C0 = np.int64(0)
    C1 = np.int64(1)
    for ln in range(B):
        for c in range(dim):
            acc[c, ln] = 0.0
        err[ln] = 0.0
        dmin[ln] = np.inf
        ndeg[ln] = 0
    if newton is not None:
        werr = newton[0] == W_ERROR
        wsum = newton[0] == W_SUM
        tol2 = newton[2] * newton[2]
    if robust is not None:
        racc = _lanes_robust_start(k, i, t0, t1, X, robust, know, hist, x_init)
    for j in range(n):
        if j == i:
            continue
        if know is not None:
            _lanes_knowledge(k, i, j, t0, t1, X, know, keys, hist, x_init, held, nbuf)
        d = 0.0
        if dist is not None:
            d = dist[i, j]
        if cs is not None:
            d = _template_distance(cs, i, j)
        nbij = adj[i, j]
        for ln in range(B):
            t = _lane(t0, ln)
            dx0 = X[0][i, t] - _known(know, nbuf, X, C0, j, ln, t)
            dx1 = X[1][i, t] - _known(know, nbuf, X, C1, j, ln, t)
            s = dx1 * dx1
            for c in range(2, dim):
                e = X[c][i, t] - _known(know, nbuf, X, c, j, ln, t)
                s += e * e
            r2 = dx0 * dx0 + s
            delta = np.sqrt(r2)
            gap = d - delta
            # limited range: the pair is computed as a neighbour and its contribution masked
            # (a factor 0 or 1), so the loop keeps the shape it has without the condition
            nb = nbij
            fv = 1.0
            if radius2 is not None:
                tr2 = 0.0
                for c in range(dim):
                    e = X[c][i, t] - X[c][j, t]
                    tr2 += e * e
                fv = np.float64(tr2 <= radius2)
            coinc = delta < coincide_tol
            if newton is not None:
                if rule_pass is not None:
                    u0 = (1.0 if j < i else -1.0) if coinc else dx0
                    u1 = 0.0 if coinc else dx1
                    c0, ck, singular = _newton_pair(
                        gap,
                        u0,
                        u1,
                        0.0 if coinc else s,
                        1.0 if coinc else delta,
                        1.0 if coinc else r2,
                        nb,
                        werr,
                        wsum,
                        newton[1],
                        tol2,
                    )
                    c0 *= fv
                    ck *= fv
                    acc[0, ln] += c0
                    acc[1, ln] += ck * u1
                    for c in range(2, dim):
                        acc[c, ln] += ck * (0.0 if coinc else X[c][i, t] - _known(know, nbuf, X, c, j, ln, t))
                    ndeg[ln] += np.int64(nb & (singular | coinc) & (fv > 0.0))
                else:
                    c0, ck, singular = _newton_pair(
                        gap, dx0, dx1, s, delta, r2, nb, werr, wsum, newton[1], tol2
                    )
                    c0 *= fv
                    ck *= fv
                    acc[0, ln] += c0
                    acc[1, ln] += ck * dx1
                    for c in range(2, dim):
                        acc[c, ln] += ck * (X[c][i, t] - _known(know, nbuf, X, c, j, ln, t))
                    ndeg[ln] += np.int64(nb & singular & (fv > 0.0))
            if gradient is not None:
                u0 = (1.0 if j < i else -1.0) if coinc else dx0
                u1 = 0.0 if coinc else dx1
                c_sq = -(delta * delta - d * d) * (delta if coinc else 1.0)
                c_dist = (d - delta) / (1.0 if coinc else delta)
                cc = (c_sq if gradient[0] else c_dist) * (np.float64(nb) * fv)
                acc[0, ln] += cc * u0
                acc[1, ln] += cc * u1
                for c in range(2, dim):
                    acc[c, ln] += cc * (0.0 if coinc else X[c][i, t] - _known(know, nbuf, X, c, j, ln, t))
                ndeg[ln] += np.int64(nb & coinc & (fv > 0.0))
            if robust is not None and dim == 2:
                # the plane's nine sums spelled out: with the loops over a and b below, the
                # batch ran 1.8x slower (the same sums, in the same order)
                w = np.float64(nb) * fv
                racc[ln] += w
                e0 = (robust[1][0, j] - robust[1][0, i]) * w
                e1 = (robust[1][1, j] - robust[1][1, i]) * w
                r0 = _known(know, nbuf, X, C0, j, ln, t) - X[0][i, t]
                r1 = _known(know, nbuf, X, C1, j, ln, t) - X[1][i, t]
                racc[1 * _RS + ln] += e0
                racc[2 * _RS + ln] += e1
                racc[3 * _RS + ln] += r0 * w
                racc[4 * _RS + ln] += r1 * w
                racc[5 * _RS + ln] += e0 * r0
                racc[6 * _RS + ln] += e0 * r1
                racc[7 * _RS + ln] += e1 * r0
                racc[8 * _RS + ln] += e1 * r1
            elif robust is not None:
                w = np.float64(nb) * fv
                racc[ln] += w
                for a in range(dim):
                    ea = (robust[1][a, j] - robust[1][a, i]) * w
                    ra = _known(know, nbuf, X, a, j, ln, t) - X[a][i, t]
                    racc[(1 + a) * _RS + ln] += ea
                    racc[(1 + dim + a) * _RS + ln] += ra * w
                    for b in range(dim):
                        rb = _known(know, nbuf, X, b, j, ln, t) - X[b][i, t]
                        racc[(1 + 2 * dim + a * dim + b) * _RS + ln] += ea * rb
            if consensus is not None:
                m = np.float64(nb) * fv
                acc[0, ln] += dx0 * m
                acc[1, ln] += dx1 * m
                for c in range(2, dim):
                    acc[c, ln] += (X[c][i, t] - _known(know, nbuf, X, c, j, ln, t)) * m
            err[ln] = max(err[ln], abs(gap) * fv if nb else 0.0)
            dmin[ln] = min(dmin[ln], delta)
    if robust is not None:
        _lanes_robust_finish(B, dim, racc, acc, ndeg)
    # finish: the move of each lane (as _robot_block)
    for ln in range(B):
        t = _lane(t0, ln)
        if consensus is not None:
            for c in range(dim):
                acc[c, ln] = consensus[0][i, c] - acc[c, ln]
        scale = 1.0
        if gradient is not None:
            scale = gradient[1]
        if consensus is not None:
            scale = consensus[1]
        if robust is not None:
            scale = robust[0]
        # |scale A_i|^2 = fma(v_0, v_0, fma(v_1, v_1, ...)): one order in every lane. As a
        # plain sum, the vectorized lanes and the scalar remainder fused its terms in
        # different orders, so that a trial's bits depended on the lane width
        norm2 = 0.0
        for c in range(dim - 1, -1, -1):
            v = scale * acc[c, ln]
            norm2 = _sq_add(v, norm2)
        # a robot whose move is not finite does not move (and freezes its trial)
        finite = np.isfinite(norm2)
        norm2 = norm2 if finite else 0.0
        norm = np.sqrt(norm2)
        lm = lam[i, t]
        if newton is not None:
            f = lm / norm if norm2 > 0.0 else 0.0
        else:
            f = lm / norm if norm > lm else 1.0
        for c in range(dim):
            move[c, i, ln] = (scale * (acc[c, ln] if finite else 0.0)) * f
        bad_i[i, ln] = not finite
        err_i[i, ln] = err[ln]
        dmin_i[i, ln] = dmin[ln]
        ndeg_i[i, ln] = ndeg[ln] + np.int64(not finite)


@njit(**JIT_EXACT)
def _lanes_true(t0, t1, X, dist, cs, adj, terr, tdmin):
    """True max pair error over the controlled pairs and min distance of trials ``t0..t1-1``.

    Sums in index order without fused multiply-adds: ``newtonform.metrics`` rounds the same way.
    """
    dim = len(X)
    n = X[0].shape[0]
    for ln in range(t1 - t0):
        terr[ln] = 0.0
        tdmin[ln] = np.inf
    for i in range(n):
        for j in range(i + 1, n):
            d = 0.0
            if dist is not None:
                d = dist[i, j]
            if cs is not None:
                d = _template_distance(cs, i, j)
            a = adj[i, j]
            for ln in range(t1 - t0):
                t = _lane(t0, ln)
                s = 0.0
                for c in range(dim):
                    e = X[c][i, t] - X[c][j, t]
                    s += e * e
                delta = np.sqrt(s)
                terr[ln] = max(terr[ln], abs(d - delta) if a else 0.0)
                tdmin[ln] = min(tdmin[ln], delta)


@njit(inline="always", **JIT)
def _unicycle_robot(px, py, th, mx, my, uni):
    """One unicycle's step (:mod:`newtonform.vehicles.unicycle`): look-ahead point ``(px, py)``,
    heading ``th``, the move ``(mx, my)`` asked of the point; ``uni`` is ``(l, dt, max_speed,
    max_turn_rate, wheel_base / 2, max_wheel_speed)``.

    Returns the new point and heading, the centre's arc length, whether the limits cut the
    commands (0 or 1) and the distance from the point to its waypoint.
    """
    ahead, dt, vmax, wmax, hb, wheel_max = uni
    c = np.cos(th)
    s = np.sin(th)
    ux = mx / dt
    uy = my / dt
    v = c * ux + s * uy
    w = (-s * ux + c * uy) / ahead
    wheel = max(abs(v + hb * w), abs(v - hb * w))
    f = min(min(vmax / abs(v), wmax / abs(w)), wheel_max / wheel)
    sat = 0
    if f < 1.0:
        v = v * f
        w = w * f
        sat = 1
    h = 0.5 * w * dt
    chord = 1.0 - h * h / 6.0 if abs(h) < 1e-4 else np.sin(h) / h
    mid = th + h
    arc = v * dt * chord
    cx = px - ahead * c + arc * np.cos(mid)
    cy = py - ahead * s + arc * np.sin(mid)
    th2 = mid + h
    two_pi = 2.0 * np.pi
    th2 = th2 - two_pi * np.floor((th2 + np.pi) / two_pi)
    qx = cx + ahead * np.cos(th2)
    qy = cy + ahead * np.sin(th2)
    ex = px + mx - qx
    ey = py + my - qy
    return qx, qy, th2, abs(v) * dt, sat, np.sqrt(ex * ex + ey * ey)


@njit(**JIT)
def _lanes_body(X, P, head, uni, dbl, c, i, t):
    """Coordinate ``c`` of robot ``i``'s body in trial ``t`` (lane layout): the point, the
    unicycle's centre behind it, or the double integrator's tracked position."""
    if uni is not None:
        if c == 0:
            return X[0][i, t] - uni[0] * np.cos(head[i, t])
        return X[1][i, t] - uni[0] * np.sin(head[i, t])
    if dbl is not None:
        return P[c][i, t]
    return X[c][i, t]


@njit(**JIT)
def run_lanes(
    blk0,
    blk1,
    X,
    lam,
    dist,
    cs,
    adj,
    newton,
    gradient,
    consensus,
    robust,
    coincide_tol,
    lanes,
    rule,
    k_start,
    k_stop,
    n_steps,
    rec_index,
    tail_start,
    positions,
    sizes,
    tail_positions,
    max_error,
    min_distance,
    path_length,
    n_degenerate,
    failed,
    know,
    radius2,
    async_p,
    keys,
    hist,
    x_init,
    held,
    uni,
    dbl,
    head,
    P,
    V,
    rec_head,
    rec_vel,
    n_sat,
    lag,
):
    """:func:`run_trials` with the trials in the SIMD lanes (steps ``k_start .. k_stop - 1``).

    Serial over the blocks ``blk0 .. blk1 - 1`` of ``lanes`` trials each (the last may be
    shorter); :func:`newtonform._threads.run_ranges` runs ranges of them on threads.

    Same semantics as :func:`run_trials` (see there); ``X`` and ``lam`` are in the lane
    layout ``(n_robots, n_trials)`` per coordinate, and ``hist``, ``x_init`` and ``held``
    (``(dim, n, n, n_trials)``, the knowledge kept when updates are lost) too. The
    sensing conditions come as ``know`` (delay, noise, loss: the tuple of
    :func:`_sense_rows`, or None) and ``radius2`` (the squared sensing radius, or None).

    The vehicle: ``uni`` (the unicycle's tuple of :func:`_unicycle_robot`; ``X`` holds
    the look-ahead points and ``head`` ``(n, n_trials)`` the headings) or ``dbl`` (the
    double integrator's ``(dt, k_p, k_d, max_accel)``; ``X`` holds the waypoints, ``P``
    and ``V`` the bodies' positions and velocities in the lane layout, and the recorded
    errors are the bodies'), or neither (single integrators: the other arguments are
    placeholders and the compiled loop is the single integrator's). ``rec_head``
    ``(n_trials, n_records, n)`` and ``rec_vel`` ``(n_trials, n_records, n, dim)`` get the
    recorded headings and velocities; ``n_sat`` and ``lag`` ``(n_trials,)`` the running
    saturation counts and the largest waypoint lag.
    """
    dim = len(X)
    n, n_trials = X[0].shape
    fdim = positions.shape[3]
    has_tail = tail_positions.shape[1] > 0
    for blk in range(blk0, blk1):
        t0 = blk * lanes
        t1 = min(n_trials, t0 + lanes)
        B = t1 - t0
        acc = np.empty((dim, B))
        nbuf = np.empty((dim + 1, B))
        err = np.empty(B)
        dmin = np.empty(B)
        ndeg = np.empty(B, dtype=np.int64)
        move = np.empty((dim, n, B))
        err_i = np.empty((n, B))
        dmin_i = np.empty((n, B))
        ndeg_i = np.empty((n, B), dtype=np.int64)
        bad_i = np.empty((n, B), dtype=np.bool_)
        terr = np.empty(B)
        tdmin = np.empty(B)
        frozen = np.empty(B, dtype=np.bool_)
        fail = np.zeros(B, dtype=np.bool_)
        mind = np.empty(B)
        ndtot = np.zeros(B, dtype=np.int64)
        path = np.empty((n, B))
        nsat = np.zeros(B, dtype=np.int64)
        lagm = np.zeros(B)
        ubuf = np.empty(dim)
        for ln in range(B):
            mind[ln] = min_distance[_lane(t0, ln)]
            if uni is not None or dbl is not None:
                nsat[ln] = n_sat[_lane(t0, ln)]
                lagm[ln] = lag[_lane(t0, ln)]
            for i in range(n):
                path[i, ln] = path_length[_lane(t0, ln), i]
        # the arguments of _lanes_robot after (k, i, t0, t1), one tuple for both passes
        robot_args = (
            (X, lam, dist, cs, adj, newton, gradient, consensus, robust, coincide_tol, know, radius2)
            + (keys, hist, x_init, held, acc, nbuf, err, dmin, ndeg, move)
            + (err_i, dmin_i, ndeg_i, bad_i)
        )
        for k in range(k_start, k_stop):
            if know is not None and know[2] > 0:
                slot = k % (know[2] + 1)
                for c in range(dim):
                    for j in range(n):
                        for ln in range(B):
                            hist[slot, c, j, _lane(t0, ln)] = X[c][j, _lane(t0, ln)]
            # every robot's move (with the coincident-robot rule), written out here: a function
            # of its own between run_lanes and _lanes_robot cost its own LLVM pass over both
            for i in range(n):
                _lanes_robot(k, i, t0, t1, *robot_args, None)
                if newton is not None:
                    again = False
                    for ln in range(t1 - t0):
                        again |= dmin_i[i, ln] < coincide_tol  # no short circuit: vectorizes
                    if again:
                        _lanes_robot(k, i, t0, t1, *robot_args, True)
            if dbl is not None:
                _lanes_true(t0, t1, P, dist, cs, adj, terr, tdmin)
            elif know is not None or radius2 is not None:
                _lanes_true(t0, t1, X, dist, cs, adj, terr, tdmin)
            else:
                for ln in range(B):
                    terr[ln] = 0.0
                    tdmin[ln] = np.inf
                for i in range(n):
                    for ln in range(B):
                        terr[ln] = max(terr[ln], err_i[i, ln])
                        tdmin[ln] = min(tdmin[ln], dmin_i[i, ln])
            for ln in range(B):
                max_error[_lane(t0, ln), k] = terr[ln]
                mind[ln] = min(mind[ln], tdmin[ln])
            if k == n_steps:
                continue
            # every loop below runs over the lanes, so that it vectorizes too
            for ln in range(B):
                frozen[ln] = False
            for i in range(n):
                for ln in range(B):
                    frozen[ln] = frozen[ln] | bad_i[i, ln]
                    ndtot[ln] += ndeg_i[i, ln]
            for ln in range(B):
                fail[ln] = fail[ln] | frozen[ln]
            halve = rule == 1
            if async_p is not None:
                athr = u24_threshold(async_p)
            for i in range(n):
                for ln in range(B):
                    active = True
                    if async_p is not None:  # robots that do not update hold still and keep lambda
                        active = lane_u24(keys[_lane(t0, ln)], k, i, 0, STREAM_SCHEDULE) < athr
                    go = active & (not frozen[ln])
                    t = _lane(t0, ln)
                    if uni is not None:
                        mx = move[0, i, ln] if go else 0.0
                        my = move[1, i, ln] if go else 0.0
                        px, py, th, ds, sat, lg = _unicycle_robot(
                            X[0][i, t], X[1][i, t], head[i, t], mx, my, uni
                        )
                        X[0][i, t] = px
                        X[1][i, t] = py
                        head[i, t] = th
                        path[i, ln] += ds
                        nsat[ln] += sat
                        lagm[ln] = max(lagm[ln], lg)
                    elif dbl is not None:
                        dt, kp, kd, amax = dbl
                        u2 = 0.0
                        for c in range(dim):
                            mv = move[c, i, ln] if go else 0.0
                            uc = kd * (mv / dt - V[c][i, t]) + kp * (X[c][i, t] - P[c][i, t])
                            ubuf[c] = uc
                            u2 += uc * uc
                            X[c][i, t] += mv
                        f = 1.0
                        if u2 > amax * amax:
                            f = amax / np.sqrt(u2)
                            nsat[ln] += 1
                        step2 = 0.0
                        lag2 = 0.0
                        for c in range(dim):
                            uc = ubuf[c] * f
                            dp = V[c][i, t] * dt + 0.5 * uc * dt * dt
                            P[c][i, t] += dp
                            V[c][i, t] += uc * dt
                            step2 += dp * dp
                            e = P[c][i, t] - X[c][i, t]
                            lag2 += e * e
                        path[i, ln] += np.sqrt(step2)
                        lagm[ln] = max(lagm[ln], np.sqrt(lag2))
                    else:
                        # coordinates 0 and 1 spelled out, as in _lanes_robot: a loop over
                        # the tuple X here kept this loop from vectorizing
                        m0 = move[0, i, ln] if go else 0.0
                        m1 = move[1, i, ln] if go else 0.0
                        X[0][i, t] += m0
                        X[1][i, t] += m1
                        step2 = 0.0
                        step2 += m0 * m0
                        step2 += m1 * m1
                        for c in range(2, dim):
                            mv = move[c, i, ln] if go else 0.0
                            step2 += mv * mv
                            X[c][i, t] += mv
                        path[i, ln] += np.sqrt(step2)
                    lm = lam[i, _lane(t0, ln)]
                    lam[i, _lane(t0, ln)] = 0.5 * lm if (halve & active & (err_i[i, ln] < 2.0 * lm)) else lm
            rec = rec_index[k + 1]
            tail_slot = k + 1 - tail_start if has_tail else -1
            if rec >= 0 or tail_slot >= 0:
                for ln in range(B):
                    t = _lane(t0, ln)
                    for i in range(n):
                        if rec >= 0:
                            sizes[t, rec, i] = lam[i, t]
                            for c in range(fdim):
                                positions[t, rec, i, c] = _lanes_body(X, P, head, uni, dbl, c, i, t)
                            if uni is not None:
                                rec_head[t, rec, i] = head[i, t]
                            if dbl is not None:
                                for c in range(fdim):
                                    rec_vel[t, rec, i, c] = V[c][i, t]
                        if tail_slot >= 0:
                            for c in range(fdim):
                                tail_positions[t, tail_slot, i, c] = _lanes_body(
                                    X, P, head, uni, dbl, c, i, t
                                )
        for ln in range(B):
            t = _lane(t0, ln)
            if uni is not None or dbl is not None:
                n_sat[t] = nsat[ln]
                lag[t] = lagm[ln]
            min_distance[t] = mind[ln]
            n_degenerate[t] += ndtot[ln]
            failed[t] = failed[t] or fail[ln]
            for i in range(n):
                path_length[t, i] = path[i, ln]


@njit(**JIT)
def edge_template_distances(cs, rows, cols, out):
    """``out[e] = ||c_rows[e] - c_cols[e]||`` for the template tuple ``cs`` (:func:`_template_distance`)."""
    for e in range(len(rows)):
        out[e] = _template_distance(cs, rows[e], cols[e])
