"""The exact finishing solver of the barrier QP and the minimal relaxation of infeasible rows.

Hildreth's method (:mod:`newtonform.safety.qp`) is fast but only converges
linearly; on near-degenerate problems it can reach its sweep cap. The QP it solves is a
*least-distance* problem: with ``x = u - u_nom`` (flattened, ``n_robots * dim``),
``A`` the rows and ``b`` their right sides::

    minimize ||x||^2   subject to   G x >= h,   G = -A,   h = A u_nom - b.

Lawson and Hanson (*Solving Least Squares Problems*, 1974, chapter 23) reduce it to a
non-negative least-squares problem over one variable per row: with
``E = [G^T; h^T]`` (``(n_var + 1, m)``) and ``f = e_{n_var + 1}``, let ``w >= 0``
minimize ``||E w - f||`` and ``r = E w - f``. Then ``||r||^2 = -r_last`` and

* ``r = 0``: no ``x`` satisfies the rows (``w`` is a Farkas certificate:
  ``G^T w = 0``, ``h^T w = 1``): the QP is infeasible;
* otherwise ``x = -r[:n_var] / r_last`` is the unique minimizer.

The NNLS is solved by Lawson and Hanson's active-set algorithm, which terminates in
finitely many steps; every least-squares sub-problem is a LAPACK ``gelsd`` solve
(``numpy.linalg.lstsq``). This is slower per problem than Hildreth's sweeps, so it
only runs when they stop without converging or report infeasibility (a Farkas
certificate from Hildreth is confirmed here before the trial is called infeasible).

Relaxation (``relax=True``). When the rows are truly infeasible (robots already
overlap, or sit so deep in an obstacle or beyond a wall that the speed limit cannot
separate them at the rate the class-K function asks for), the barrier rows with a
negative right side (the violated ones, ``h < 0``) are scaled by a common factor
``theta``, ``b_k <- theta b_k``, and ``theta`` is the largest value in ``[0, 1]`` for
which the QP is feasible (bisection on the exact feasibility test above, to
``THETA_TOL``). ``theta = 0`` is always feasible (``u = 0`` meets every row then),
so a relaxed trial still moves: the violated pairs separate as fast as the speed rows
allow, and no other row (pairs and walls with ``h >= 0``, speed rows) is changed.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["THETA_TOL", "exact_solve", "ldp"]

JIT = dict(cache=True, nogil=True, error_model="numpy")

#: Bisection tolerance on the relaxation factor ``theta`` (absolute, ``theta`` in [0, 1]).
THETA_TOL = 1e-10

#: ``||r||^2`` below this (``x`` scaled to the problem's scale) means infeasible.
_INFEASIBLE_R2 = 1e-13


@njit(**JIT)
def _least_squares(a, f):
    """``argmin ||a z - f||``: Householder QR in plain loops (no threaded BLAS for these small
    systems); SVD (LAPACK gelsd) when ``a`` is wide or ill-conditioned."""
    nr, nc = a.shape
    if 0 < nc <= nr:
        r = a.copy()
        y = f.copy()
        big = 0.0
        small = np.inf
        for c in range(nc):
            norm = 0.0
            for k in range(c, nr):
                norm += r[k, c] * r[k, c]
            norm = np.sqrt(norm)
            if norm == 0.0:
                small = 0.0
                break
            alpha = -norm if r[c, c] >= 0.0 else norm
            r[c, c] -= alpha  # v = x - alpha e1 stored in column c from row c
            vnorm2 = 0.0
            for k in range(c, nr):
                vnorm2 += r[k, c] * r[k, c]
            for j in range(c + 1, nc):
                dot = 0.0
                for k in range(c, nr):
                    dot += r[k, c] * r[k, j]
                fac = 2.0 * dot / vnorm2
                for k in range(c, nr):
                    r[k, j] -= fac * r[k, c]
            dot = 0.0
            for k in range(c, nr):
                dot += r[k, c] * y[k]
            fac = 2.0 * dot / vnorm2
            for k in range(c, nr):
                y[k] -= fac * r[k, c]
            r[c, c] = alpha
            big = max(big, abs(alpha))
            small = min(small, abs(alpha))
        if small > 1e-6 * big:
            z = np.empty(nc)
            for c in range(nc - 1, -1, -1):
                v = y[c]
                for k in range(c + 1, nc):
                    v -= r[c, k] * z[k]
                z[c] = v / r[c, c]
            return z
    return np.linalg.lstsq(a, f, -1.0)[0]


@njit(**JIT)
def _nnls(E, f, w):
    """Lawson-Hanson NNLS: ``w >= 0`` minimizing ``||E w - f||``; returns the residual ``E w - f``."""
    nr, m = E.shape
    passive = np.zeros(m, dtype=np.bool_)
    blocked = np.zeros(m, dtype=np.bool_)  # entered and left at once: skipped until w changes
    for k in range(m):
        w[k] = 0.0
    enorm = 0.0
    for k in range(m):
        s = 0.0
        for a in range(nr):
            s += E[a, k] * E[a, k]
        enorm = max(enorm, np.sqrt(s))
    fnorm = 0.0
    for a in range(nr):
        fnorm = max(fnorm, abs(f[a]))
    tol = 1e-14 * max(m, nr) * max(enorm, 1.0) * max(fnorm, 1.0)
    resid = f.copy()  # f - E w
    z = np.zeros(m)
    idx = np.empty(m, dtype=np.int64)
    outer = 0
    max_outer = 3 * m + 10
    while outer < max_outer:
        outer += 1
        best = tol
        t = -1
        for k in range(m):
            if passive[k] or blocked[k]:
                continue
            g = 0.0
            for a in range(nr):
                g += E[a, k] * resid[a]
            if g > best:
                best = g
                t = k
        if t < 0:
            break
        passive[t] = True
        inner = 0
        while True:
            inner += 1
            npass = 0
            for k in range(m):
                if passive[k]:
                    idx[npass] = k
                    npass += 1
            sub = np.empty((nr, npass))
            for c in range(npass):
                for a in range(nr):
                    sub[a, c] = E[a, idx[c]]
            sol = _least_squares(sub, f)
            for k in range(m):
                z[k] = 0.0
            ok = True
            for c in range(npass):
                z[idx[c]] = sol[c]
                if sol[c] <= 0.0:
                    ok = False
            if inner == 1 and z[t] <= 0.0:
                passive[t] = False  # the chosen row does not enter (rounding): try the others
                blocked[t] = True
                break
            if ok or inner > 3 * m + 10:
                for k in range(m):
                    w[k] = z[k] if passive[k] else 0.0
                    blocked[k] = False
                break
            alpha = np.inf
            kmin = -1
            for c in range(npass):
                k = idx[c]
                if z[k] <= 0.0:
                    den = w[k] - z[k]
                    a_k = w[k] / den if den > 0.0 else 0.0
                    if a_k < alpha:
                        alpha = a_k
                        kmin = k
            for c in range(npass):
                k = idx[c]
                w[k] += alpha * (z[k] - w[k])
            w[kmin] = 0.0
            passive[kmin] = False
            for c in range(npass):
                k = idx[c]
                if passive[k] and w[k] <= 0.0:
                    w[k] = 0.0
                    passive[k] = False
        for a in range(nr):
            s = f[a]
            for k in range(m):
                if w[k] != 0.0:
                    s -= E[a, k] * w[k]
            resid[a] = s
    for a in range(nr):
        resid[a] = -resid[a]
    return resid


@njit(**JIT)
def ldp(m, ri, rj, coef, b, u0, scale, x):
    """Least distance: ``x`` (n, dim) minimizing ``||x||`` s.t. ``a_k^T (u0 + x) <= b_k`` for ``m`` rows.

    Rows in the sparse form of :mod:`newtonform.safety.qp`: robot ``ri[k]`` with
    ``coef[k]``, minus robot ``rj[k]`` with the same coefficients when ``rj[k] >= 0``.
    ``scale`` > 0 is the problem's length scale (the rows are solved in units of it).
    Returns True when feasible (``x`` is the step to the minimizer), False when infeasible.
    """
    n, dim = u0.shape
    slot = np.full(n, -1, dtype=np.int64)
    nr = 0
    for k in range(m):
        for i in (ri[k], rj[k]):
            if i >= 0 and slot[i] < 0:
                slot[i] = nr
                nr += 1
    nv = nr * dim
    E = np.zeros((nv + 1, m))
    for k in range(m):
        i = ri[k]
        j = rj[k]
        ax = 0.0
        for c in range(dim):
            E[slot[i] * dim + c, k] = -coef[k, c]
            ax += coef[k, c] * u0[i, c]
        if j >= 0:
            for c in range(dim):
                E[slot[j] * dim + c, k] += coef[k, c]
                ax -= coef[k, c] * u0[j, c]
        E[nv, k] = (ax - b[k]) / scale
    f = np.zeros(nv + 1)
    f[nv] = 1.0
    w = np.empty(m)
    r = _nnls(E, f, w)
    r2 = 0.0
    for a in range(nv + 1):
        r2 += r[a] * r[a]
    last = r[nv]
    if r2 <= _INFEASIBLE_R2 or last >= 0.0:
        return False
    xs = np.empty(nv)
    for a in range(nv):
        xs[a] = -r[a] / last
    _polish(E, w, xs)
    for i in range(n):
        for c in range(dim):
            x[i, c] = 0.0 if slot[i] < 0 else xs[slot[i] * dim + c] * scale
    return True


@njit(**JIT)
def _worst_row(E, xs):
    nv = xs.shape[0]
    worst = 0.0
    for k in range(E.shape[1]):
        s = -E[nv, k]
        for a in range(nv):
            s += E[a, k] * xs[a]
        worst = max(worst, -s)  # rows are G x >= h: E[:nv]^T x - h >= 0
    return worst


@njit(**JIT)
def _polish(E, w, xs):
    """Replace ``xs`` by the least-norm solution of the rows with ``w > 0`` held as equalities.

    That is the exact minimizer when the NNLS found the right active rows; it is kept
    only if it violates no row more than ``xs`` does (the LDP's ``x = -r / r_last`` loses
    digits when ``||x||`` is large).
    """
    nv = xs.shape[0]
    na = 0
    for k in range(w.shape[0]):
        if w[k] > 0.0:
            na += 1
    if na == 0:
        return
    G = np.empty((na, nv))
    h = np.empty(na)
    c = 0
    for k in range(w.shape[0]):
        if w[k] > 0.0:
            for a in range(nv):
                G[c, a] = E[a, k]
            h[c] = E[nv, k]
            c += 1
    y = np.linalg.lstsq(G, h, -1.0)[0]
    if _worst_row(E, y) <= max(_worst_row(E, xs), 1e-15):
        for a in range(nv):
            xs[a] = y[a]


@njit(**JIT)
def _is_barrier(rj_k):
    return rj_k >= -1


@njit(**JIT)
def exact_solve(m, ri, rj, coef, b, u0, scale, relax, out_u):
    """Exact minimizer of ``||u - u0||^2`` over the ``m`` rows, relaxing them if asked and needed.

    Only the robots that appear in the rows get ``out_u`` written (the decentralized
    filter solves one robot at a time in the same array).
    Returns ``(feasible, theta)``: ``feasible`` False only when the rows are infeasible
    and ``relax`` is False (``out_u`` untouched then); ``theta`` 1.0 when no relaxation
    was needed, else the factor applied to the negative right sides of the barrier rows
    (module docstring). ``b`` is restored on return.
    """
    n, dim = u0.shape
    x = np.zeros((n, dim))
    rows_of = np.zeros(n, dtype=np.bool_)  # only the robots in the rows are written
    for k in range(m):
        rows_of[ri[k]] = True
        if rj[k] >= 0:
            rows_of[rj[k]] = True
    if ldp(m, ri, rj, coef, b, u0, scale, x):
        for i in range(n):
            if rows_of[i]:
                for c in range(dim):
                    out_u[i, c] = u0[i, c] + x[i, c]
        return True, 1.0
    if not relax:
        return False, 0.0
    b0 = b[:m].copy()
    lo = 0.0
    hi = 1.0
    while hi - lo > THETA_TOL:
        mid = 0.5 * (lo + hi)
        for k in range(m):
            if _is_barrier(rj[k]) and b0[k] < 0.0:
                b[k] = mid * b0[k]
        if ldp(m, ri, rj, coef, b, u0, scale, x):
            lo = mid
        else:
            hi = mid
    for k in range(m):
        if _is_barrier(rj[k]) and b0[k] < 0.0:
            b[k] = lo * b0[k]
    if not ldp(m, ri, rj, coef, b, u0, scale, x):
        # lo = 0 and the rounding of the test: u = 0 meets every row at theta = 0.
        for i in range(n):
            for c in range(dim):
                x[i, c] = -u0[i, c]
        lo = 0.0
    for k in range(m):
        b[k] = b0[k]
    for i in range(n):
        if rows_of[i]:
            for c in range(dim):
                out_u[i, c] = u0[i, c] + x[i, c]
    return True, lo
