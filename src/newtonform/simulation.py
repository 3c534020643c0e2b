"""The simulation loop: steps of a pipeline over a batch of trials.

:func:`simulate_batch` is the one engine; :func:`simulate` runs a single trial
through it. A step is a pipeline of stages (:mod:`newtonform.pipeline`); step ``k``:

1. sensing: what each robot knows of the others at step ``k`` (exact current
   positions in the paper; delayed, lossy, noisy or range-limited otherwise);
2. law: every robot's move from its own position and that knowledge, with the
   step sizes ``lambda_i(k)`` (docs/paper-reading.md section 2, eq. 15);
3. safety: a filter between the moves and the vehicles (none by default);
4. vehicle: the robots follow their moves (single integrators:
   ``X_i(k+1) = X_i(k) + move_i``; unicycles steer their look-ahead points,
   double integrators track their waypoints: ``newtonform.vehicles``);
5. schedule: only the robots that update this step move (all, in the paper);
6. step rule: ``lambda_i(k+1)`` from ``lambda_i(k)`` and ``xi_ij(k)`` (the
   adaptive rule halves it, section II).

The driving loop is short on purpose, so that users can write their own::

    p = build_pipeline(formation, method="newton-pairwise", step_rule="adaptive")
    state = p.vehicle.init_state(x, keys)  # x: (n_trials, n_robots, dim), the bodies
    for k in range(n_steps):
        out = p.law.step(state.points, lam)
        state = p.vehicle.move(state, out.displacement)  # single integrators: points + move
        lam = p.step_rule.update(lam, out.max_error)

When every stage of the pipeline has a compiled implementation (each stage's
``kernel()``), :func:`simulate_batch` runs the loop inside the compiled engine
(:func:`newtonform.kernels.run_batch`), which uses the same per-robot kernels
as ``law.step`` and gives the same numbers; otherwise (``newton-single``, laws
written in Python) it runs the loop above in NumPy, with the NumPy reference
of each stage.

Recorded errors and distances are those of the true positions; the laws and
the step rule see what the robots measure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._memory import available_memory as _available_memory
from ._rng import trial_keys
from ._tolerances import DEFAULT_TOLERANCE, MAX_COORDINATE
from ._validation import check_array, check_float, check_int
from .exceptions import FormationError, InputError, ParameterError
from .formation import Formation
from .pipeline import Pipeline, build_pipeline
from .stepping import Stepper, true_stats
from .trajectory import BatchResult, Trajectory

__all__ = ["simulate", "simulate_batch", "random_initial_positions", "DEFAULT_BOX", "DEFAULT_WINDOW"]

#: Default region of random initial positions: uniform in ``[0, 10]^dim``.
DEFAULT_BOX = (0.0, 10.0)

#: Default number of final steps over which steady-state errors are measured
#: (and over which a noisy run must stay below tolerance to count as converged).
DEFAULT_WINDOW = 100


def _warn_if_not_rigid(f: Formation, stacklevel: int) -> None:
    """A NonRigidFormationWarning when the graph is not rigid at the template (rigidity.rigidity_warning)."""
    import warnings

    from .exceptions import NonRigidFormationWarning
    from .rigidity import rigidity_warning

    text = rigidity_warning(f)
    if text is not None:
        warnings.warn(text, NonRigidFormationWarning, stacklevel=stacklevel + 1)


def _resolve_formation(formation) -> Formation:
    if isinstance(formation, Formation):
        return formation
    if isinstance(formation, str):
        from .shapes import get_formation

        return get_formation(formation)
    raise InputError(f"formation must be a Formation or a built-in name; got {type(formation).__name__}")


def random_initial_positions(
    formation,
    *,
    n_trials: int | None = None,
    box=DEFAULT_BOX,
    rng=None,
    world=None,
    robot_radius: float | None = None,
) -> np.ndarray:
    """Uniform random initial positions in the box ``[low, high]^dim``.

    Parameters
    ----------
    formation : Formation or str
    n_trials : int, optional
        Without it the result is one configuration ``(n_robots, dim)``; with it
        ``(n_trials, n_robots, dim)``.
    box : (float, float), default (0, 10)
    rng : None, int, numpy.random.SeedSequence or numpy.random.Generator
        Normalized with ``numpy.random.default_rng``.
    world : World or str, optional
        Obstacles (a :class:`~newtonform.world.World` or a world file): every robot's
        disc lies outside them.
    robot_radius : float, optional
        Default the formation's. With a radius > 0 no two robots overlap (centres at
        least ``2 robot_radius`` apart).

    Returns
    -------
    ndarray, shape (n_robots, dim) or (n_trials, n_robots, dim)

    Raises
    ------
    InputError
        When no configuration fits after many draws (the box is too small).

    Notes
    -----
    With neither obstacles nor a radius the draws are the plain uniform ones. Otherwise
    each configuration is drawn robot by robot by rejection (uniform candidates until one
    fits, :meth:`newtonform.world.World.sample_free`), the whole configuration again when
    a robot finds no room; the result still depends only on ``rng``.
    """
    f = _resolve_formation(formation)
    low, high = _check_box(box, "random_initial_positions")
    rng = np.random.default_rng(rng)
    count = None if n_trials is None else check_int(n_trials, "n_trials", "random_initial_positions", low=1)
    r = (
        f.robot_radius
        if robot_radius is None
        else check_float(robot_radius, "robot_radius", "random_initial_positions", low=0.0)
    )
    w = _resolve_world(world, f.dim)
    if r == 0.0 and (w is None or w.n_obstacles == 0):
        shape = (f.n_robots, f.dim) if count is None else (count, f.n_robots, f.dim)
        return rng.uniform(low, high, size=shape)
    out = np.stack([_free_configuration(f, low, high, rng, w, r) for _ in range(count or 1)])
    return out[0] if count is None else out


def _resolve_world(world, dim: int):
    """A World from a World, a world file path or None; its dimension checked."""
    if world is None:
        return None
    from .world import World

    w = world if isinstance(world, World) else World.from_file(world)
    if w.dim != dim:
        raise InputError(f"the world is {w.dim}-D but the formation is {dim}-D")
    return w


def _free_configuration(f: Formation, low: float, high: float, rng, world, r: float) -> np.ndarray:
    """One configuration ``(n_robots, dim)`` outside ``world`` with centres ``2 r`` apart (rejection)."""
    n, dim = f.n_robots, f.dim
    batch = 64
    for _ in range(200):
        out = np.empty((n, dim))
        for i in range(n):
            placed = False
            for _ in range(16):
                cand = rng.uniform(low, high, size=(batch, dim))
                ok = np.ones(batch, dtype=bool)
                if world is not None and world.n_obstacles:
                    ok &= world.clearance(cand) >= r
                if i and r > 0:
                    d2 = ((cand[:, None, :] - out[None, :i, :]) ** 2).sum(axis=-1)
                    ok &= d2.min(axis=1) >= (2.0 * r) ** 2
                if ok.any():
                    out[i] = cand[int(np.argmax(ok))]
                    placed = True
                    break
            if not placed:
                break
        else:
            return out
    raise InputError(
        f"could not draw {n} robots of radius {r:g} outside the obstacles in the box "
        f"[{low:g}, {high:g}]^{dim} in 200 attempts: enlarge the box, or use a smaller radius or "
        "fewer obstacles"
    )


def _check_box(box, where: str) -> tuple[float, float]:
    try:
        low, high = box
    except (TypeError, ValueError):
        raise InputError(
            f"The 'box' parameter of {where} must be a pair (low, high). Got {box!r} instead."
        ) from None
    low = check_float(low, "box low", where)
    high = check_float(high, "box high", where)
    if not high > low:
        raise InputError(f"The 'box' parameter of {where} needs high > low. Got {box!r} instead.")
    return low, high


def simulate_batch(
    formation,
    initial_positions,
    *,
    n_steps: int,
    step_size=None,
    method="newton-pairwise",
    sensing=None,
    safety=None,
    vehicle=None,
    schedule=None,
    step_rule=None,
    seed=None,
    tolerance: float = DEFAULT_TOLERANCE,
    window: int = DEFAULT_WINDOW,
    record_every: int | None = 1,
    tail: int = 0,
    progress: bool | str = False,
    meta: list | None = None,
    check_rigidity: bool = True,
    initial_headings=None,
    time_step: float | None = None,
    speed=None,
    **options,
) -> BatchResult:
    """Simulate ``n_trials`` independent runs at once.

    Parameters
    ----------
    formation : Formation or str
        The formation, or a built-in name.
    initial_positions : array_like, shape (n_trials, n_robots, dim)
    n_steps : int
        Number of steps, ``>= 0``.
    step_size : float or array_like, shape (n_robots,) or (n_trials, n_robots)
        Initial ``lambda_i > 0`` (eq. 15), a length per step, default 0.01 as in the paper.
    method : str or Law
        A registered law (``newton-pairwise``, ``newton-single``, ``gradient-squared``,
        ...; ``newtonform.LAWS``) or a law already bound to ``formation``.
    sensing, safety, vehicle, schedule, step_rule : str or Stage, optional
        The other stages, by registered name or as objects; defaults: ``standard``
        sensing (exact unless its options say otherwise), no safety filter,
        single integrators, the synchronous ``bernoulli`` schedule and the
        ``fixed`` step (``"adaptive"`` is the paper's halving rule).
    seed : None, int, numpy.random.SeedSequence or array of uint64, optional
        The run's seed for the random conditions (noise, lost messages,
        asynchronous updates): trial ``t`` draws from
        ``SeedSequence(seed, spawn_key=(t,))``; an array gives each trial's key
        (:func:`newtonform._rng.trial_keys`). None: fresh entropy.
    tolerance : float, default 0.05
        Convergence tolerance on the max pair error.
    window : int, default 100
        Final steps of the steady-state error statistics; with sensing noise a
        run converges only if the max pair error stays below ``tolerance`` for
        all of them.
    record_every : int or None, default 1
        Record positions every this many steps (the initial and final steps
        always); ``None`` records only those two.
    tail : int, default 0
        Also keep the positions of the last ``tail`` steps and the final one,
        ``BatchResult.tail_positions`` of shape ``(n_trials, tail + 1, n_robots,
        dim)``, for steady-state metrics (oscillation) when ``record_every`` thins.
    progress : bool or str
        Show a progress bar on stderr; a string is its label (default: the law and formation).
    meta : list of dict, optional
        Per-trial metadata stored with the result.
    **options
        Options of any stage, each sent to the stage that declares it:
        ``weighting`` (newton-pairwise), ``gain`` (baselines), ``noise_std``,
        ``range_noise_std``, ``delay_steps``, ``loss_prob``, ``sensing_radius``
        (sensing), ``update_prob`` (schedule), ...

    initial_headings : array_like, shape (n_robots,) or (n_trials, n_robots), optional
        Each robot's heading at step 0 in radians, for vehicles with headings
        (``unicycle``); one row for every trial, or a row per trial. Without it the
        vehicle's ``initial_heading`` option (one heading for all) or its random draw
        applies; giving both is an error.
    time_step : float, optional
        The time of one step (``dt``, e.g. 0.033 s on the Robotarium). It changes units,
        not the run: the vehicle's ``time_step`` option is set to it (so its speed, turn
        rate, wheel and acceleration limits are per this time: m/s with metres and
        seconds), ``speed`` may replace ``step_size``, and the results expose times and
        speeds (:attr:`BatchResult.time_step`, ``Trajectory.times``, ``Trajectory.speeds``,
        ``Trajectory.convergence_time``). Lengths stay in the formation's units; ``n_steps``,
        the laws' gains (``robust_gain``, ``gain``: per step), the step rule, the safety
        filter's per-step gain and the tolerance are unchanged (a gain ``k`` per second is
        ``k * time_step`` per step). Default: none (times are steps).
    speed : float or array_like, shape (n_robots,) or (n_trials, n_robots), optional
        With ``time_step``: each robot's top speed (length per time) instead of
        ``step_size``; ``step_size = speed * time_step``.
    check_rigidity : bool, default True
        Warn (:class:`~newtonform.exceptions.NonRigidFormationWarning`, once per
        call) when the formation's graph is not infinitesimally rigid at its template
        (:func:`newtonform.rigidity.rigidity_warning`, cached per formation). Sweeps
        check each formation once and pass False to their chunks.

    Returns
    -------
    BatchResult
    """
    where = "simulate"
    f = _resolve_formation(formation)
    n_steps = check_int(n_steps, "n_steps", where, low=0)
    tolerance = check_float(tolerance, "tolerance", where, low=0.0, low_open=True)
    window = check_int(window, "window", where, low=1)
    if record_every is not None:
        record_every = check_int(record_every, "record_every", where, low=1)
    tail = min(check_int(tail, "tail", where, low=0), n_steps)
    from ._memory import check_fits

    # a broadcast start (np.broadcast_to) is a view of any size: refuse it before reading or
    # copying it, with room for the positions, the moves and the sensing state of every trial
    size = math.prod(np.shape(initial_positions)) if isinstance(initial_positions, np.ndarray) else 0
    check_fits(
        4.0 * 8 * size,
        f"{size // max(1, f.n_robots * f.dim)} trial(s) of {f.n_robots} robots in {f.dim}-D",
        "run fewer trials per call (a sweep splits them into chunks)",
    )
    x = check_array(initial_positions, "initial_positions", where, shape=(None, f.n_robots, f.dim))
    x = x.copy()
    if check_rigidity:
        _warn_if_not_rigid(f, stacklevel=3)
    n_trials = x.shape[0]
    if n_trials < 1:
        raise InputError(f"The 'initial_positions' parameter of {where} needs at least one trial.")
    dt = None if time_step is None else check_float(time_step, "time_step", where, low=0.0, low_open=True)
    lam = _step_sizes(_step_size_from_speed(step_size, speed, dt, where), n_trials, f.n_robots, where)
    _check_reach(x, lam, n_steps, where)
    stages = dict(method=method, sensing=sensing, safety=safety, vehicle=vehicle, schedule=schedule)
    pipe = build_pipeline(f, step_rule=step_rule, **stages, **options)
    if dt is not None and any(o.name == "time_step" for o in pipe.vehicle.options):
        if isinstance(vehicle, str) or vehicle is None:  # the vehicle by name runs at the time step
            pipe = build_pipeline(f, step_rule=step_rule, time_step=dt, **stages, **options)
        elif pipe.vehicle.values["time_step"] != dt:
            raise InputError(
                f"{where}: time_step={dt:g} differs from the vehicle object's time_step="
                f"{pipe.vehicle.values['time_step']:g}"
            )
    pipe.vehicle.check_dim(f.dim)
    headings = _initial_headings(initial_headings, pipe, n_trials, f.n_robots, where)
    scene = _scene(pipe, f, x, n_steps, lam)
    f = scene.formation
    keys = trial_keys(seed, n_trials) if pipe.draws_random_numbers else np.zeros(n_trials, dtype=np.uint64)

    every = record_every or max(n_steps, 1)
    n_records = n_steps // every + 1 + (n_steps % every != 0)
    compiled = None if scene.active else pipe.compiled()
    _check_memory(
        n_trials,
        n_records,
        n_steps,
        tail,
        f.n_robots,
        f.dim,
        pipe.sensing.memory_bytes(n_trials, f.n_robots, f.dim, _listed_pairs(f) if compiled else None),
    )
    rec_steps = sorted(set(range(0, n_steps + 1, every)) | {0, n_steps})
    if compiled is None:
        _check_numpy_memory(pipe.law, n_trials)
    if compiled is not None:
        from .kernels import check_magnitude

        check_magnitude(
            float(np.abs(x).max(initial=0.0)) + n_steps * float(lam.max(initial=0.0)),
            "positions (initial ones plus n_steps times the step size)",
        )
    label = progress if isinstance(progress, str) else f"{pipe.law.name} {f.name}"
    bar = _progress(n_steps, progress, label)
    try:
        if compiled is not None:
            from .kernels import run_batch

            run = run_batch(
                compiled["law"],
                f,
                x,
                lam,
                n_steps=n_steps,
                rule=compiled["step_rule"],
                record_steps=rec_steps,
                tail=tail,
                progress=None if bar is None else bar.update,
                sensing=compiled["sensing"],
                update_prob=compiled["schedule"],
                keys=keys,
                vehicle=compiled["vehicle"],
                vehicle_state=None
                if compiled["vehicle"] == 0
                else _init_vehicle_state(pipe.vehicle, x, keys, headings),
            )
            arrays = dict(
                headings=run.headings,
                velocities=run.velocities,
                n_saturated=run.n_saturated,
                max_waypoint_lag=run.max_waypoint_lag,
                positions=run.positions,
                step_sizes=run.step_sizes,
                max_error=run.max_error,
                min_distance=run.min_distance,
                path_length=run.path_length,
                n_degenerate=run.n_degenerate,
                failed=run.failed,
                tail_positions=run.tail_positions,
                **_no_scene_stats(n_trials),
            )
        else:
            arrays = _run_numpy(pipe, f, x, lam, keys, n_steps, rec_steps, tail, bar, scene, headings)
    finally:
        if bar is not None:
            bar.close()
    return BatchResult(
        formation=f,
        method=pipe.law.name,
        config=pipe.law.config,
        params={**pipe.params(), "robot_radius": f.robot_radius, **({} if dt is None else {"time_step": dt})},
        tolerance=tolerance,
        window=window,
        stochastic=pipe.is_stochastic,
        moving=pipe.moves_target,
        steps=np.array(rec_steps),
        meta=list(meta) if meta is not None else [{} for _ in range(n_trials)],
        **arrays,
    )


def _initial_headings(value, pipe: Pipeline, n_trials: int, n_robots: int, where: str):
    """``initial_headings`` checked and broadcast to ``(n_trials, n_robots)``, or None."""
    if value is None:
        return None
    vehicle = pipe.vehicle
    if "headings" not in getattr(vehicle, "records", ()):
        raise InputError(
            f"The 'initial_headings' parameter of {where} needs a vehicle with headings (unicycle); "
            f"the vehicle is {vehicle.name!r}"
        )
    if vehicle.values.get("initial_heading") is not None:
        raise InputError(
            f"{where}: give initial_headings (one per robot) or the option initial_heading (one for all), "
            "not both"
        )
    a = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    if a is None or a.shape not in ((n_robots,), (n_trials, n_robots)) or not np.all(np.isfinite(a)):
        shape = (
            "not an array"
            if a is None
            else f"shape {a.shape}" + ("" if np.all(np.isfinite(a)) else ", not finite")
        )
        raise InputError(
            f"The 'initial_headings' parameter of {where} must be finite radians of shape ({n_robots},) "
            f"or ({n_trials}, {n_robots}); got {shape}"
        )
    return np.broadcast_to(a, (n_trials, n_robots)).copy()


def _init_vehicle_state(vehicle, x, keys, headings):
    """The vehicle's state at step 0, with the given headings when there are any."""
    if headings is None:
        return vehicle.init_state(x, keys)
    return vehicle.init_state(x, keys, headings=headings)


@dataclass(frozen=True)
class _Scene:
    """The robots' size, the obstacles and the reference points of a run."""

    formation: Formation
    world: object = None
    reference: np.ndarray | None = None  # (n_steps + 1, dim)
    tracking_gain: float = 0.0

    @property
    def radius(self) -> float:
        return self.formation.robot_radius

    @property
    def active(self) -> bool:
        """Whether the run needs the NumPy loop's per-step collision, obstacle or path work."""
        return self.radius > 0 or self.world is not None or self.reference is not None


def _scene(pipe: Pipeline, f: Formation, x: np.ndarray, n_steps: int, lam=None) -> _Scene:
    """The scene of the safety stage's options, checked against the formation and the starts.

    ``lam`` (the initial step sizes) bounds ``formation_speed``: a reference that moves
    farther per step than every robot can would leave the formation behind.
    """
    safety = pipe.safety
    if not hasattr(safety, "robot_radius"):  # a safety stage of another kind: no scene
        return _Scene(f)
    try:
        f = f.with_robot_radius(safety.robot_radius(f))
    except FormationError as exc:
        raise InputError(str(exc)) from None
    world = safety.world
    if world is not None:
        if world.dim != f.dim:
            raise InputError(f"the world is {world.dim}-D but formation {f.name!r} is {f.dim}-D")
        for t in range(x.shape[0]):
            try:
                world.check_starts(x[t], f.robot_radius)
            except InputError as exc:
                where = f"trial {t}: " if x.shape[0] > 1 else ""
                raise InputError(f"{where}{exc}") from None
    ref = None
    path = safety.path
    speed = float(safety.values["formation_speed"])
    if speed > 0 and path is None:
        raise ParameterError(
            "formation_speed",
            f"safety {safety.name!r}",
            "moves the reference along a path: give {0} too",
            speed,
            noun="option",
            names=("path",),
        )
    if speed > 0 and lam is not None and speed > float(np.max(lam)):
        raise ParameterError(
            "formation_speed",
            f"safety {safety.name!r}",
            f"must be at most the step size {float(np.max(lam)):g}: a robot moves at most its step size "
            "per step, so a faster reference leaves the formation behind",
            speed,
            noun="option",
        )
    if path is not None:
        if path.dim != f.dim:
            raise InputError(f"the path is {path.dim}-D but formation {f.name!r} is {f.dim}-D")
        ref = path.points(n_steps, safety.values["formation_speed"])
    return _Scene(f, world, ref, float(safety.values["tracking_gain"]))


def _no_scene_stats(n_trials: int) -> dict:
    """The scene statistics of a run without radius, obstacles or path."""
    return dict(
        n_collisions=np.zeros(n_trials, dtype=np.int64),
        n_colliding_pairs=np.zeros(n_trials, dtype=np.int64),
        first_collision_step=np.full(n_trials, -1, dtype=np.int64),
        n_obstacle_collisions=np.zeros(n_trials, dtype=np.int64),
        min_obstacle_clearance=np.full(n_trials, np.inf),
        n_filter_stops=np.zeros(n_trials, dtype=np.int64),
        n_filter_active=np.zeros(n_trials, dtype=np.int64),
        n_filter_relaxed=np.zeros(n_trials, dtype=np.int64),
        last_filter_step=np.full(n_trials, -1, dtype=np.int64),
        tracking_error=None,
        motion_shape_error=None,
    )


class _Contacts:
    """Per-step counting of robot-robot and robot-obstacle contacts (metrics.contact_pairs)."""

    def __init__(self, n_trials: int, scene: _Scene):
        self.scene = scene
        self.stats = _no_scene_stats(n_trials)
        n = scene.formation.n_robots
        self.dense = n <= 64
        if self.dense:
            self.iu, self.ju = np.triu_indices(n, 1)
            self.hit = np.zeros((n_trials, len(self.iu)), dtype=bool)
        else:
            self.sets = {}

    def record(self, k: int, x: np.ndarray, min_distance: np.ndarray) -> None:
        from .metrics import contact_pairs, pair_distances

        st, r = self.stats, self.scene.radius
        touched = np.zeros(x.shape[0], dtype=bool)
        if r > 0:
            sel = np.flatnonzero(min_distance < 2.0 * r)
            if sel.size:
                if self.dense:
                    d = pair_distances(x[sel])[:, self.iu, self.ju]
                    hit = d < 2.0 * r
                    st["n_collisions"][sel] += hit.sum(axis=1)
                    self.hit[sel] |= hit
                    touched[sel] = hit.any(axis=1)
                else:
                    n = x.shape[1]
                    for t in sel:
                        i, j = contact_pairs(x[t], r)
                        st["n_collisions"][t] += len(i)
                        self.sets.setdefault(int(t), set()).update((i * n + j).tolist())
                        touched[t] = len(i) > 0
        w = self.scene.world
        if w is not None and w.n_obstacles:
            c = w.clearance(x)  # (n_trials, n_robots)
            inside = c < r
            st["n_obstacle_collisions"] += inside.sum(axis=1)
            touched |= inside.any(axis=1)
            np.minimum(st["min_obstacle_clearance"], (c - r).min(axis=1), out=st["min_obstacle_clearance"])
        first = st["first_collision_step"]
        first[touched & (first < 0)] = k

    def finish(self) -> dict:
        st = self.stats
        if self.dense:
            st["n_colliding_pairs"] = self.hit.sum(axis=1).astype(np.int64)
        else:
            for t, pairs in self.sets.items():
                st["n_colliding_pairs"][t] = len(pairs)
        return st


def _run_numpy(
    pipe: Pipeline,
    f: Formation,
    x,
    lam,
    keys,
    n_steps: int,
    rec_steps,
    tail: int,
    bar,
    scene: _Scene,
    headings=None,
) -> dict:
    """The step loop in NumPy, with each stage's NumPy reference (see the module docstring)."""
    n_trials = x.shape[0]
    contacts = _Contacts(n_trials, scene) if scene.active else None
    ref = scene.reference
    tracking = motion_shape = None
    if ref is not None:
        from .metrics import shape_error

        tracking = np.empty((n_trials, n_steps + 1))
        motion_shape = np.empty((n_trials, n_steps + 1))
    filtering = pipe.safety.name != "none"
    n_stops = np.zeros(n_trials, dtype=np.int64)
    n_relaxed = np.zeros(n_trials, dtype=np.int64)
    n_active = np.zeros(n_trials, dtype=np.int64)
    last_active = np.full(n_trials, -1, dtype=np.int64)
    rec_index = {s: r for r, s in enumerate(rec_steps)}
    positions = np.empty((n_trials, len(rec_steps), f.n_robots, f.dim))
    sizes = np.empty((n_trials, len(rec_steps), f.n_robots))
    max_error = np.empty((n_trials, n_steps + 1))
    min_distance = np.full(n_trials, np.inf)
    path_length = np.zeros((n_trials, f.n_robots))
    n_degenerate = np.zeros(n_trials, dtype=np.int64)
    failed = np.zeros(n_trials, dtype=bool)
    positions[:, 0], sizes[:, 0] = x, lam
    tail_positions = np.empty((n_trials, tail + 1, f.n_robots, f.dim)) if tail else None
    if tail_positions is not None and n_steps == tail:
        tail_positions[:, 0] = x
    vehicle = pipe.vehicle
    state = _init_vehicle_state(vehicle, x, keys, headings)
    records = _vehicle_records(state, len(rec_steps))
    x = state.points
    stepper = Stepper(
        pipe, f, x, lam, keys, world=scene.world, reference=ref, tracking_gain=scene.tracking_gain
    )
    for k in range(n_steps + 1):
        sensed = stepper.sense(x)
        if vehicle.errors_of_bodies:
            max_error[:, k], dmin = true_stats(state.bodies, f)
        else:
            max_error[:, k] = sensed.max_error
            dmin = sensed.min_distance
        np.minimum(min_distance, dmin, out=min_distance)
        if contacts is not None:
            bodies = state.bodies
            contacts.record(k, bodies, dmin if bodies is x else true_stats(bodies, f)[1])
        if ref is not None:
            tracking[:, k] = np.linalg.norm(x.mean(axis=1) - ref[k], axis=-1)
            motion_shape[:, k] = shape_error(x, f.template)
        if k == n_steps:
            break
        n_degenerate += sensed.law.n_degenerate
        move = stepper.move(x, sensed)
        disp = move.displacement
        n_stops += move.stopped
        if move.relaxed is not None:
            n_relaxed += move.relaxed
        n_active += move.changed
        last_active[move.changed] = k
        failed |= move.failed
        state = vehicle.move(state, disp)
        x = state.points
        path_length += state.step_length
        lam = stepper.step_sizes
        r = rec_index.get(k + 1)
        if r is not None:
            positions[:, r], sizes[:, r] = state.bodies, lam
            _record_vehicle(records, r, state)
        if tail_positions is not None and k + 1 >= n_steps - tail:
            tail_positions[:, k + 1 - (n_steps - tail)] = state.bodies
        if bar is not None:
            bar.update(1)
    return dict(
        positions=positions,
        step_sizes=sizes,
        max_error=max_error,
        min_distance=min_distance,
        path_length=path_length,
        n_degenerate=n_degenerate,
        failed=failed,
        tail_positions=tail_positions,
        **records,
        n_saturated=state.n_saturated,
        max_waypoint_lag=state.max_lag,
        **_scene_stats(
            contacts, n_trials, filtering, (n_stops, n_active, last_active, n_relaxed), tracking, motion_shape
        ),
    )


def _vehicle_records(state, n_records: int) -> dict:
    """The recorded ``headings`` and ``velocities`` (None where the model has none), slot 0 set."""
    out = {"headings": None, "velocities": None}
    if state.heading is not None:
        out["headings"] = np.empty((*state.heading.shape[:1], n_records, state.heading.shape[1]))
    if state.velocity is not None:
        out["velocities"] = np.empty((state.velocity.shape[0], n_records, *state.velocity.shape[1:]))
    _record_vehicle(out, 0, state)
    return out


def _record_vehicle(records: dict, r: int, state) -> None:
    """Store the state's headings and velocities in record slot ``r``."""
    if records["headings"] is not None:
        records["headings"][:, r] = state.heading
    if records["velocities"] is not None:
        records["velocities"][:, r] = state.velocity


def _scene_stats(contacts, n_trials: int, filtering: bool, counts, tracking, motion_shape) -> dict:
    """The scene statistics of :func:`_run_numpy`: contacts, filter counts, path errors."""
    out = contacts.finish() if contacts is not None else _no_scene_stats(n_trials)
    if filtering:
        (out["n_filter_stops"], out["n_filter_active"], out["last_filter_step"], out["n_filter_relaxed"]) = (
            counts
        )
    if tracking is not None:
        out["tracking_error"], out["motion_shape_error"] = tracking, motion_shape
    return out


def simulate(
    formation,
    initial_positions,
    *,
    n_steps: int,
    step_size=None,
    method="newton-pairwise",
    seed=None,
    tolerance: float = DEFAULT_TOLERANCE,
    record_every: int | None = 1,
    progress: bool | str = False,
    meta: dict | None = None,
    **options,
) -> Trajectory:
    """Simulate one run of a formation law (paper section II-III).

    Parameters
    ----------
    formation : Formation or str
    initial_positions : array_like, shape (n_robots, dim)
    n_steps, step_size, method, tolerance, record_every, progress
        As in :func:`simulate_batch`; ``step_size`` is a float or ``(n_robots,)``
        (default 0.01).
    seed : None, int or numpy.random.SeedSequence
        The seed of the random conditions; the run is trial 0 of
        ``simulate_batch(..., seed=seed)``.
    meta : dict, optional
        Metadata stored with the trajectory (seed, ...).
    **options
        The other stages (``sensing``, ``safety``, ``vehicle``, ``schedule``,
        ``step_rule``, ``window``), ``initial_headings`` (shape ``(n_robots,)``, radians,
        for unicycles), ``time_step`` and ``speed`` (physical units: seconds per step,
        length per second) and options of any stage, as in :func:`simulate_batch`.

    Returns
    -------
    Trajectory
        ``positions`` has shape ``(n_steps + 1, n_robots, dim)`` when
        ``record_every == 1``.

    Examples
    --------
    >>> import newtonform as nf
    >>> f = nf.get_formation("paper-triangle")
    >>> x0 = nf.random_initial_positions(f, rng=0)
    >>> traj = nf.simulate(f, x0, n_steps=1400, step_rule="adaptive")
    >>> traj.positions.shape
    (1401, 6, 2)
    """
    f = _resolve_formation(formation)
    x0 = check_array(initial_positions, "initial_positions", "simulate", shape=(f.n_robots, f.dim))
    lam = (
        step_size if step_size is None or np.isscalar(step_size) else np.asarray(step_size, dtype=float)[None]
    )
    keys = None if seed is None else trial_keys(seed, 1)
    batch = simulate_batch(
        f,
        x0[None],
        n_steps=n_steps,
        step_size=lam,
        method=method,
        seed=keys,
        tolerance=tolerance,
        record_every=record_every,
        progress=progress,
        meta=[dict(meta or {})],
        **options,
    )
    return batch.trajectory(0)


def _check_reach(x: np.ndarray, lam: np.ndarray, n_steps: int, where: str) -> None:
    """Refuse starts or step sizes whose positions could leave the range the laws compute in.

    A robot moves at most ``step_size`` per step, so after ``n_steps`` its coordinates
    are below ``max |x0| + n_steps * max step_size``; that must stay within
    :data:`MAX_COORDINATE`, where the pair formulas still fit in float64.
    """
    start = float(np.abs(x).max()) if x.size else 0.0
    if start > MAX_COORDINATE:
        raise InputError(
            f"The 'initial_positions' parameter of {where} must have coordinates of magnitude at most "
            f"{MAX_COORDINATE:g} (beyond it the laws overflow). Got {start:g} instead."
        )
    reach = start + n_steps * float(lam.max())
    if reach > MAX_COORDINATE:
        raise InputError(
            f"The 'step_size' parameter of {where} is too large: {float(lam.max()):g} x {n_steps} steps "
            f"could carry robots to {reach:g}, beyond the limit {MAX_COORDINATE:g} on coordinates "
            "(beyond it the laws overflow); use a smaller step size or fewer steps"
        )


def _step_size_from_speed(step_size, speed, dt, where: str):
    """``step_size``, or ``speed * dt`` (``speed`` needs ``time_step``); default 0.01."""
    if speed is None:
        return 0.01 if step_size is None else step_size
    if dt is None:
        raise InputError(f"The 'speed' parameter of {where} needs time_step (the time of one step).")
    if step_size is not None:
        raise InputError(f"{where}: give step_size (length per step) or speed (length per time), not both")
    if np.isscalar(speed):
        return check_float(speed, "speed", where, low=0.0, low_open=True) * dt
    return np.asarray(speed, dtype=float) * dt


def _step_sizes(step_size, n_trials: int, n_robots: int, where: str) -> np.ndarray:
    if np.isscalar(step_size):
        lam = check_float(step_size, "step_size", where, low=0.0, low_open=True)
        return np.full((n_trials, n_robots), lam)
    arr = np.asarray(step_size, dtype=float)
    try:
        arr = np.broadcast_to(arr, (n_trials, n_robots)).copy()
    except ValueError:
        raise InputError(
            f"The 'step_size' parameter of {where} must be a float or have shape ({n_robots},) "
            f"or ({n_trials}, {n_robots}). Got shape {arr.shape} instead."
        ) from None
    if not np.all(np.isfinite(arr) & (arr > 0)):
        raise InputError(
            f"The 'step_size' parameter of {where} must be finite and > 0 for every robot. "
            f"Got {float(arr[~(np.isfinite(arr) & (arr > 0))][0])!r}."
        )
    return arr


def _progress(total: int, enabled, desc: str):
    """A tqdm bar on stderr labelled ``desc``, or None (not ``enabled``, or nothing to do)."""
    if not enabled or total == 0:
        return None
    import sys

    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="step", leave=False, file=sys.stderr)


def _listed_pairs(f: Formation) -> int | None:
    """Ordered pairs the compiled engine lists for ``f`` (a sparse graph), else None (dense rows)."""
    from .kernels._formation import formation_arrays

    farr = formation_arrays(f)
    return len(farr.indices) if farr.sparse else None


def _check_numpy_memory(law, n_trials: int) -> None:
    """Refuse up front a run of the NumPy loop whose step temporaries would not fit in memory."""
    from ._memory import check_fits

    n = law.formation.n_robots
    check_fits(
        law.numpy_step_bytes(n_trials),
        f"{law.name} with {n} robots runs in NumPy with {n} x {n} pair arrays per trial "
        f"({n_trials} trial(s)) and",
        "use fewer robots, or a law with a compiled kernel (newton-pairwise, gradient-squared, "
        "gradient-distance, consensus) and no robot radius, world or path",
    )


def _check_memory(
    n_trials: int, n_records: int, n_steps: int, tail: int, n_robots: int, dim: int, extra: int = 0
) -> None:
    """Refuse a run whose recorded arrays and sensing state would not fit in the available memory."""
    need = extra + 8 * n_trials * (
        n_records * n_robots * (dim + 1) + (n_steps + 1) + (tail + 1 if tail else 0) * n_robots * dim
    )
    have = _available_memory()
    if have is None:  # pragma: no cover
        return
    if need > have:
        raise InputError(
            f"this run needs {need / 1e9:.3g} GB ({n_trials} trial(s) x {n_records} recorded step(s) x "
            f"{n_robots} robots, plus the error of each of {n_steps + 1} steps"
            f"{f' and {extra / 1e9:.3g} GB of sensing state' if extra else ''}) but "
            f"{have / 1e9:.3g} GB are available: record fewer steps (record_every) or simulate fewer "
            "steps, trials or robots"
        )
