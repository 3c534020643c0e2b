"""Batched compiled steps of the formation laws: what the controllers run.

Shapes follow the project's convention: positions ``(n_trials, n_robots, dim)``,
step sizes ``(n_trials, n_robots)``. Internally positions are coordinate-major
(``(dim, n_trials, n_robots)``, see :mod:`._loops`) and formations of one
dimension are padded to two with a zero coordinate, which changes no result.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numba
import numpy as np

from .._tolerances import COINCIDE_TOL, DEFAULT_SINGULAR_TOL, MAX_COORDINATE, ON_TARGET_TOL
from ..exceptions import InputError
from ._formation import FormationArrays, formation_arrays, readonly
from ._loops import W_ERROR, W_INVERSE, W_SUM, all_pairs_min, robots_step

__all__ = [
    "MAX_COORDINATE",
    "KernelStep",
    "LawSpec",
    "block_size",
    "check_magnitude",
    "coordinate_major",
    "law_args",
    "template_tuple",
    "few_threads",
    "FEW_THREADS_WORK",
    "consensus_step",
    "gradient_step",
    "kernel_step",
    "newton_pairwise_step",
    "pairwise_directions",
]


#: Law codes of :class:`LawSpec`.
LAW_NEWTON, LAW_GRADIENT_SQUARED, LAW_GRADIENT_DISTANCE, LAW_CONSENSUS = 0, 1, 2, 3
#: Law code of ``newton-robust`` (:meth:`LawSpec.robust`).
LAW_ROBUST = 4

_WEIGHTINGS = {"error": W_ERROR, "inverse": W_INVERSE, "sum": W_SUM}
_GRADIENTS = {"gradient-squared": LAW_GRADIENT_SQUARED, "gradient-distance": LAW_GRADIENT_DISTANCE}


@dataclass(frozen=True, eq=False)
class LawSpec:
    """A compiled formation law and its options.

    Build with :meth:`newton`, :meth:`gradient`, :meth:`consensus` or :meth:`robust`.

    Attributes
    ----------
    law : int
        ``LAW_NEWTON``, ``LAW_GRADIENT_SQUARED``, ``LAW_GRADIENT_DISTANCE``, ``LAW_CONSENSUS``
        or ``LAW_ROBUST``.
    weighting : int
        Newton weighting code (eq. 19, 17, 12/14).
    singular_tol : float
        ``|1 - e_2| <= singular_tol`` marks a pair's Jacobian singular (Newton).
    gain : float
        Gain of the baseline laws.
    offset : ndarray, shape (n_robots, dim), or None
        Consensus offsets ``sum_j a_ij (c_i - c_j)``; for ``newton-robust`` the template
        centred on its centroid.
    snapshot : bool
        ``newton-robust``: a robot fits its own position at its observations' time stamp.
    """

    law: int
    weighting: int = W_ERROR
    singular_tol: float = DEFAULT_SINGULAR_TOL
    gain: float = 1.0
    offset: np.ndarray | None = field(default=None, repr=False)
    snapshot: bool = False

    @classmethod
    def newton(cls, weighting: str = "error", singular_tol: float = DEFAULT_SINGULAR_TOL) -> LawSpec:
        """The pairwise Newton law (eq. 12-19) with ``weighting`` ``error``, ``inverse`` or ``sum``."""
        if weighting not in _WEIGHTINGS:
            raise InputError(
                f"weighting must be one of {', '.join(map(repr, _WEIGHTINGS))}; got {weighting!r}"
            )
        return cls(LAW_NEWTON, weighting=_WEIGHTINGS[weighting], singular_tol=float(singular_tol))

    @classmethod
    def gradient(cls, name: str, gain: float) -> LawSpec:
        """``gradient-squared`` or ``gradient-distance`` with ``gain``."""
        if name not in _GRADIENTS:
            raise InputError(f"gradient law must be one of {', '.join(_GRADIENTS)}; got {name!r}")
        return cls(_GRADIENTS[name], gain=float(gain))

    @classmethod
    def consensus(cls, offset: np.ndarray, gain: float) -> LawSpec:
        """Displacement consensus; ``offset`` is ``sum_j a_ij (c_i - c_j)``, shape ``(n_robots, dim)``."""
        return cls(LAW_CONSENSUS, gain=float(gain), offset=np.asarray(offset, dtype=np.float64))

    @classmethod
    def robust(cls, template: np.ndarray, gain: float, snapshot: bool = True) -> LawSpec:
        """``newton-robust`` for ``template`` (shape ``(n_robots, dim)``) with gain ``g``."""
        c = np.asarray(template, dtype=np.float64)
        return cls(LAW_ROBUST, gain=float(gain), offset=c - c.mean(axis=0), snapshot=bool(snapshot))


class KernelStep(NamedTuple):
    """One step of a batch.

    Attributes
    ----------
    direction : (n_trials, n_robots, dim)
        ``A_i`` (Newton, un-normalized) or ``u_i`` (baselines, before the gain).
    displacement : (n_trials, n_robots, dim)
        The move of each robot, of length at most ``lambda_i``.
    max_error : (n_trials, n_robots)
        ``max_j xi_ij`` over each robot's neighbours (eq. 18).
    min_distance : (n_trials,)
        Smallest distance between two robots.
    n_degenerate : (n_trials,) int64
        Degenerate pairs (coincident robots, singular Jacobians).
    """

    direction: np.ndarray
    displacement: np.ndarray
    max_error: np.ndarray
    min_distance: np.ndarray
    n_degenerate: np.ndarray


def block_size(n_trials: int, n_robots: int) -> int:
    """Robots per parallel work item: whole trials when there are many, else slices.

    Only speed depends on it: results are the same for every block size.
    """
    threads = numba.get_num_threads()
    per_trial = max(1, min(-(-n_robots // 16), -(-16 * threads // n_trials)))
    return -(-n_robots // per_trial)


def check_magnitude(value: float, what: str) -> None:
    """Raise InputError if ``value`` (a largest magnitude) exceeds :data:`MAX_COORDINATE`."""
    if not value <= MAX_COORDINATE:
        raise InputError(
            f"{what} reach {value:.3g}; the compiled kernels accept magnitudes up to "
            f"{MAX_COORDINATE:g} (their pair formulas would overflow beyond): rescale the problem"
        )


def coordinate_major(positions: np.ndarray) -> np.ndarray:
    """``(n_trials, n, dim)`` -> a new C array ``(max(dim, 2), n_trials, n)``, zero-padded."""
    n_trials, n, dim = positions.shape
    out = np.zeros((max(dim, 2), n_trials, n))
    out[:dim] = np.moveaxis(positions, 2, 0)
    return out


def template_tuple(farr: FormationArrays):
    """The template coordinates the loops read (None for a distance matrix), padded to 2-D."""
    if farr.template is None:
        return None
    if farr.dim == 1:
        return (farr.template[0], readonly(np.zeros(farr.n_robots)))
    return farr.template


def law_args(spec: LawSpec, farr: FormationArrays, own=None) -> tuple:
    """The ``(newton, gradient, consensus, robust)`` arguments of the compiled loops for ``spec``.

    ``robust = (gain, template, snapshot, own)``: the centred template ``(max(dim, 2),
    n_robots)``, and ``own`` the buffer ``(max(dim, 2), n_trials, n_robots)`` (or None)
    holding each robot's own position at its observations' time stamp in the
    robots-in-lanes engine.
    """
    if spec.law == LAW_NEWTON:
        return (spec.weighting, spec.singular_tol, ON_TARGET_TOL), None, None, None
    if spec.law == LAW_CONSENSUS:
        offset = np.zeros((farr.n_robots, max(farr.dim, 2)))
        offset[:, : farr.dim] = spec.offset
        return None, None, (offset, spec.gain), None
    if spec.law == LAW_ROBUST:
        c = np.zeros((max(farr.dim, 2), farr.n_robots))
        c[: farr.dim] = spec.offset.T
        return None, None, None, (spec.gain, readonly(c), spec.snapshot, own)
    return None, (spec.law == LAW_GRADIENT_SQUARED, spec.gain), None, None


def kernel_step(
    spec: LawSpec, positions, step_sizes, formation, *, observed=None, visible=None, own=None
) -> KernelStep:
    """One step of ``spec``'s law for a batch.

    Parameters
    ----------
    spec : LawSpec
    positions : ndarray, shape (n_trials, n_robots, dim)
    step_sizes : ndarray, shape (n_trials, n_robots)
    formation : Formation or FormationArrays
    observed : ndarray, shape (n_trials, n_robots, n_robots, dim), optional
        What each robot knows of the others (:meth:`newtonform.laws.Law.step`).
    visible : ndarray of bool, shape (n_trials, n_robots, n_robots), optional
        The pairs each robot uses (default the formation's adjacency).
    own : ndarray, shape (n_trials, n_robots, dim), optional
        Each robot's own position at its observations' time stamp (``newton-robust``
        with the snapshot; default the present positions).

    Returns
    -------
    KernelStep
    """
    farr = formation if isinstance(formation, FormationArrays) else formation_arrays(formation)
    positions = np.asarray(positions, dtype=np.float64)
    n_trials, n, dim = positions.shape
    if (n, dim) != (farr.n_robots, farr.dim):
        raise InputError(
            f"positions must have shape (n_trials, {farr.n_robots}, {farr.dim}); got {positions.shape}"
        )
    check_magnitude(float(np.abs(positions).max(initial=0.0)), "positions")
    check_magnitude(farr.max_distance, "desired distances")
    p = coordinate_major(positions)
    xs = tuple(p[k] for k in range(len(p)))
    lam = np.array(np.broadcast_to(step_sizes, (n_trials, n)), dtype=np.float64, order="C")
    block = block_size(n_trials, n)
    n_items = n_trials * (-(-n // block))
    direction = np.empty_like(p)
    move = np.empty_like(p)
    err = np.empty((n_trials, n))
    dmin = np.empty((n_trials, n))
    ndeg = np.empty((n_trials, n), dtype=np.int64)
    bad = np.empty((n_trials, n), dtype=np.bool_)
    scratch = np.empty((n_items, max(len(p) - 2, 1)))
    sparse = farr.sparse and observed is None and visible is None
    obs = vis = None
    if observed is not None:
        o = np.zeros((len(p), n_trials, n, n))
        o[:dim] = np.moveaxis(np.asarray(observed, dtype=np.float64), 3, 0)
        idx = np.arange(n)
        o[:, :, idx, idx] = p[:, :, idx]  # a robot's own position is exact
        obs = tuple(o[k] for k in range(len(o)))
    if visible is not None:
        vis = np.ascontiguousarray(visible, dtype=np.bool_)
    elif obs is not None:
        vis = np.ascontiguousarray(np.broadcast_to(farr.dense_adjacency()[None], (n_trials, n, n)))
    if spec.law == LAW_ROBUST:  # the robust law's kernel reads the dense rows only
        sparse = False
    csr = farr.csr(n_trials) if sparse else None
    if farr.sparse and not sparse:  # knowledge given as dense (n, n) rows: the dense loops
        farr = _dense_arrays(farr)
    own_xs = None
    if own is not None and spec.law == LAW_ROBUST and spec.snapshot:
        own_xs = coordinate_major(np.asarray(own, dtype=np.float64))
    few_threads(robots_step, n_trials * (len(csr[1]) if sparse else n * n))(
        xs,
        lam,
        farr.distances,
        template_tuple(farr),
        None if sparse else farr.adjacency,
        csr,
        *law_args(spec, farr, own_xs),
        COINCIDE_TOL,
        block,
        direction,
        move,
        err,
        dmin,
        ndeg,
        bad,
        scratch,
        obs,
        vis,
    )
    if sparse:  # each robot's minimum over its neighbours -> the exact minimum over all pairs
        all_pairs_min(xs, csr, dmin, np.full(n_trials, np.inf))
    return KernelStep(
        direction=np.ascontiguousarray(np.moveaxis(direction[:dim], 0, 2)),
        displacement=np.ascontiguousarray(np.moveaxis(move[:dim], 0, 2)),
        max_error=err,
        min_distance=dmin.min(axis=1),
        n_degenerate=ndeg.sum(axis=1),
    )


def _dense_arrays(farr: FormationArrays) -> FormationArrays:
    """``farr`` without its neighbour lists: the dense adjacency and the listed distances in a matrix.

    Only for a step given dense ``(n, n)`` knowledge (whose arrays are that size
    already); pairs off the graph get distance 0, which the loops never use.
    """
    n = farr.n_robots
    dist = np.zeros((n, n))
    rows = np.repeat(np.arange(n), np.diff(farr.indptr))
    dist[rows, farr.indices] = farr.edge_distances
    return FormationArrays(
        distances=readonly(dist),
        template=None,
        adjacency=farr.dense_adjacency(),
        n_robots=n,
        dim=farr.dim,
        max_distance=farr.max_distance,
    )


#: Pair updates below which one step runs on one numba thread: waking the other
#: threads costs more than such a step, and far more on a loaded machine, where a
#: thread waits for a time slice (a six-robot step: 36 us on one thread against
#: 23 ms on two at a load of 14 on 2 cores). Results do not depend on the threads.
FEW_THREADS_WORK = 1 << 15


def few_threads(kernel, work: int):
    """``kernel``, called on one numba thread when ``work`` is below :data:`FEW_THREADS_WORK`."""
    if work >= FEW_THREADS_WORK:
        return kernel

    def call(*args):
        import numba

        before = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            return kernel(*args)
        finally:
            numba.set_num_threads(before)

    return call


def newton_pairwise_step(
    positions,
    step_sizes,
    formation,
    *,
    weighting: str = "error",
    singular_tol: float = DEFAULT_SINGULAR_TOL,
) -> KernelStep:
    """The pairwise Newton step (eq. 12-19) of a batch; see :func:`kernel_step`."""
    return kernel_step(LawSpec.newton(weighting, singular_tol), positions, step_sizes, formation)


def gradient_step(positions, step_sizes, formation, *, law: str, gain: float) -> KernelStep:
    """A step of ``gradient-squared`` or ``gradient-distance``; see :func:`kernel_step`."""
    return kernel_step(LawSpec.gradient(law, gain), positions, step_sizes, formation)


def consensus_step(positions, step_sizes, formation, *, offset, gain: float) -> KernelStep:
    """A step of displacement consensus; see :func:`kernel_step` and :meth:`LawSpec.consensus`."""
    return kernel_step(LawSpec.consensus(offset, gain), positions, step_sizes, formation)


def pairwise_directions(
    positions,
    distances,
    adjacency,
    weighting: str,
    singular_tol: float = DEFAULT_SINGULAR_TOL,
):
    """Un-normalized ``A_i`` of every robot, compiled (same contract as the NumPy reference).

    Parameters
    ----------
    positions : (n_trials, n, dim)
    distances : (n, n)
    adjacency : (n, n) bool
    weighting : {"error", "inverse", "sum"}
    singular_tol : float

    Returns
    -------
    a : (n_trials, n, dim)
    max_error : (n_trials, n)
    min_distance : (n_trials,)
    n_degenerate : (n_trials,) int
    """
    positions = np.asarray(positions, dtype=np.float64)
    n, dim = positions.shape[1:]
    d = readonly(distances)
    farr = FormationArrays(
        distances=d,
        template=None,
        adjacency=readonly(adjacency, dtype=np.bool_),
        n_robots=n,
        dim=dim,
        max_distance=float(d.max(initial=0.0)),
    )
    out = kernel_step(LawSpec.newton(weighting, singular_tol), positions, np.ones(positions.shape[:2]), farr)
    return out.direction, out.max_error, out.min_distance, out.n_degenerate
