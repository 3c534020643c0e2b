"""The physical limit of a start: the fewest steps any law capped at ``lambda`` can need.

    L(X0) = min over placements (R, t), R orthogonal (rotations and reflections),
            of max_i ||x_i - (R c_i + t)||, divided by lambda.

Every robot moves at most ``lambda`` per step, so no law reaches the shape exactly in
fewer than ``ceil(L)`` steps; straight full-speed moves to a minimax placement reach it
in exactly ``ceil(L)`` steps (the bound is attained).

For a fixed ``R`` the best ``t`` is the centre of the minimum enclosing circle (ball) of
the offsets ``o_i = x_i - R c_i`` and the value is its radius. What is left is a search
over ``R``.

2-D: certified branch and bound over the angle, both reflections. ``f(theta)`` = MEC
radius of the offsets is Lipschitz in theta with constant ``rho = max_i ||c_i||`` (the
template centred on its own MEC centre): the MEC radius is 1-Lipschitz under moving the
points, and rotating by ``dtheta`` moves point i by ``2 ||c_i|| sin(dtheta/2) <=
rho |dtheta|``. A cell of half-width ``h`` around ``theta_k`` therefore has
``f >= f(theta_k) - rho h``; cells whose bound cannot beat the incumbent by more than
``tol`` are dropped, the others split in three, until none is left. The returned radius
``r`` is attained (``r >= r*``) and ``r - r* <= tol`` (default tol = 1e-6 length units,
i.e. 1e-4 steps at lambda = 0.01).

3-D: multi-start local optimisation over O(3): a random sample of rotations (both
determinants), the best few refined by a shrinking pattern search on the rotation
vector. Not certified; the accuracy is checked against a much larger search in
``harness.py limit-check``.

MEC / MEB radii are exact: the centre of the minimum enclosing circle (ball) is the
midpoint of two points, the circumcentre of three or (3-D) of four points, so the radius
is ``min over those candidate centres of max_i ||p_i - centre||`` (a candidate's value is
never below the true radius, and the true centre is a candidate). This enumeration is
used up to ``ENUM_MAX`` points; above it a compiled incremental (Welzl-type) algorithm
does 2-D.
"""

from __future__ import annotations

import itertools

import numpy as np

__all__ = ["physical_limit", "minimax_placement", "mec_radius", "meb_radius", "rotations_2d"]

ENUM_MAX = 9
_CHUNK = 1 << 21  # candidate-centre evaluations (sets x candidates x points) per chunk


# ----------------------------------------------------------------------------------------
# minimum enclosing circle / ball
# ----------------------------------------------------------------------------------------
def _candidate_centres(p: np.ndarray) -> np.ndarray:
    """All candidate MEC/MEB centres of point sets ``p (M, n, d)`` -> ``(M, K, d)``."""
    m, n, d = p.shape
    cands = []
    pairs = np.array(list(itertools.combinations(range(n), 2)))
    cands.append(0.5 * (p[:, pairs[:, 0]] + p[:, pairs[:, 1]]))
    if n >= 3:
        tri = np.array(list(itertools.combinations(range(n), 3)))
        a, b, c = p[:, tri[:, 0]], p[:, tri[:, 1]], p[:, tri[:, 2]]
        u, v = b - a, c - a
        if d == 2:
            den = 2.0 * (u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])
            uu, vv = (u * u).sum(-1), (v * v).sum(-1)
            ok = np.abs(den) > 1e-14
            den = np.where(ok, den, 1.0)
            cx = (v[..., 1] * uu - u[..., 1] * vv) / den
            cy = (u[..., 0] * vv - v[..., 0] * uu) / den
            cc = a + np.stack([cx, cy], -1)
        else:
            w = np.cross(u, v)
            ww = (w * w).sum(-1)
            ok = ww > 1e-28
            ww = np.where(ok, ww, 1.0)
            uu, vv = (u * u).sum(-1), (v * v).sum(-1)
            cc = a + (np.cross(w, u) * vv[..., None] + np.cross(v, w) * uu[..., None]) / (2 * ww[..., None])
        cands.append(np.where(ok[..., None], cc, a))
        if d == 3 and n >= 4:
            quad = np.array(list(itertools.combinations(range(n), 4)))
            a = p[:, quad[:, 0]]
            m3 = np.stack([p[:, quad[:, k]] - a for k in (1, 2, 3)], -2)  # (M, Q, 3, 3)
            rhs = 0.5 * (m3 * m3).sum(-1)
            det = np.linalg.det(m3)
            ok = np.abs(det) > 1e-12
            m3 = np.where(ok[..., None, None], m3, np.eye(3))
            sol = np.linalg.solve(m3, rhs[..., None])[..., 0]
            cands.append(np.where(ok[..., None], a + sol, a))
    return np.concatenate(cands, axis=1)


def _enum_radius(p: np.ndarray, want_centre: bool = False):
    m, n, d = p.shape
    if n == 1:
        return (np.zeros(m), p[:, 0]) if want_centre else np.zeros(m)
    k_est = {2: n * n * (n + 1) // 6, 3: n**4 // 8}.get(d, n**4)
    step = max(1, _CHUNK // max(1, k_est * n))
    rad = np.empty(m)
    cen = np.empty((m, d)) if want_centre else None
    for s in range(0, m, step):
        q = p[s : s + step]
        cc = _candidate_centres(q)  # (M, K, d)
        diff = q[:, None, :, :] - cc[:, :, None, :]
        r = np.sqrt((diff * diff).sum(-1)).max(-1)  # (M, K)
        kbest = r.argmin(1)
        rad[s : s + step] = r[np.arange(len(q)), kbest]
        if want_centre:
            cen[s : s + step] = cc[np.arange(len(q)), kbest]
    return (rad, cen) if want_centre else rad


_welzl = None
_welzl_parts = None


def _get_welzl():
    global _welzl
    if _welzl is None:
        import numba as nb

        @nb.njit(cache=False)
        def circ2(ax, ay, bx, by):
            return 0.5 * (ax + bx), 0.5 * (ay + by), 0.5 * np.hypot(ax - bx, ay - by)

        @nb.njit(cache=False)
        def circ3(ax, ay, bx, by, cx, cy):
            ux, uy, vx, vy = bx - ax, by - ay, cx - ax, cy - ay
            den = 2.0 * (ux * vy - uy * vx)
            if abs(den) < 1e-300:
                return 0.5 * (ax + bx), 0.5 * (ay + by), np.inf
            uu, vv = ux * ux + uy * uy, vx * vx + vy * vy
            ox = (vy * uu - uy * vv) / den
            oy = (ux * vv - vx * uu) / den
            return ax + ox, ay + oy, np.hypot(ox, oy)

        @nb.njit(cache=False)
        def run(p, out, cen):
            eps = 1e-12
            for s in range(p.shape[0]):
                x = p[s, :, 0]
                y = p[s, :, 1]
                n = x.shape[0]
                ox, oy, r = x[0], y[0], 0.0
                for i in range(1, n):
                    if np.hypot(x[i] - ox, y[i] - oy) > r * (1 + eps) + eps:
                        ox, oy, r = x[i], y[i], 0.0
                        for j in range(i):
                            if np.hypot(x[j] - ox, y[j] - oy) > r * (1 + eps) + eps:
                                ox, oy, r = circ2(x[i], y[i], x[j], y[j])
                                for k in range(j):
                                    if np.hypot(x[k] - ox, y[k] - oy) > r * (1 + eps) + eps:
                                        ox, oy, r = circ3(x[i], y[i], x[j], y[j], x[k], y[k])
                out[s] = r
                cen[s, 0] = ox
                cen[s, 1] = oy

        _welzl = run
        global _welzl_parts
        _welzl_parts = (circ2, circ3)
    return _welzl


def mec_radius(points: np.ndarray, want_centre: bool = False):
    """Radius (and centre) of the minimum enclosing circle of ``points (..., n, 2)``."""
    p = np.asarray(points, float)
    lead = p.shape[:-2]
    q = p.reshape(-1, *p.shape[-2:])
    if q.shape[1] <= ENUM_MAX:
        res = _enum_radius(q, want_centre)
    else:
        rng = np.random.default_rng(0)
        q = q[:, rng.permutation(q.shape[1])]
        out, cen = np.empty(len(q)), np.empty((len(q), 2))
        _get_welzl()(np.ascontiguousarray(q), out, cen)
        res = (out, cen) if want_centre else out
    if want_centre:
        return res[0].reshape(lead), res[1].reshape(*lead, 2)
    return res.reshape(lead)


def meb_radius(points: np.ndarray, want_centre: bool = False):
    """Radius (and centre) of the minimum enclosing ball of ``points (..., n, 3)`` (n <= ENUM_MAX)."""
    p = np.asarray(points, float)
    lead = p.shape[:-2]
    q = p.reshape(-1, *p.shape[-2:])
    if q.shape[1] > ENUM_MAX:
        raise ValueError("meb_radius enumerates candidate centres; use n <= %d" % ENUM_MAX)
    res = _enum_radius(q, want_centre)
    if want_centre:
        return res[0].reshape(lead), res[1].reshape(*lead, 3)
    return res.reshape(lead)


def _radius(points, want_centre=False):
    return (mec_radius if points.shape[-1] == 2 else meb_radius)(points, want_centre)


# ----------------------------------------------------------------------------------------
# 2-D: certified branch and bound over the angle
# ----------------------------------------------------------------------------------------
def rotations_2d(theta: np.ndarray, refl: np.ndarray) -> np.ndarray:
    """``R = rot(theta) @ diag(1, s)``, ``s = -1`` where ``refl``; shape ``(..., 2, 2)``."""
    c, s = np.cos(theta), np.sin(theta)
    sg = np.where(refl, -1.0, 1.0)
    return np.stack([np.stack([c, -s * sg], -1), np.stack([s, c * sg], -1)], -2)


def _centred(template):
    c = np.asarray(template, float)
    _, ctr = _radius(c[None], want_centre=True)
    c = c - ctr[0]
    return c, float(np.sqrt((c * c).sum(-1)).max())


_f2d_kernel = None


def _get_f2d():
    global _f2d_kernel
    if _f2d_kernel is None:
        import numba as nb

        _get_welzl()
        circ2, circ3 = _welzl_parts

        @nb.njit(cache=False)
        def run(x, c, trial, theta, refl, out):
            n = c.shape[0]
            ox_ = np.empty(n)
            oy_ = np.empty(n)
            eps = 1e-12
            for s in range(trial.shape[0]):
                t = trial[s]
                co, si = np.cos(theta[s]), np.sin(theta[s])
                sg = -1.0 if refl[s] else 1.0
                for a in range(n):
                    cx, cy = c[a, 0], sg * c[a, 1]
                    ox_[a] = x[t, a, 0] - (co * cx - si * cy)
                    oy_[a] = x[t, a, 1] - (si * cx + co * cy)
                px, py, r = ox_[0], oy_[0], 0.0
                for i in range(1, n):
                    if np.hypot(ox_[i] - px, oy_[i] - py) > r * (1 + eps) + eps:
                        px, py, r = ox_[i], oy_[i], 0.0
                        for j in range(i):
                            if np.hypot(ox_[j] - px, oy_[j] - py) > r * (1 + eps) + eps:
                                px, py, r = circ2(ox_[i], oy_[i], ox_[j], oy_[j])
                                for k in range(j):
                                    if np.hypot(ox_[k] - px, oy_[k] - py) > r * (1 + eps) + eps:
                                        px, py, r = circ3(ox_[i], oy_[i], ox_[j], oy_[j], ox_[k], oy_[k])
                out[s] = r

        _f2d_kernel = run
    return _f2d_kernel


def _f2d(x, c, trial, theta, refl, want_centre=False):
    if want_centre or c.shape[0] > 64:
        rot = rotations_2d(theta, refl)  # (K, 2, 2)
        off = x[trial] - np.einsum("kab,nb->kna", rot, c)
        return _radius(off, want_centre)
    out = np.empty(trial.shape[0])
    _get_f2d()(np.ascontiguousarray(x), np.ascontiguousarray(c), trial, theta, refl, out)
    return out


def _bnb_2d(x, c, rho, tol, n0=48):
    t_n = x.shape[0]
    trial = np.repeat(np.arange(t_n), 2 * n0)
    refl = np.tile(np.repeat([False, True], n0), t_n)
    hw = np.pi / n0
    theta = np.tile(np.tile((np.arange(n0) + 0.5) * 2 * hw, 2), t_n)
    best = np.full(t_n, np.inf)
    arg_t = np.zeros(t_n)
    arg_r = np.zeros(t_n, bool)
    n_eval = 0
    while trial.size:
        f = _f2d(x, c, trial, theta, refl)
        n_eval += f.size
        order = np.lexsort((f, trial))
        first = np.r_[True, trial[order][1:] != trial[order][:-1]]
        tt, kk = trial[order][first], order[first]
        better = f[kk] < best[tt]
        best[tt[better]] = f[kk][better]
        arg_t[tt[better]] = theta[kk][better]
        arg_r[tt[better]] = refl[kk][better]
        alive = f - rho * hw < best[trial] - tol
        trial, theta, refl = trial[alive], theta[alive], refl[alive]
        hw /= 3.0
        trial = np.repeat(trial, 3)
        refl = np.repeat(refl, 3)
        theta = (theta[:, None] + np.array([-2 * hw, 0.0, 2 * hw])[None]).ravel()
    return best, arg_t, arg_r, n_eval


# ----------------------------------------------------------------------------------------
# 3-D: multi-start pattern search over O(3)
# ----------------------------------------------------------------------------------------
def _rotvec_to_matrix(v):
    th = np.sqrt((v * v).sum(-1))[..., None, None]
    k = v / np.where(th[..., 0] > 0, th[..., 0], 1.0)
    kx = np.zeros(v.shape[:-1] + (3, 3))
    kx[..., 0, 1], kx[..., 0, 2], kx[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    kx = kx - np.swapaxes(kx, -1, -2)
    return np.eye(3) + np.sin(th) * kx + (1 - np.cos(th)) * (kx @ kx)


def _random_rotations(rng, shape):
    q = rng.normal(size=shape + (4,))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _search_3d(x, c, n_samples=400, n_keep=6, n_iter=60, step0=0.15, seed=0):
    t_n = x.shape[0]
    rng = np.random.default_rng(seed)
    flip = np.diag([1.0, 1.0, -1.0])
    rots = _random_rotations(rng, (t_n, n_samples))
    rots = np.concatenate([rots, rots @ flip], 1)  # both determinants
    off = x[:, None] - np.einsum("tkab,nb->tkna", rots, c)
    f = _radius(off)
    keep = np.argsort(f, axis=1)[:, :n_keep]
    r = np.take_along_axis(rots, keep[..., None, None], 1)  # (T, K, 3, 3)
    fb = np.take_along_axis(f, keep, 1)
    dirs = np.concatenate([np.eye(3), -np.eye(3)])
    dirs = np.concatenate([dirs, rng.normal(size=(8, 3))])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    step = np.full(fb.shape, step0)
    for _ in range(n_iter):
        pert = _rotvec_to_matrix(step[..., None, None] * dirs[None, None])  # (T,K,D,3,3)
        cand = pert @ r[:, :, None]
        offc = x[:, None, None] - np.einsum("tkdab,nb->tkdna", cand, c)
        fc = _radius(offc)
        j = fc.argmin(-1)
        fj = np.take_along_axis(fc, j[..., None], -1)[..., 0]
        imp = fj < fb
        r = np.where(imp[..., None, None], np.take_along_axis(cand, j[..., None, None, None], 2)[:, :, 0], r)
        fb = np.where(imp, fj, fb)
        step = np.where(imp, step, step * 0.5)
    k = fb.argmin(1)
    return fb[np.arange(t_n), k], r[np.arange(t_n), k]


# ----------------------------------------------------------------------------------------
# public API
# ----------------------------------------------------------------------------------------
def minimax_placement(initial_positions, template, *, tol: float = 1e-6, **kw):
    """Minimax placement: ``(radius (...), R (..., d, d), t (..., d))`` with targets ``R c_i + t``.

    ``c`` is the template as given (not centred); ``radius = max_i ||x_i - R c_i - t||``.
    """
    x = np.asarray(initial_positions, float)
    lead, (n, d) = x.shape[:-2], x.shape[-2:]
    xf = x.reshape(-1, n, d)
    c0 = np.asarray(template, float)
    c, rho = _centred(c0)
    shift = c0 - c  # the same vector for every row
    if d == 2:
        rad, th, rf, _ = _bnb_2d(xf, c, rho, tol, **kw)
        rot = rotations_2d(th, rf)
    elif d == 3:
        rad, rot = _search_3d(xf, c, **kw)
    else:
        raise ValueError("physical_limit supports 2-D and 3-D")
    off = xf - np.einsum("tab,nb->tna", rot, c)
    _, ctr = _radius(off, want_centre=True)
    t = ctr - np.einsum("tab,b->ta", rot, shift[0])
    return rad.reshape(lead), rot.reshape(*lead, d, d), t.reshape(*lead, d)


def physical_limit(initial_positions, template, step_size: float = 0.01, *, tol: float = 1e-6, **kw):
    """Physical limit (in steps) of each start: ``min_placement max_i ||x_i - target_i|| / step_size``.

    Parameters
    ----------
    initial_positions : (..., n, dim), dim 2 or 3
    template : (n, dim)
    step_size : float, lambda
    tol : float
        2-D: certified absolute accuracy of the minimax radius (length units).

    Returns
    -------
    ndarray, shape (...)
    """
    x = np.asarray(initial_positions, float)
    n, d = x.shape[-2:]
    c, rho = _centred(template)
    xf = x.reshape(-1, n, d)
    if d == 2:
        rad = _bnb_2d(xf, c, rho, tol, **kw)[0]
    elif d == 3:
        rad = _search_3d(xf, c, **kw)[0]
    else:
        raise ValueError("physical_limit supports 2-D and 3-D")
    return rad.reshape(x.shape[:-2]) / step_size
