"""The streaming API: one step at a time, driven by measured positions.

The paper's points are waypoints that each vehicle's own low-level controller must
reach (section IV). :class:`FormationController` runs the step pipeline of
:func:`newtonform.simulate` (sensing -> law -> safety -> step rule -> schedule) one
step at a time, so that real robots or another simulator close the loop::

    ctrl = FormationController("paper-triangle", step_size=0.01, step_rule="adaptive")
    x = measure()                      # (n_robots, dim), from the robots
    while not ctrl.converged:
        waypoints = ctrl.step(x)       # (n_robots, dim)
        send(waypoints)                # the robots drive there
        x = measure()

The controller keeps the step counter, the step sizes ``lambda_i(k)`` and the sensing
state (delayed, lost or noisy knowledge) inside. Fed back its own waypoints, it
reproduces :func:`newtonform.simulate` with the same options and seed: bit for bit
where ``simulate`` runs in NumPy, to rounding where it runs compiled. The same loop
is offered as a generator (:meth:`FormationController.run`, measured positions go in
through ``send``) and as a callback driver (:func:`drive`).
"""

from __future__ import annotations

from collections.abc import Callable, Generator

import numpy as np

from ._rng import trial_keys
from ._tolerances import DEFAULT_TOLERANCE
from ._validation import check_array, check_float, check_int
from .exceptions import InputError
from .pipeline import build_pipeline
from .simulation import DEFAULT_WINDOW, _check_reach, _resolve_formation, _scene, _step_sizes
from .stepping import Stepper
from .trajectory import BatchResult, Trajectory

__all__ = ["FormationController", "drive"]


class FormationController:
    """The step pipeline of :func:`newtonform.simulate`, one step per call of :meth:`step`.

    Parameters
    ----------
    formation : Formation or str
        The formation, or a built-in name.
    step_size : float or array_like, shape (n_robots,) or (n_trials, n_robots)
        Initial ``lambda_i > 0`` (eq. 15), default 0.01.
    method, sensing, safety, schedule, step_rule : str or Stage, optional
        The stages, as in :func:`newtonform.simulate_batch`. The vehicle is whatever
        follows the waypoints (real robots, another simulator), so there is no
        vehicle stage.
    seed : None, int or numpy.random.SeedSequence
        The seed of the random conditions (noise, lost messages, asynchronous
        updates); trial ``t`` uses the key of trial ``t`` of
        ``simulate_batch(..., seed=seed)``.
    n_trials : int, optional
        Without it, positions are one configuration ``(n_robots, dim)``; with it, a
        batch ``(n_trials, n_robots, dim)``.
    n_steps : int, optional
        Needed with a reference path (``safety`` option ``path``): the path's points
        are laid out over ``n_steps`` steps, and the controller refuses more.
    tolerance : float, default 0.05
        Convergence tolerance on the max pair error.
    window : int, default 100
        With noisy sensing, the max pair error must stay below ``tolerance`` for this
        many consecutive steps to count as converged (1 step otherwise).
    record : bool, default True
        Keep every step's positions and step sizes, for :meth:`trajectory`.
    time_step : float, optional
        The time of one step (e.g. 0.033 s on the Robotarium), for :meth:`commands`: a
        move of ``lambda_i`` per step is a speed of ``lambda_i / time_step``.
    limits : newtonform.vehicles.limits.CommandLimits, optional
        Speed, turn-rate and wheel-speed limits of unicycle robots, and how a wheel
        limit is met (``wheel_limit="clip-each"``: each wheel clipped on its own, as the
        Robotarium does; ``"scale-both"``: both scaled by one factor, keeping the
        direction), for :meth:`commands`; ``CommandLimits.robotarium()`` gives the
        Robotarium's. Default: no limits.
    **options
        Options of any stage (``weighting``, ``noise_std``, ``delay_steps``,
        ``update_prob``, ...).

    Attributes
    ----------
    k : int
        Steps taken so far.
    step_sizes : ndarray, shape (n_robots,) or (n_trials, n_robots)
        ``lambda_i`` of the next step.
    max_error : float or ndarray, shape (n_trials,)
        Max pair error of the positions last given to :meth:`step` (NaN before).
    converged : bool or ndarray of bool, shape (n_trials,)
    n_filter_stops, n_filter_active, last_filter_step : int or ndarray of int, shape (n_trials,)
        Steps so far where the safety filter stopped the robots / changed a move, and
        the last such step (-1 before any), counted as :func:`newtonform.simulate` counts
        them (0 and -1 without a filter).
    pipeline : newtonform.pipeline.Pipeline
    """

    def __init__(
        self,
        formation,
        *,
        step_size=0.01,
        method="newton-pairwise",
        sensing=None,
        safety=None,
        schedule=None,
        step_rule=None,
        seed=None,
        n_trials: int | None = None,
        n_steps: int | None = None,
        tolerance: float = DEFAULT_TOLERANCE,
        window: int = DEFAULT_WINDOW,
        record: bool = True,
        time_step: float | None = None,
        limits=None,
        **options,
    ):
        where = "FormationController"
        from .vehicles.limits import CommandLimits

        self.time_step = (
            None if time_step is None else check_float(time_step, "time_step", where, low=0.0, low_open=True)
        )
        if limits is not None and not isinstance(limits, CommandLimits):
            raise InputError(f"{where}: limits must be a CommandLimits; got {type(limits).__name__}")
        self.limits = CommandLimits() if limits is None else limits
        self._f = _resolve_formation(formation)
        self._batch = n_trials is not None
        self._n_trials = 1 if n_trials is None else check_int(n_trials, "n_trials", where, low=1)
        self._n_steps = None if n_steps is None else check_int(n_steps, "n_steps", where, low=0)
        self.tolerance = check_float(tolerance, "tolerance", where, low=0.0, low_open=True)
        self.window = check_int(window, "window", where, low=1)
        lam = step_size
        if not np.isscalar(lam) and not self._batch:
            lam = np.asarray(lam, dtype=float)[None]
        self._lam0 = _step_sizes(lam, self._n_trials, self._f.n_robots, where)
        self.pipeline = build_pipeline(
            self._f,
            method=method,
            sensing=sensing,
            safety=safety,
            schedule=schedule,
            step_rule=step_rule,
            **options,
        )
        pipe = self.pipeline
        random = pipe.sensing.needs_knowledge or not pipe.schedule.is_synchronous
        self._keys = trial_keys(seed, self._n_trials) if random else np.zeros(self._n_trials, dtype=np.uint64)
        self._record = bool(record)
        self._stepper: Stepper | None = None
        self._last_error = np.full(self._n_trials, np.nan)
        self._below = np.zeros(self._n_trials, dtype=np.int64)
        self._before: tuple = (self._below, None)
        self._observed: tuple | None = None  # (k, state before) of an observe() a step may replace
        self._last: tuple | None = None  # (positions, waypoints, moves) of the last step
        self._history: dict[str, list] = {"positions": [], "step_sizes": [], "max_error": []}
        self._min_distance = np.full(self._n_trials, np.inf)
        self._path_length = np.zeros((self._n_trials, self._f.n_robots))
        self._n_degenerate = np.zeros(self._n_trials, dtype=np.int64)
        self._failed = np.zeros(self._n_trials, dtype=bool)
        self._filter_stops = np.zeros(self._n_trials, dtype=np.int64)
        self._filter_active = np.zeros(self._n_trials, dtype=np.int64)
        self._last_filter = np.full(self._n_trials, -1, dtype=np.int64)

    # ---------------------------------------------------------------- state
    @property
    def formation(self):
        """The formation (with the run's robot radius once the first step ran)."""
        return self._f

    @property
    def k(self) -> int:
        return 0 if self._stepper is None else self._stepper.k

    @property
    def step_sizes(self) -> np.ndarray:
        lam = self._lam0 if self._stepper is None else self._stepper.step_sizes
        return lam if self._batch else lam[0]

    @property
    def max_error(self):
        return self._last_error.copy() if self._batch else float(self._last_error[0])

    @property
    def n_filter_stops(self):
        return self._filter_stops.copy() if self._batch else int(self._filter_stops[0])

    @property
    def n_filter_active(self):
        return self._filter_active.copy() if self._batch else int(self._filter_active[0])

    @property
    def last_filter_step(self):
        return self._last_filter.copy() if self._batch else int(self._last_filter[0])

    @property
    def converged(self):
        need = self.window if self.pipeline.needs_window else 1
        ok = (self._below >= need) & ~self._failed
        return ok if self._batch else bool(ok[0])

    # ---------------------------------------------------------------- stepping
    def _positions(self, measured, what: str) -> np.ndarray:
        f = self._f
        shape = (self._n_trials, f.n_robots, f.dim) if self._batch else (f.n_robots, f.dim)
        x = check_array(measured, what, "FormationController.step", shape=shape)
        return np.array(x if self._batch else x[None], dtype=float)

    def _start(self, x: np.ndarray) -> None:
        pipe = self.pipeline
        if getattr(pipe.safety, "path", None) is not None and self._n_steps is None:
            raise InputError("a reference path (safety option 'path') needs n_steps in FormationController")
        scene = _scene(pipe, self._f, x, self._n_steps or 0, self._lam0)
        self._f = scene.formation
        if self._n_steps is not None:
            _check_reach(x, self._lam0, self._n_steps, "FormationController")
        self._stepper = Stepper(
            pipe,
            self._f,
            x,
            self._lam0.copy(),
            self._keys,
            world=scene.world,
            reference=scene.reference,
            tracking_gain=scene.tracking_gain,
        )

    def observe(self, measured) -> None:
        """Record measured positions without taking a step (e.g. the robots' final positions).

        ``measured`` has the shape of :meth:`step`'s argument. They count toward
        :attr:`max_error`, :attr:`converged` and :meth:`trajectory` as the positions of
        step :attr:`k`; a following :meth:`step` replaces them with its own.
        """
        from .stepping import true_stats

        x = self._positions(measured, "measured_positions")
        if self._stepper is None:
            self._start(x)
        err, dmin = true_stats(x, self._f)
        self._note(x, err, dmin)
        self._observed = (self.k, *self._before)

    def _note(self, x, err, dmin) -> None:
        """Record step ``k``'s measured positions and their errors (replacing an :meth:`observe`)."""
        if self._observed is not None and self._observed[0] == self.k:
            for values in self._history.values():
                if values:
                    values.pop()
            _, self._below, self._path_length = self._observed
        self._observed = None
        self._before = (self._below.copy(), self._path_length.copy())
        self._last_error = np.asarray(err, dtype=float).copy()
        self._below = np.where(self._last_error <= self.tolerance, self._below + 1, 0)
        np.minimum(self._min_distance, dmin, out=self._min_distance)
        if self._last is not None:  # the distance travelled since the last step's positions
            prev, waypoints, moves = self._last
            if not np.array_equal(x, waypoints):  # measured elsewhere than the waypoints
                moves = x - prev
            self._path_length = self._path_length + np.sqrt(np.einsum("tik,tik->ti", moves, moves))
        if self._record:
            self._history["positions"].append(x.copy())
            self._history["step_sizes"].append(self._stepper.step_sizes.copy())
            self._history["max_error"].append(self._last_error.copy())

    def step(self, measured_positions) -> np.ndarray:
        """One step of the pipeline from the measured positions; returns the waypoints.

        Parameters
        ----------
        measured_positions : array_like, shape (n_robots, dim) or (n_trials, n_robots, dim)
            Where the robots are at step :attr:`k` (the batch shape with ``n_trials``).

        Returns
        -------
        ndarray, same shape
            Each robot's waypoint for step ``k + 1``: its position plus its move
            (a move is at most ``lambda_i`` long).

        Raises
        ------
        InputError
            Positions of the wrong shape or not finite, or more than ``n_steps`` steps.
        """
        x = self._positions(measured_positions, "measured_positions")
        if self._stepper is None:
            self._start(x)
        if self._n_steps is not None and self.k >= self._n_steps:
            raise InputError(f"FormationController was built for n_steps={self._n_steps} and has taken them")
        st = self._stepper
        sensed = st.sense(x)
        self._note(x, sensed.max_error, sensed.min_distance)
        self._n_degenerate += sensed.law.n_degenerate
        k = st.k
        move = st.move(x, sensed)
        self._failed |= move.failed
        if self.pipeline.safety.name != "none":  # as simulate: no counts without a filter
            self._filter_stops += move.stopped
            self._filter_active += move.changed
            self._last_filter[move.changed] = k
        disp = move.displacement
        waypoints = x + disp
        self._last = (x, waypoints, disp)
        return waypoints if self._batch else waypoints[0]

    def commands(self, poses):
        """One step for unicycle robots at ``poses``: their limited commands ``(v, omega)``.

        The law runs on the robots' look-ahead points ``c + l [cos theta, sin theta]``
        (``l = limits.look_ahead``); the move it asks of each point becomes the velocity
        ``move / time_step``, the commands that give the point that velocity (the
        Robotarium's projection map), limited by :attr:`limits`. Needs ``time_step``.

        Parameters
        ----------
        poses : array_like, shape (n_robots, 3) or (n_trials, n_robots, 3)
            Each robot's centre and heading ``(x, y, theta)``.

        Returns
        -------
        speed, turn_rate : ndarray, shape (n_robots,) or (n_trials, n_robots)
            ``v`` (length per time) and ``omega`` (rad per time), within the limits.
        saturated : ndarray of bool, same shape
            Where a limit changed the commands.
        """
        from .vehicles.limits import unicycle_commands
        from .vehicles.transforms import look_ahead_point

        if self.time_step is None:
            raise InputError("FormationController.commands needs time_step (the time of one step)")
        f = self._f
        if f.dim != 2:
            raise InputError(f"FormationController.commands drives planar robots; the formation is {f.dim}-D")
        shape = (self._n_trials, f.n_robots, 3) if self._batch else (f.n_robots, 3)
        p = check_array(poses, "poses", "FormationController.commands", shape=shape)
        points = look_ahead_point(p[..., :2], p[..., 2], self.limits.look_ahead)
        waypoints = self.step(points)
        return unicycle_commands(p, waypoints, self.time_step, self.limits)

    def run(self, initial_positions, n_steps: int | None = None) -> Generator[np.ndarray, object, None]:
        """A generator of waypoints; send it the measured positions of each step.

        ``gen = ctrl.run(x0)``; ``w = next(gen)`` gives the first waypoints;
        ``w = gen.send(x)`` gives the next ones from the measured positions ``x``
        (sending None, or calling ``next``, feeds back the waypoints themselves). The
        generator stops after ``n_steps`` steps (default: never).
        """
        if n_steps is not None:
            n_steps = check_int(n_steps, "n_steps", "FormationController.run", low=0)
        x = initial_positions
        taken = 0
        while n_steps is None or taken < n_steps:
            w = self.step(x)
            taken += 1
            measured = yield w
            x = w if measured is None else measured

    # ---------------------------------------------------------------- results
    def trajectory(self, *, meta: dict | None = None, trial: int = 0) -> Trajectory:
        """The recorded run as a :class:`~newtonform.Trajectory` (steps ``0..k`` that were measured).

        Positions are the measured ones, and ``path_length`` the distance between
        consecutive measured positions (the moves themselves where the robots were measured
        exactly on their waypoints, as in :func:`newtonform.simulate`). Needs
        ``record=True`` and at least one step.
        """
        h = self._history
        if not self._record or not h["positions"]:
            raise InputError("FormationController has no recorded steps (record=False or no step taken)")
        pos = np.stack(h["positions"], axis=1)  # (n_trials, n_records, n, dim)
        n_rec = pos.shape[1]
        pipe = self.pipeline
        batch = BatchResult(
            formation=self._f,
            method=pipe.law.name,
            config=pipe.law.config,
            params={**pipe.params(), "robot_radius": self._f.robot_radius},
            tolerance=self.tolerance,
            window=self.window,
            stochastic=pipe.is_stochastic,
            moving=pipe.moves_target,
            steps=np.arange(n_rec),
            positions=pos,
            step_sizes=np.stack(h["step_sizes"], axis=1),
            max_error=np.stack(h["max_error"], axis=1),
            min_distance=self._min_distance.copy(),
            path_length=self._path_length.copy(),
            n_degenerate=self._n_degenerate.copy(),
            failed=self._failed.copy(),
            n_filter_stops=self._filter_stops.copy(),
            n_filter_active=self._filter_active.copy(),
            last_filter_step=self._last_filter.copy(),
            meta=[dict(meta or {}) for _ in range(self._n_trials)],
        )
        return batch.trajectory(check_int(trial, "trial", "FormationController.trajectory", low=0))


def drive(
    controller: FormationController,
    measure: Callable[[], np.ndarray],
    command: Callable[[np.ndarray], object],
    *,
    n_steps: int,
    stop_when_converged: bool = True,
) -> int:
    """Close the loop with callbacks: ``command(ctrl.step(measure()))`` up to ``n_steps`` times.

    Parameters
    ----------
    controller : FormationController
    measure : callable () -> array, shape (n_robots, dim)
        The robots' current positions.
    command : callable (waypoints) -> None
        Sends the waypoints ``(n_robots, dim)`` to the robots and lets them move.
    n_steps : int
    stop_when_converged : bool, default True
        Stop once :attr:`FormationController.converged` (all trials, for a batch).

    Returns
    -------
    int
        The steps taken. The final positions are measured once more and recorded
        (:meth:`FormationController.observe`).
    """
    n_steps = check_int(n_steps, "n_steps", "drive", low=0)
    taken = 0
    for _ in range(n_steps):
        x = measure()
        controller.observe(x)
        if stop_when_converged and np.all(controller.converged):
            return taken
        command(controller.step(x))
        taken += 1
    controller.observe(measure())
    return taken
