"""Aligning the template with a configuration: Procrustes residuals and the physical limit.

Two alignments of the template ``c`` (``(n_robots, dim)``) with positions ``x``:

* **Least squares** (orthogonal Procrustes): the rigid motion ``(R, t)`` minimising
  ``sum_i ||x_i - R c_i - t||^2``; :func:`procrustes_residual` is the RMS residual
  ``sqrt(mean_i ||x_i - R c_i - t||^2)`` over rotations only (``reflection=False``,
  ``R`` in SO(dim)) or over rotations and reflections (``R`` in O(dim)). A formation
  is :func:`mirrored` when the reflection fits it better: it formed (or is closer to)
  the mirror image of the template with the robots' labels.
* **Minimax** (:func:`minimax_placement`): the placement minimising the largest
  distance ``max_i ||x_i - R c_i - t||`` any robot must travel, over rotations,
  reflections and translations. Divided by ``lambda`` it is the start's
  :func:`physical_limit`: a law that moves each robot at most ``lambda`` per step
  cannot place the robots exactly on a placement of the shape in fewer steps, and
  straight full-speed moves to the minimax placement do it in ``ceil`` of it.

For a fixed ``R`` the best ``t`` is the centre of the minimum enclosing circle (ball)
of the offsets ``x_i - R c_i`` and the value is its radius (compiled,
:mod:`newtonform._enclosing`); what remains is a search over ``R``:

* **2-D: certified branch and bound over the angle**, both reflections. With the
  template centred on its own enclosing-circle centre (radius ``rho``), the radius
  ``f(theta)`` is ``rho``-Lipschitz in the angle (a rotation by ``delta`` moves template
  point ``i`` by at most ``||c_i|| |delta|``, and the enclosing radius moves by at most
  the largest point move). It is also ``rho_x``-Lipschitz, ``rho_x`` the enclosing radius
  of the start: ``f(theta)`` is the enclosing radius of ``R(theta)^T x_i - c_i`` too (rotate
  the whole picture by ``R^T``), and rotating the start about its own enclosing centre
  moves point ``i`` by at most ``rho_x |delta|`` (the translation is free). The search
  uses ``L = min(rho, rho_x)``: a large formation started in a small box (N = 20,000 in
  ``[0, 10]^2``) needs as many cells as a small one, not a number growing with N, and
  each cell costs one enclosing circle (expected O(N)). A cell of half-width ``h`` about
  ``theta_k`` has ``f >= f(theta_k) - L h``; cells that cannot beat the best value by more than ``tol`` are
  dropped, the others split in three. The returned radius is attained by the returned
  placement and exceeds the true minimum by at most ``tol`` (default
  :data:`LIMIT_TOL` = 1e-6 length units).
* **3-D: multi-start local search over O(3)** (not certified): 400 seeded random
  rotations of each determinant, the 6 best refined by a pattern search on the
  rotation vector (14 directions, step 0.15 rad halved on failure, 60 rounds). The value
  is attained (an upper bound on the minimum); ``docs/safety.md`` gives its measured
  gap to a ten times larger search.
* **1-D**: the two placements ``R = +-1``.
"""

from __future__ import annotations

import numpy as np

from .exceptions import InputError

__all__ = [
    "LIMIT_TOL",
    "MIRROR_TOL",
    "procrustes_residual",
    "mirrored",
    "minimax_placement",
    "physical_limit",
]

#: Certified accuracy (length units) of the 2-D minimax radius of :func:`minimax_placement`.
LIMIT_TOL = 1e-6

#: :func:`mirrored` when the rotations-only residual exceeds the reflected one by more than this.
MIRROR_TOL = 1e-6

_N0 = 48  # initial cells per reflection of the 2-D branch and bound
_SEARCH_3D = dict(n_samples=400, n_keep=6, n_iter=60, step0=0.15)


def _check(positions, template, where: str) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(positions, dtype=float)
    c = np.asarray(template, dtype=float)
    if c.ndim != 2 or c.shape[0] < 1:
        raise InputError(
            f"The 'template' parameter of {where} must have shape (n_robots, dim). Got {c.shape}."
        )
    if x.ndim < 2 or x.shape[-2:] != c.shape:
        raise InputError(
            f"The 'positions' parameter of {where} must have shape (..., {c.shape[0]}, {c.shape[1]}) "
            f"to match the template. Got {x.shape} instead."
        )
    if not (np.isfinite(x).all() and np.isfinite(c).all()):
        raise InputError(f"{where} needs finite positions and template; got NaN or inf")
    return x, c


# -- least squares ---------------------------------------------------------------------
def _procrustes_fit(x: np.ndarray, c: np.ndarray, reflection: bool):
    """Best ``R`` with ``x - mean ~ (c - mean) @ R`` and the centred arrays."""
    p = x - x.mean(axis=-2, keepdims=True)
    cc = c - c.mean(axis=0)
    u, _, vt = np.linalg.svd(np.swapaxes(cc, -1, -2) @ p)
    if not reflection:
        sign = np.sign(np.linalg.det(u @ vt))
        sign = np.where(sign == 0, 1.0, sign)
        u = u.copy()
        u[..., :, -1] *= sign[..., None]
    return u @ vt, p, cc


def procrustes_residual(positions, template, *, reflection: bool = True) -> np.ndarray:
    """RMS distance of each robot to its template point after the best rigid motion.

    ``sqrt(min_{R, t} mean_i ||x_i - R c_i - t||^2)`` (orthogonal Procrustes, no
    scaling), ``R`` over rotations and reflections (``reflection=True``, the same value
    as :func:`newtonform.metrics.shape_error`) or over rotations only.

    Parameters
    ----------
    positions : array_like, shape (..., n_robots, dim)
    template : array_like, shape (n_robots, dim)
    reflection : bool, default True

    Returns
    -------
    ndarray, shape (...)
    """
    x, c = _check(positions, template, "procrustes_residual")
    r, p, cc = _procrustes_fit(x, c, bool(reflection))
    resid = cc @ r - p
    return np.sqrt((resid**2).sum(axis=-1).mean(axis=-1))


def mirrored(positions, template, *, tol: float = MIRROR_TOL) -> np.ndarray:
    """Whether each configuration is closer to the template's mirror image than to the template.

    True when ``procrustes_residual(..., reflection=False)`` exceeds
    ``procrustes_residual(..., reflection=True)`` by more than ``tol``: the best fit
    needs a reflection. A formation that formed mirrored has every controlled distance
    right and still the wrong handedness.

    Parameters
    ----------
    positions : array_like, shape (..., n_robots, dim)
    template : array_like, shape (n_robots, dim)
    tol : float, default :data:`MIRROR_TOL`

    Returns
    -------
    ndarray of bool, shape (...)
    """
    x, c = _check(positions, template, "mirrored")
    return procrustes_residual(x, c, reflection=False) - procrustes_residual(x, c) > float(tol)


# -- minimax ---------------------------------------------------------------------------
def _writable(a, dtype=np.float64) -> np.ndarray:
    """``a`` as a writable C array (a copy if it is read-only: one compiled signature)."""
    a = np.ascontiguousarray(a, dtype=dtype)
    return a if a.flags.writeable else a.copy()


def _radii(x, c, trial, rot):
    """Enclosing radius and centre of ``x[trial] - rot @ c``: ``(K,)``, ``(K, dim)``."""
    from ._enclosing import placed_radii

    k = trial.shape[0]
    radius = np.empty(k)
    centre = np.zeros((k, c.shape[1]))
    order = np.random.default_rng(0).permutation(c.shape[0])
    placed_radii(
        _writable(x), _writable(c), order, _writable(trial, np.int64), _writable(rot), radius, centre
    )
    return radius, centre


def _rotations_2d(theta: np.ndarray, refl: np.ndarray) -> np.ndarray:
    """``rot(theta) @ diag(1, -1 if refl else 1)``, shape ``(K, 2, 2)``."""
    co, si = np.cos(theta), np.sin(theta)
    sg = np.where(refl, -1.0, 1.0)
    return np.stack([np.stack([co, -si * sg], -1), np.stack([si, co * sg], -1)], -2)


def _bnb_2d(x: np.ndarray, c: np.ndarray, rho: float, tol: float) -> np.ndarray:
    """Certified minimax rotation of every trial: ``(n_trials, 2, 2)`` (compiled, trial by trial).

    The Lipschitz constant of trial ``t`` is ``min(rho, rho_x[t])``, ``rho_x[t]`` the
    enclosing radius of the start ``x[t]`` (module docstring): at large N with a small
    start box it keeps the number of cells independent of N.
    """
    from ._enclosing import minimax_angles_2d

    n_trials = x.shape[0]
    order = np.random.default_rng(0).permutation(c.shape[0])
    eye = np.broadcast_to(np.eye(2), (n_trials, 2, 2))
    rho_x = _radii(x, c * 0.0, np.arange(n_trials), eye)[0]
    lip = np.minimum(float(rho), rho_x)
    arg_t = np.zeros(n_trials)
    arg_s = np.ones(n_trials)
    minimax_angles_2d(_writable(x), _writable(c), order, lip, float(tol), _N0, arg_t, arg_s)
    return _rotations_2d(arg_t, arg_s < 0)


def _rotvec_to_matrix(v: np.ndarray) -> np.ndarray:
    th = np.sqrt((v * v).sum(-1))
    k = v / np.where(th > 0, th, 1.0)[..., None]
    kx = np.zeros(v.shape[:-1] + (3, 3))
    kx[..., 0, 1], kx[..., 0, 2], kx[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    kx = kx - np.swapaxes(kx, -1, -2)
    s, co = np.sin(th)[..., None, None], np.cos(th)[..., None, None]
    return np.eye(3) + s * kx + (1 - co) * (kx @ kx)


def _random_rotations(rng, shape) -> np.ndarray:
    q = rng.normal(size=shape + (4,))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    w, a, b, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (b * b + z * z), 2 * (a * b - z * w), 2 * (a * z + b * w)], -1),
            np.stack([2 * (a * b + z * w), 1 - 2 * (a * a + z * z), 2 * (b * z - a * w)], -1),
            np.stack([2 * (a * z - b * w), 2 * (b * z + a * w), 1 - 2 * (a * a + b * b)], -1),
        ],
        -2,
    )


def _search_3d(x, c, *, n_samples: int, n_keep: int, n_iter: int, step0: float, seed: int = 0):
    """Multi-start pattern search over O(3): the best rotation found per trial, ``(n_trials, 3, 3)``."""
    n_trials = x.shape[0]
    rng = np.random.default_rng(seed)
    rots = _random_rotations(rng, (n_samples,))
    rots = np.concatenate([rots, rots @ np.diag([1.0, 1.0, -1.0])])  # both determinants
    k_all = rots.shape[0]
    trial = np.repeat(np.arange(n_trials), k_all)
    f = _radii(x, c, trial, np.tile(rots, (n_trials, 1, 1)))[0].reshape(n_trials, k_all)
    keep = np.argsort(f, axis=1)[:, :n_keep]
    r = rots[keep]  # (T, K, 3, 3)
    fb = np.take_along_axis(f, keep, 1)
    dirs = np.concatenate([np.eye(3), -np.eye(3), rng.normal(size=(8, 3))])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    # the perturbations: rotation vectors step0 / 2**level along each direction
    table = _rotvec_to_matrix(float(step0) * 0.5 ** np.arange(n_iter + 1)[:, None, None] * dirs[None])
    level = np.zeros(fb.shape, dtype=np.int64)
    trial = np.repeat(np.arange(n_trials), n_keep * len(dirs))
    for _ in range(n_iter):
        cand = table[level] @ r[:, :, None]  # (T, K, D, 3, 3)
        fc = _radii(x, c, trial, cand.reshape(-1, 3, 3))[0].reshape(cand.shape[:3])
        j = fc.argmin(-1)
        fj = np.take_along_axis(fc, j[..., None], -1)[..., 0]
        better = fj < fb
        pick = np.take_along_axis(cand, j[..., None, None, None], 2)[:, :, 0]
        r = np.where(better[..., None, None], pick, r)
        fb = np.where(better, fj, fb)
        level = np.where(better, level, level + 1)
    return r[np.arange(n_trials), fb.argmin(1)]


def minimax_placement(positions, template, *, tol: float = LIMIT_TOL):
    """The placement of the template that minimises the largest distance any robot must travel.

    ``min over R (rotations and reflections), t of max_i ||x_i - (R c_i + t)||``; see
    the module docstring for the search (certified to ``tol`` in 2-D, a local search
    in 3-D).

    Parameters
    ----------
    positions : array_like, shape (..., n_robots, dim), dim 1, 2 or 3
    template : array_like, shape (n_robots, dim)
    tol : float, default :data:`LIMIT_TOL`
        2-D: the returned radius exceeds the true minimum by at most ``tol`` (length units).

    Returns
    -------
    radius : ndarray, shape (...)
        ``max_i ||x_i - R c_i - t||`` of the returned placement.
    rotation : ndarray, shape (..., dim, dim)
        Orthogonal (determinant +1 or -1).
    translation : ndarray, shape (..., dim)
        The placed template is ``template @ rotation.T + translation``.
    """
    x, c0 = _check(positions, template, "minimax_placement")
    if not (isinstance(tol, int | float) and not isinstance(tol, bool) and tol > 0):
        raise InputError(
            f"The 'tol' parameter of minimax_placement must be a float > 0. Got {tol!r} instead."
        )
    n, dim = c0.shape
    lead = x.shape[:-2]
    xf = x.reshape(-1, n, dim)
    if dim == 1:
        off = xf[:, None, :, 0] - np.array([1.0, -1.0])[None, :, None] * c0[None, None, :, 0]
        rad = (off.max(-1) - off.min(-1)) / 2.0
        s = np.where(rad[:, 0] <= rad[:, 1], 1.0, -1.0)
        off = xf[..., 0] - s[:, None] * c0[None, :, 0]
        rot = s[:, None, None]
        radius, centre = (off.max(-1) - off.min(-1)) / 2.0, ((off.max(-1) + off.min(-1)) / 2.0)[:, None]
    elif dim in (2, 3):
        # the template centred on its own enclosing centre: the Lipschitz constant is its radius
        rho, ctr = _radii(c0[None], c0 * 0.0, np.zeros(1, dtype=np.int64), np.eye(dim)[None])
        c = c0 - ctr[0]
        rot = _bnb_2d(xf, c, float(rho[0]), float(tol)) if dim == 2 else _search_3d(xf, c, **_SEARCH_3D)
        radius, centre = _radii(xf, c0, np.arange(len(xf)), rot)
    else:
        raise InputError(f"minimax_placement supports 1-D, 2-D and 3-D formations; got {dim}-D")
    return radius.reshape(lead), rot.reshape(*lead, dim, dim), centre.reshape(*lead, dim)


def physical_limit(initial_positions, template, step_size=0.01, *, tol: float = LIMIT_TOL) -> np.ndarray:
    """The fewest steps in which robots moving at most ``step_size`` per step can form the shape.

    ``L = min over placements (R, t) of max_i ||x_i - (R c_i + t)|| / step_size``, the
    placements being every rotation, reflection and translation of the template
    (:func:`minimax_placement`). 0 for a start that already is the shape (anywhere, in
    any orientation).

    Parameters
    ----------
    initial_positions : array_like, shape (..., n_robots, dim), dim 1, 2 or 3
    template : array_like, shape (n_robots, dim)
    step_size : float or array_like broadcastable to shape (...)
        ``lambda > 0``, length per step.
    tol : float, default :data:`LIMIT_TOL`
        Accuracy of the 2-D minimax radius in length units (``tol / step_size`` steps).

    Returns
    -------
    ndarray, shape (...)
        In steps (not rounded).

    Examples
    --------
    >>> import numpy as np
    >>> from newtonform.alignment import physical_limit
    >>> square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    >>> float(physical_limit(2.0 * square, square, 0.01).round(6))  # scaled about the centre by 2
    70.710678
    """
    lam = np.asarray(step_size, dtype=float)
    if not (np.isfinite(lam).all() and (lam > 0).all()):
        raise InputError(
            f"The 'step_size' parameter of physical_limit must be > 0 and finite. Got {step_size!r}."
        )
    radius = minimax_placement(initial_positions, template, tol=tol)[0]
    return radius / lam
