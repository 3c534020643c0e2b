"""The fused simulation engine: many steps of a batch in compiled code.

:func:`run_batch` is what :func:`newtonform.simulate_batch` runs for the
compiled laws; it has the semantics of the loop documented there (one
synchronous step, the step-size rule, the recording), without a return to
Python between steps unless a progress callback asks for one.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._tolerances import COINCIDE_TOL
from ._formation import LANE_MAX_ROBOTS, formation_arrays
from ._loops import run_blocks, run_trials
from .step import (
    LAW_ROBUST,
    LawSpec,
    _dense_arrays,
    block_size,
    check_magnitude,
    coordinate_major,
    kernel_step,
    law_args,
    template_tuple,
)

__all__ = [
    "EngineResult",
    "LANE_MAX_ROBOTS",
    "lane_layout",
    "lane_width",
    "run_batch",
    "observe",
    "warmup",
]


@dataclass
class EngineResult:
    """Arrays of a simulated batch (the fields of :class:`~newtonform.trajectory.BatchResult`).

    Attributes
    ----------
    positions : (n_trials, n_records, n_robots, dim)
    step_sizes : (n_trials, n_records, n_robots)
    max_error : (n_trials, n_steps + 1)
    min_distance : (n_trials,)
    path_length : (n_trials, n_robots)
    n_degenerate : (n_trials,) int64
    failed : (n_trials,) bool
    tail_positions : (n_trials, tail + 1, n_robots, dim) or None
    headings : (n_trials, n_records, n_robots) or None
        Unicycles only.
    velocities : (n_trials, n_records, n_robots, dim) or None
        Double integrators only.
    n_saturated : (n_trials,) int64
    max_waypoint_lag : (n_trials,)
    """

    positions: np.ndarray
    step_sizes: np.ndarray
    max_error: np.ndarray
    min_distance: np.ndarray
    path_length: np.ndarray
    n_degenerate: np.ndarray
    failed: np.ndarray
    tail_positions: np.ndarray | None
    headings: np.ndarray | None = None
    velocities: np.ndarray | None = None
    n_saturated: np.ndarray | None = None
    max_waypoint_lag: np.ndarray | None = None


def run_batch(
    spec: LawSpec,
    formation,
    initial_positions: np.ndarray,
    step_sizes: np.ndarray,
    *,
    n_steps: int,
    rule: int = 0,
    record_steps,
    tail: int = 0,
    progress: Callable[[int], None] | None = None,
    sensing=None,
    update_prob: float | None = None,
    keys: np.ndarray | None = None,
    vehicle=None,
    vehicle_state=None,
) -> EngineResult:
    """Simulate a batch with a compiled law.

    Parameters
    ----------
    spec : LawSpec
    formation : Formation
    initial_positions : (n_trials, n_robots, dim)
    step_sizes : (n_trials, n_robots)
        Initial ``lambda_i``.
    n_steps : int
    rule : int
        The step-size rule's code: 0 fixed, 1 the paper's halving (``StepSizeRule.kernel``).
    record_steps : sorted sequence of int
        Steps whose positions and step sizes are recorded; must start with 0.
    tail : int
        Also keep the last ``tail`` steps and the final one (``0 <= tail <= n_steps``).
    progress : callable, optional
        Called with the number of steps completed since the last call; when
        given, the steps run in about 100 chunks.
    sensing : tuple, optional
        ``Sensing.kernel()``: ``(noise_std, range_noise_std, delay_steps,
        loss_prob, sensing_radius^2)``; None for the ideal sensing.
    update_prob : float, optional
        Each robot updates in a step with this probability; None: every robot.
    keys : (n_trials,) uint64, optional
        The trials' random keys (:func:`newtonform._rng.trial_keys`); needed
        with noise, loss or ``update_prob``.
    vehicle : tuple, optional
        ``Vehicle.kernel()``: 0 or None for single integrators, ``(1, params)``
        for unicycles, ``(2, params)`` for double integrators.
    vehicle_state : VehicleState, optional
        The vehicles' state at step 0 (``Vehicle.init_state``), needed with a
        vehicle other than the single integrator; ``initial_positions`` are then
        the bodies (recorded at step 0) and the state's points are where the law runs.

    Returns
    -------
    EngineResult
    """
    farr = formation_arrays(formation)
    if farr.sparse and spec.law == LAW_ROBUST:  # its kernel reads the dense rows only
        farr = _dense_arrays(farr)
    x0 = np.asarray(initial_positions, dtype=np.float64)
    lam0 = np.asarray(step_sizes, dtype=np.float64)
    n_trials, n, dim = x0.shape
    check_magnitude(
        float(np.abs(x0).max(initial=0.0)) + n_steps * float(lam0.max(initial=0.0)),
        "positions (initial ones plus n_steps times the step size)",
    )
    check_magnitude(farr.max_distance, "desired distances")
    veh = _Vehicle(vehicle, vehicle_state, n_trials, n, dim, len(record_steps))
    p = coordinate_major(x0 if vehicle_state is None else np.asarray(vehicle_state.points, dtype=np.float64))
    xs = tuple(p[k] for k in range(len(p)))
    lam = np.array(lam0, dtype=np.float64, order="C")
    rec_steps = [int(s) for s in record_steps]
    rec_index = np.full(n_steps + 1, -1, dtype=np.int64)
    rec_index[rec_steps] = np.arange(len(rec_steps))
    positions = np.empty((n_trials, len(rec_steps), n, dim))
    sizes = np.empty((n_trials, len(rec_steps), n))
    positions[:, 0], sizes[:, 0] = x0, lam0
    if tail:
        tail_positions = np.empty((n_trials, tail + 1, n, dim))
        if n_steps == tail:
            tail_positions[:, 0] = x0
    else:
        tail_positions = np.empty((n_trials, 0, n, dim))
    max_error = np.empty((n_trials, n_steps + 1))
    min_distance = np.full(n_trials, np.inf)
    path_length = np.zeros((n_trials, n))
    n_degenerate = np.zeros(n_trials, dtype=np.int64)
    failed = np.zeros(n_trials, dtype=np.bool_)
    block = block_size(n_trials, n)
    n_items = n_trials * (-(-n // block))
    work = (
        np.empty_like(p),
        np.empty_like(p),
        np.empty((n_trials, n)),
        np.empty((n_trials, n)),
        np.empty((n_trials, n), dtype=np.int64),
        np.empty((n_trials, n), dtype=np.bool_),
        np.empty((n_items, max(len(p) - 2, 1))),
    )
    chunk = n_steps + 1 if progress is None else max(1, (n_steps + 1) // 100)
    laws = law_args(spec, farr)
    cs = template_tuple(farr)
    if n <= LANE_MAX_ROBOTS:
        _run_lanes_batch(
            spec,
            farr,
            x0 if vehicle_state is None else np.asarray(vehicle_state.points, dtype=np.float64),
            lam0,
            n_steps,
            int(rule),
            rec_index,
            tail,
            positions,
            sizes,
            tail_positions,
            max_error,
            min_distance,
            path_length,
            n_degenerate,
            failed,
            sensing,
            update_prob,
            keys,
            chunk,
            progress,
            veh,
        )
        return _result(
            positions,
            sizes,
            max_error,
            min_distance,
            path_length,
            n_degenerate,
            failed,
            tail_positions if tail else None,
            veh,
        )
    run = run_trials if block >= n else run_blocks
    n_pairs = len(farr.indices) if farr.sparse else None
    sens, sched, state = _conditions(sensing, update_prob, keys, p, n_trials, n, veh.dbl is not None, n_pairs)
    csr = farr.csr(n_trials) if farr.sparse else None
    adj = None if farr.sparse else farr.adjacency
    vargs = veh.args(lanes=False)
    if spec.law == LAW_ROBUST and spec.snapshot and sens is not None and sens[2] > 0:
        laws = law_args(spec, farr, np.empty_like(p))
    for k0 in range(0, n_steps + 1, chunk):
        k1 = min(n_steps + 1, k0 + chunk)
        run(
            xs,
            lam,
            farr.distances,
            cs,
            adj,
            csr,
            *laws,
            COINCIDE_TOL,
            block,
            int(rule),
            k0,
            k1,
            n_steps,
            rec_index,
            n_steps - tail,
            positions,
            sizes,
            tail_positions,
            max_error,
            min_distance,
            path_length,
            n_degenerate,
            failed,
            *work,
            sens,
            sched,
            *state,
            *vargs,
        )
        if progress is not None:
            progress(min(k1, n_steps) - min(k0, n_steps))
    return _result(
        positions,
        sizes,
        max_error,
        min_distance,
        path_length,
        n_degenerate,
        failed,
        tail_positions if tail else None,
        veh,
    )


def _result(positions, sizes, max_error, min_distance, path_length, n_degenerate, failed, tail, veh):
    return EngineResult(
        positions=positions,
        step_sizes=sizes,
        max_error=max_error,
        min_distance=min_distance,
        path_length=path_length,
        n_degenerate=n_degenerate,
        failed=failed,
        tail_positions=tail,
        headings=veh.rec_head if veh.uni is not None else None,
        velocities=veh.rec_vel if veh.dbl is not None else None,
        n_saturated=veh.n_sat,
        max_waypoint_lag=veh.lag,
    )


class _Vehicle:
    """The vehicle arguments of the compiled loops (:func:`._loops.run_lanes`), both layouts.

    Single integrators get None for ``uni`` and ``dbl`` and placeholder arrays, so that
    their compiled loop is the one without vehicle state.
    """

    def __init__(self, kernel, state, n_trials: int, n: int, dim: int, n_records: int):
        code, params = (0, None) if kernel in (None, 0) else kernel
        self.uni = tuple(float(v) for v in params) if code == 1 else None
        self.dbl = tuple(float(v) for v in params) if code == 2 else None
        if code not in (0, 1, 2):
            raise ValueError(f"unknown vehicle code {code!r}")
        if code and state is None:
            raise ValueError("a vehicle other than the single integrator needs its vehicle_state")
        self.n_sat = np.zeros(n_trials, dtype=np.int64)
        self.lag = np.zeros(n_trials)
        self.rec_head = np.empty((1, 1, 1))
        self.rec_vel = np.empty((1, 1, 1, 1))
        self.state = state
        self.dim = dim
        if self.uni is not None:
            self.rec_head = np.empty((n_trials, n_records, n))
            self.rec_head[:, 0] = state.heading
        if self.dbl is not None:
            self.rec_vel = np.empty((n_trials, n_records, n, dim))
            self.rec_vel[:, 0] = state.velocity

    def args(self, lanes: bool) -> tuple:
        """``uni, dbl, head, P, V, rec_head, rec_vel, n_sat, lag`` in the lane or the trial layout."""
        dimp = max(self.dim, 2)
        dummy = tuple(np.empty((1, 1)) for _ in range(dimp))
        head, ps, vs = np.empty((1, 1)), dummy, dummy
        s = self.state
        if self.uni is not None:
            head = np.ascontiguousarray(s.heading.T if lanes else s.heading, dtype=np.float64)
        if self.dbl is not None:
            if lanes:
                ps, vs = lane_layout(s.bodies), lane_layout(s.velocity)
            else:
                pb, pv = coordinate_major(s.bodies), coordinate_major(s.velocity)
                ps = tuple(pb[k] for k in range(len(pb)))
                vs = tuple(pv[k] for k in range(len(pv)))
        return self.uni, self.dbl, head, ps, vs, self.rec_head, self.rec_vel, self.n_sat, self.lag


#: The widest lane block: from 256 to 512 lanes, six-robot batches of consensus ran 10 %
#: faster and of newton-pairwise 3 % (fewer loop entries per trial and step), and from
#: 512 to 1024 no faster (4,000 paper-triangle trials, 200 steps, one thread).
LANES_WIDEST = 512


def lane_width(n_trials: int, robust: bool = False) -> int:
    """Trials per SIMD block of the lanes engine: wide, with a few blocks per thread (speed only).

    At most :data:`LANES_WIDEST`, and for ``newton-robust`` (``robust``) at most
    ``_loops._RS`` (256), the row stride of its sums in a block.
    """
    import numba

    from ._loops import _RS

    per = -(-n_trials // (4 * numba.get_num_threads()))
    return int(min(_RS if robust else LANES_WIDEST, max(8, per)))


def lane_layout(x: np.ndarray) -> tuple:
    """``(n_trials, n, dim)`` -> a tuple of ``max(dim, 2)`` C arrays ``(n, n_trials)`` (zero-padded)."""
    n_trials, n, dim = x.shape
    out = np.zeros((max(dim, 2), n, n_trials))
    out[:dim] = np.transpose(x, (2, 1, 0))
    return tuple(out[c] for c in range(len(out)))


def _run_lanes_batch(
    spec,
    farr,
    x0,
    lam0,
    n_steps,
    rule,
    rec_index,
    tail,
    positions,
    sizes,
    tail_positions,
    max_error,
    min_distance,
    path_length,
    n_degenerate,
    failed,
    sensing,
    update_prob,
    keys,
    chunk,
    progress,
    veh,
):
    """:func:`run_batch` through the lanes engine (formations of up to LANE_MAX_ROBOTS robots)."""
    from .._threads import run_ranges
    from ._loops import run_lanes

    n_trials, n, dim = x0.shape
    X = lane_layout(x0)
    dimp = len(X)
    lam = np.ascontiguousarray(np.asarray(lam0, dtype=np.float64).T)
    keys = np.zeros(n_trials, dtype=np.uint64) if keys is None else np.ascontiguousarray(keys, np.uint64)
    know = radius2 = None
    hist = np.empty((1, dimp, 1, 1))
    x_init = np.empty((dimp, 1, 1))
    held = np.empty((dimp, 1, 1, 1))
    if sensing is not None:
        delay = int(sensing[2])
        sens = (float(sensing[0]), float(sensing[1]), delay, float(sensing[3]), float(sensing[4]))
        if sens[0] > 0.0 or sens[1] > 0.0 or delay > 0 or sens[3] > 0.0:
            know = sens
        if np.isfinite(sens[4]):
            radius2 = sens[4]
        if delay:
            hist = np.empty((delay + 1, dimp, n, n_trials))
            x_init = np.stack(X).copy()
        if sens[3] > 0.0:
            held = np.empty((dimp, n, n, n_trials))
    sched = None if update_prob is None or update_prob >= 1.0 else float(update_prob)
    laws = law_args(spec, farr)
    lanes = lane_width(n_trials, robust=laws[3] is not None)
    vargs = veh.args(lanes=True)
    n_blocks = -(-n_trials // lanes)
    for k0 in range(0, n_steps + 1, chunk):
        k1 = min(n_steps + 1, k0 + chunk)
        run_ranges(
            run_lanes,
            n_blocks,
            X,
            lam,
            farr.distances,
            template_tuple(farr),
            farr.adjacency,
            *laws,
            COINCIDE_TOL,
            lanes,
            rule,
            k0,
            k1,
            n_steps,
            rec_index,
            n_steps - tail,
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
            sched,
            keys,
            hist,
            x_init,
            held,
            *vargs,
        )
        if progress is not None:
            progress(min(k1, n_steps) - min(k0, n_steps))


def _conditions(
    sensing, update_prob, keys, p, n_trials: int, n: int, true_stats: bool = False, n_pairs: int | None = None
):
    """The ``sens, sched, state`` arguments of the compiled loops (see :func:`._loops.run_trials`).

    ``true_stats``: the loops record statistics of positions other than the law's
    (the double integrator's bodies), so the true per-robot arrays are needed.
    ``n_pairs``: the number of listed pairs of a sparse formation, whose knowledge is
    held per edge (``(n_trials, n_pairs)``); None for the dense ``(n_trials, n, n)``.
    """
    dimp = p.shape[0]
    keys = np.zeros(n_trials, dtype=np.uint64) if keys is None else np.ascontiguousarray(keys, np.uint64)
    sched = None if update_prob is None or update_prob >= 1.0 else float(update_prob)
    if sensing is None:
        shape = (n_trials, n) if true_stats else (1, 1)
        state = (
            keys,
            np.empty((1, dimp, 1, 1)),
            np.empty((dimp, 1, 1)),
            tuple(np.empty((1, 1, 1)) for _ in range(dimp)),
            np.empty((1, 1, 1), dtype=np.bool_),
            np.empty(shape),
            np.empty(shape),
        )
        return None, sched, state
    delay = int(sensing[2])
    sens = (float(sensing[0]), float(sensing[1]), delay, float(sensing[3]), float(sensing[4]))
    state = (
        keys,
        np.empty((delay + 1, dimp, n_trials, n)) if delay else np.empty((1, dimp, 1, 1)),
        np.ascontiguousarray(p, dtype=np.float64).copy(),
        tuple(np.empty((n_trials, n, n) if n_pairs is None else (n_trials, n_pairs)) for _ in range(dimp)),
        np.empty((n_trials, n, n) if n_pairs is None else (n_trials, n_pairs), dtype=np.bool_),
        np.empty((n_trials, n)),
        np.empty((n_trials, n)),
    )
    return sens, sched, state


def observe(sensing, positions, keys, adjacency, *, steps: int = 1):
    """What every robot knows of the others after ``steps`` steps of the compiled sensing pass.

    The positions are held still (no law runs), so this shows the sensing
    stage alone: the same numbers the fused engine draws, for tests and for
    looking at a sensing model.

    Parameters
    ----------
    sensing : tuple
        ``Sensing.kernel()`` (not None).
    positions : (n_trials, n_robots, dim)
    keys : (n_trials,) uint64
    adjacency : (n_robots, n_robots) bool
    steps : int
        The knowledge is returned after steps ``0 .. steps - 1``.

    Returns
    -------
    observed : (n_trials, n_robots, n_robots, dim)
    visible : (n_trials, n_robots, n_robots) bool
    """
    from ._loops import _sense_blocks

    x = np.asarray(positions, dtype=np.float64)
    n_trials, n, dim = x.shape
    p = coordinate_major(x)
    xs = tuple(p[k] for k in range(len(p)))
    sens, _, state = _conditions(sensing, None, keys, p, n_trials, n)
    adj = np.ascontiguousarray(adjacency, dtype=np.bool_)
    for k in range(steps):
        _sense_blocks(k, n, xs, adj, sens, *state[:5], None)
    obs = np.stack(state[3], axis=-1)[..., :dim]
    return obs, state[4].copy()


def warmup(dims=(2, 3)) -> float:
    """Compile (or load from the disk cache) the pairwise Newton kernels; returns the seconds.

    Covers ``dims``, desired distances from a matrix and from a template, one step
    (:func:`~newtonform.kernels.kernel_step`, what ``Law.step`` runs) and the
    fused engine (:func:`run_batch`). The other laws compile on first use.
    """
    from ..formation import Formation

    t0 = time.perf_counter()
    rng = np.random.default_rng(0)
    for dim in dims:
        pts = rng.uniform(0.0, 3.0, (4, dim))
        x0 = rng.uniform(0.0, 3.0, (2, 4, dim))
        lam = np.full((2, 4), 0.01)
        for storage in ("matrix", "template"):
            f = Formation.from_points(pts, distance_storage=storage)
            spec = LawSpec.newton()
            kernel_step(spec, x0, lam, f)
            run_batch(spec, f, x0, lam, n_steps=2, rule=1, record_steps=[0, 2], tail=1)
    return time.perf_counter() - t0
