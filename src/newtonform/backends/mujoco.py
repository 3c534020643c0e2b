"""MuJoCo backend: the formation laws drive rigid planar robots with contacts, headless.

Each robot is one body on two slide joints (world ``x`` and ``y``) and a hinge (its
heading), with a cylinder of radius ``robot_radius``; gravity is off and there is no
floor, so the only forces are the actuators' and the contacts'. Contacts between
robots and with the obstacles of a :class:`~newtonform.world.World` (circles as
cylinders, convex polygons as prisms, boxes as boxes) are on. Two bases
(:data:`BASES`):

``holonomic``
    velocity servos on the two slides and the hinge: the robot follows any planar
    velocity (its heading is servoed to a zero turn rate).
``unicycle``
    velocity servos on the robot's own frame (a site): forward speed ``v``, lateral
    speed servoed to zero (no slip, a stiff damper) and turn rate ``omega`` on the
    hinge. The law drives the look-ahead point ``p + l [cos theta, sin theta]``
    (:func:`newtonform.vehicles.transforms.si_to_unicycle`).

Every servo is a first-order lag ``m dv/dt = kv (u - v)`` with the time constant
``servo_time = m / kv`` (the hinge's ``kv`` is scaled by its inertia, so all axes
share it). Under MuJoCo's ``implicitfast`` integrator with time step ``h`` a
command ``u`` applied from rest gives, after ``N`` steps,

    v_N = u (1 - r^N),   x_N = u N h - u servo_time (1 - r^N),   r = 1 / (1 + h / servo_time),

so a robot lags a kinematic one by at most ``|u| servo_time`` (:func:`servo_lag`).

One control step (:func:`run_mujoco`): the controller maps the measured positions
``(n_robots, 2)`` (the look-ahead points for unicycles) to the next waypoints; each
waypoint becomes the velocity ``(waypoint - position) / control_period`` (unicycles:
``(v, omega)`` of that velocity at the look-ahead point), held while the physics takes
``control_period / timestep`` steps.

Shapes: positions and velocities ``(n_robots, 2)``; headings, speeds and turn rates
``(n_robots,)``; histories add a leading ``n_steps + 1`` axis.
"""

from __future__ import annotations

import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from .._validation import check_float, check_int
from ..exceptions import InputError
from ..trajectory import Trajectory
from .mujoco_model import (
    BASES,
    DEFAULT_SERVO_TIME,
    DEFAULT_TIMESTEP,
    LATERAL_GAIN_RATIO,
    ROBOT_MASS,
    MujocoScene,
    _check_xy,
    import_mujoco,
    model_xml,
    servo_lag,
)

__all__ = [
    "BASES",
    "DEFAULT_TIMESTEP",
    "DEFAULT_CONTROL_PERIOD",
    "DEFAULT_SERVO_TIME",
    "DEFAULT_ROBOT_RADIUS",
    "ROBOT_MASS",
    "LATERAL_GAIN_RATIO",
    "import_mujoco",
    "model_xml",
    "servo_lag",
    "MujocoScene",
    "MujocoTrajectory",
    "run_mujoco",
]

#: Time between two law steps in seconds: a law step of length ``lambda`` becomes the speed
#: ``lambda / control_period`` (0.1 m/s for the paper's ``lambda = 0.01``).
DEFAULT_CONTROL_PERIOD = 0.1
#: Robot radius when neither the call nor the formation gives one (MuJoCo needs a body).
DEFAULT_ROBOT_RADIUS = 0.25


@dataclass(repr=False)  # Trajectory's one-line repr
class MujocoTrajectory(Trajectory):
    """A :class:`~newtonform.trajectory.Trajectory` run in MuJoCo, with what only physics knows.

    ``positions`` are the robots' centres (the bodies: metrics, collisions and
    animations use them); ``max_error`` their pair errors.

    Attributes
    ----------
    headings : ndarray, shape (n_steps + 1, n_robots)
        Heading of each robot at each control step (radians).
    control_points : ndarray, shape (n_steps + 1, n_robots, 2)
        The points the law drove: the centres (holonomic) or the look-ahead points (unicycle).
    control_max_error : ndarray, shape (n_steps + 1,)
        Max pair error of ``control_points``.
    base : str
    n_robot_contacts, n_obstacle_contacts : int
        MuJoCo contacts (robot-robot, robot-obstacle) summed over the physics steps.
    max_penetration : float
        Deepest MuJoCo contact over the run (0 without contacts).
    physics_seconds, law_seconds, setup_seconds, loop_seconds : float
        Wall time spent in the physics steps, in the controller, in building the model and
        in the whole control loop (physics, controller and the driver's own work).
    scene : MujocoScene
        The model and its final state (what :func:`~newtonform.backends.mujoco_render.render_frames`
        replays).
    """

    headings: np.ndarray | None = None
    control_points: np.ndarray | None = None
    control_max_error: np.ndarray | None = None
    base: str = "holonomic"
    n_robot_contacts: int = 0
    n_obstacle_contacts: int = 0
    max_penetration: float = 0.0
    physics_seconds: float = 0.0
    law_seconds: float = 0.0
    setup_seconds: float = 0.0
    loop_seconds: float = 0.0
    scene: MujocoScene | None = field(default=None, repr=False)

    def driven(self) -> Trajectory:
        """The points the law drove as a plain :class:`Trajectory` (status and errors of the law).

        For unicycles these are the look-ahead points, whose formation the law reaches
        while the centres sit ``look_ahead`` behind them; for holonomic robots the
        centres (or their stopping points with ``compensate_lag``). The headings and the
        safety filter's counters are the run's.
        """
        from ..metrics import closest_approach, path_lengths

        pts = self.control_points
        return Trajectory(
            formation=self.formation,
            method=self.method,
            config=dict(self.config),
            steps=self.steps,
            positions=pts,
            step_sizes=self.step_sizes,
            max_error=self.control_max_error,
            tolerance=self.tolerance,
            params=dict(self.params),
            min_distance=float(closest_approach(pts)) if pts.shape[1] > 1 else float("inf"),
            path_length=path_lengths(pts),
            window=self.window,
            meta=dict(self.meta),
            headings=self.headings,
            n_filter_stops=self.n_filter_stops,
            n_filter_active=self.n_filter_active,
            last_filter_step=self.last_filter_step,
        )

    def summary(self) -> dict:
        """:meth:`Trajectory.summary` plus the MuJoCo columns."""
        return {
            **super().summary(),
            "backend": "mujoco",
            "base": self.base,
            "n_robot_contacts": self.n_robot_contacts,
            "n_obstacle_contacts": self.n_obstacle_contacts,
            "max_penetration": self.max_penetration,
            "control_final_max_error": float(self.control_max_error[-1]),
        }


@contextmanager
def _one_numba_thread():
    """Run the block with one numba thread (the compiled laws would otherwise use every core)."""
    import sys

    numba = sys.modules.get("numba")
    if numba is None:
        yield
        return
    n = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(n)


def _max_errors(points: np.ndarray, formation) -> np.ndarray:
    from ..metrics import pair_distances

    err = np.abs(pair_distances(points) - np.asarray(formation.distances))
    return np.where(formation.adjacency, err, 0.0).max(axis=(-1, -2))


def _filter_counts(controller) -> dict:
    """The safety filter's counters of a :class:`~newtonform.stream.FormationController` (none for others)."""
    names = ("n_filter_stops", "n_filter_active", "last_filter_step")
    if not all(isinstance(getattr(controller, k, None), int) for k in names):
        return {}
    return {k: int(getattr(controller, k)) for k in names}


def _path_extent(controller, formation, n_steps: int, look_ahead: float):
    """Where the reference path of the controller's pipeline takes the robots: ``(n_points, 2)`` or None.

    The path's points over the run, each widened by the formation's reach around its
    centroid (and a unicycle's look-ahead, the centres sitting that far behind the points).
    """
    safety = getattr(getattr(controller, "pipeline", None), "safety", None)
    path = getattr(safety, "path", None)
    if path is None or getattr(path, "dim", None) != 2:
        return None
    ref = np.asarray(path.points(n_steps, float(safety.values["formation_speed"])), dtype=float)
    t = np.asarray(formation.template, dtype=float)
    reach = float(np.linalg.norm(t - t.mean(axis=0), axis=1).max()) + look_ahead
    return np.concatenate([ref - reach, ref + reach])


def _scene_counts(positions: np.ndarray, radius: float, world) -> dict:
    """Geometric contacts of the recorded centres ``(n_records, n, 2)``, as :mod:`newtonform.metrics`."""
    from ..metrics import pair_distances

    n = positions.shape[1]
    iu, ju = np.triu_indices(n, 1)
    out = dict(n_collisions=0, n_colliding_pairs=0, first_collision_step=-1)
    touched = np.zeros(positions.shape[0], dtype=bool)
    if n > 1:
        hit = np.stack([pair_distances(x)[iu, ju] < 2.0 * radius for x in positions])
        out["n_collisions"] = int(hit.sum())
        out["n_colliding_pairs"] = int(hit.any(axis=0).sum())
        touched |= hit.any(axis=1)
    out["n_obstacle_collisions"] = 0
    out["min_obstacle_clearance"] = float("inf")
    if world is not None and world.n_obstacles:
        c = world.clearance(positions)
        out["n_obstacle_collisions"] = int((c < radius).sum())
        out["min_obstacle_clearance"] = float((c - radius).min())
        touched |= (c < radius).any(axis=1)
    if touched.any():
        out["first_collision_step"] = int(np.argmax(touched))
    return out


def run_mujoco(
    formation,
    initial_positions,
    *,
    n_steps: int,
    controller=None,
    base: str = "holonomic",
    control_period: float = DEFAULT_CONTROL_PERIOD,
    timestep: float = DEFAULT_TIMESTEP,
    servo_time: float = DEFAULT_SERVO_TIME,
    robot_radius: float | None = None,
    world=None,
    headings=None,
    look_ahead: float | None = None,
    compensate_lag: bool = False,
    step_size: float = 0.01,
    tolerance: float | None = None,
    window: int | None = None,
    **pipeline,
) -> MujocoTrajectory:
    """Drive a formation of MuJoCo robots with a formation law for ``n_steps`` control steps.

    Parameters
    ----------
    formation : Formation or str
        2-D.
    initial_positions : (n_robots, 2)
        Start positions of the robots' centres.
    n_steps : int
        Control (law) steps; the physics takes ``control_period / timestep`` steps per law step.
    controller : callable or FormationController, optional
        ``positions (n_robots, 2) -> waypoints (n_robots, 2)`` (a callable, or an object
        with that ``step`` method), called once per control step with the measured
        points (centres, or look-ahead points for unicycles).
        Default: a :class:`newtonform.stream.FormationController` of ``formation``
        with ``step_size``, ``world`` and the ``**pipeline`` keywords: the whole step
        pipeline (sensing, law, safety, step rule, schedule). Its robot radius is
        ``robot_radius``, and ``robot_radius + look_ahead`` for unicycles (the disc
        around the driven point that holds the body), so a safety filter keeps the
        bodies apart.
    base : ``"holonomic"`` or ``"unicycle"``
    control_period, timestep, servo_time : float
        Seconds; ``control_period`` must be a whole number of physics steps.
    robot_radius : float, optional
        Default the formation's, else :data:`DEFAULT_ROBOT_RADIUS`.
    world : World or str, optional
        A 2-D world (or world file); its obstacles are static geoms.
    headings : (n_robots,), optional
        Start headings, default 0.
    look_ahead : float, optional
        Unicycles: distance ``l`` of the driven point ahead of the centre, default
        ``2 robot_radius`` (a point outside the body).
    compensate_lag : bool
        Holonomic robots: the controller sees each robot's stopping point
        ``centre + servo_time * velocity`` (where it would halt under a zero command)
        instead of its centre. The stopping point of a first-order servo integrates the
        command exactly, ``s(k + 1) = s(k) + timestep * u`` (module docstring), so
        without contacts the driven points are exactly the single-integrator model of
        :func:`newtonform.simulate` and the centres trail them by ``servo_time * |velocity|``.
    step_size : float or array_like
        The law's initial ``lambda_i`` (default controller only).
    tolerance, window : optional
        Convergence test of the result, as :func:`newtonform.simulate`.
    **pipeline
        Stage names (``method``, ``sensing``, ``safety``, ``schedule``, ``step_rule``),
        any stage's options and ``seed``, as for :func:`newtonform.simulate` (default
        controller only; there is no ``vehicle``: the bodies are the vehicles).

    Returns
    -------
    MujocoTrajectory
        ``positions`` ``(n_steps + 1, n_robots, 2)`` of the centres after each control step.
    """
    from .._tolerances import DEFAULT_TOLERANCE
    from ..simulation import DEFAULT_WINDOW, _resolve_formation, _resolve_world

    where = "run_mujoco"
    f = _resolve_formation(formation)
    if f.dim != 2:
        raise InputError(f"the MuJoCo backend is planar: formation {f.name!r} is {f.dim}-D, it needs 2-D")
    n_steps = check_int(n_steps, "n_steps", where, low=0)
    if base not in BASES:
        raise InputError(f"The 'base' parameter of {where} must be one of {', '.join(BASES)}. Got {base!r}.")
    period = check_float(control_period, "control_period", where, low=0.0, low_open=True)
    h = check_float(timestep, "timestep", where, low=0.0, low_open=True)
    n_sub = round(period / h)
    if n_sub < 1 or not math.isclose(n_sub * h, period, rel_tol=1e-9):
        raise InputError(
            f"{where}: control_period {period!r} must be a whole number of physics steps of {h!r} s"
        )
    radius = float(f.robot_radius or DEFAULT_ROBOT_RADIUS) if robot_radius is None else robot_radius
    radius = check_float(radius, "robot_radius", where, low=0.0, low_open=True)
    f = f.with_robot_radius(radius)
    w = _resolve_world(world, 2)
    x0 = _check_xy(initial_positions, where, "initial_positions")
    if x0.shape[0] != f.n_robots:
        raise InputError(f"{where}: initial_positions has {x0.shape[0]} robots, formation has {f.n_robots}")
    if w is not None:
        w.check_starts(x0, radius)
    ell = 2.0 * radius if look_ahead is None else look_ahead
    ell = check_float(ell, "look_ahead", where, low=0.0, low_open=True)
    if compensate_lag and base != "holonomic":
        raise InputError(
            f"{where}: compensate_lag is for holonomic robots (a unicycle drives its look-ahead point)"
        )
    if "vehicle" in pipeline:
        raise InputError(f"{where}: the MuJoCo bodies are the vehicles; there is no vehicle stage to choose")
    if controller is None:
        from ..stream import FormationController

        # a unicycle's body lies within look_ahead of its driven point: a disc of radius
        # robot_radius + look_ahead around the point covers it (what the safety stage keeps apart)
        guard = radius + ell if base == "unicycle" else radius
        scene = {"robot_radius": guard} if w is None else {"robot_radius": guard, "world": w}
        controller = FormationController(
            f, step_size=step_size, n_steps=n_steps, record=False, **scene, **pipeline
        )
    elif pipeline:
        raise InputError(f"{where}: pipeline options {sorted(pipeline)} need the default controller")
    call = getattr(controller, "step", None) if not callable(controller) else controller
    if not callable(call):
        raise InputError(
            f"{where}: controller must be a callable positions -> waypoints or have a step(positions) method"
        )

    t_setup = time.perf_counter()
    scene = MujocoScene(
        x0,
        robot_radius=radius,
        base=base,
        headings=headings,
        world=w,
        timestep=h,
        servo_time=servo_time,
        extent=_path_extent(controller, f, n_steps, ell if base == "unicycle" else 0.0),
    )
    t_setup = time.perf_counter() - t_setup
    from ..vehicles.transforms import look_ahead_point, si_to_unicycle

    n = f.n_robots
    centres = np.empty((n_steps + 1, n, 2))
    points = np.empty((n_steps + 1, n, 2))
    heads = np.empty((n_steps + 1, n))
    sizes = np.full((n_steps + 1, n), np.nan)
    t_law = t_phys = 0.0
    tau = float(servo_time)
    t_loop = time.perf_counter()
    with _one_numba_thread():  # one trial: thread hand-offs cost more than they save
        for k in range(n_steps + 1):
            c, th = scene.positions, scene.headings
            centres[k], heads[k] = c, th
            if base == "unicycle":
                p = look_ahead_point(c, th, ell)
            else:
                p = c + tau * scene.velocities if compensate_lag else c
            points[k] = p
            lam = getattr(controller, "step_sizes", None)
            if lam is not None:
                sizes[k] = np.asarray(lam, dtype=float).reshape(-1)[:n]
            if k == n_steps:
                break
            t0 = time.perf_counter()
            target = np.asarray(call(p.copy()), dtype=float)
            t1 = time.perf_counter()
            if target.shape != (n, 2) or not np.all(np.isfinite(target)):
                raise InputError(f"{where}: the controller must return finite waypoints of shape {(n, 2)}")
            u = (target - p) / period
            if base == "holonomic":
                scene.command_velocities(u)
            else:
                v, omega = si_to_unicycle(u, th, ell)
                scene.command_unicycle(v, omega)
            scene.step(n_sub)
            t_law += t1 - t0
            t_phys += time.perf_counter() - t1

    t_loop = time.perf_counter() - t_loop
    from ..metrics import closest_approach, path_lengths

    tol = DEFAULT_TOLERANCE if tolerance is None else check_float(tolerance, "tolerance", where, low=0.0)
    win = DEFAULT_WINDOW if window is None else check_int(window, "window", where, low=1)
    params = {"backend": "mujoco", "base": base, "control_period": period, "timestep": h}
    params.update({"servo_time": tau, "robot_radius": radius, "compensate_lag": bool(compensate_lag)})
    if base == "unicycle":
        params["look_ahead"] = ell
    pipe = getattr(controller, "pipeline", None)
    if pipe is not None:
        params = {**pipe.params(), **params}
        params.pop("vehicle", None)  # the pipeline's default stage, which the bodies replace (base)
    law = getattr(pipe, "law", None)
    return MujocoTrajectory(
        formation=f,
        method=getattr(law, "name", "controller"),
        config=dict(getattr(law, "config", {})),
        steps=np.arange(n_steps + 1),
        positions=centres,
        step_sizes=sizes,
        max_error=_max_errors(centres, f),
        tolerance=tol,
        params=params,
        min_distance=float(closest_approach(centres)) if n > 1 else float("inf"),
        path_length=path_lengths(centres),
        window=win,
        meta={},
        **_scene_counts(centres, radius, w),
        **_filter_counts(controller),
        headings=heads,
        control_points=points,
        control_max_error=_max_errors(points, f),
        base=base,
        n_robot_contacts=scene.n_robot_contacts,
        n_obstacle_contacts=scene.n_obstacle_contacts,
        max_penetration=scene.max_penetration,
        physics_seconds=t_phys,
        law_seconds=t_law,
        setup_seconds=t_setup,
        loop_seconds=t_loop,
        scene=scene,
    )
