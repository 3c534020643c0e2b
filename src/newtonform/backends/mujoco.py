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
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from .._validation import check_float, check_int
from ..exceptions import InputError
from ..trajectory import Trajectory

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

#: The robot bases.
BASES = ("holonomic", "unicycle")
#: Physics time step in seconds (MuJoCo's own default).
DEFAULT_TIMESTEP = 0.01
#: Time between two law steps in seconds: a law step of length ``lambda`` becomes the speed
#: ``lambda / control_period`` (0.1 m/s for the paper's ``lambda = 0.01``).
DEFAULT_CONTROL_PERIOD = 0.1
#: Time constant ``m / kv`` of every velocity servo, in seconds.
DEFAULT_SERVO_TIME = 0.02
#: Robot radius when neither the call nor the formation gives one (MuJoCo needs a body).
DEFAULT_ROBOT_RADIUS = 0.25
#: Mass of a robot (kg); its yaw inertia is that of a solid disc, ``m r^2 / 2``.
ROBOT_MASS = 1.0
#: A unicycle's lateral servo is this much stiffer than its forward one (no slip).
LATERAL_GAIN_RATIO = 10.0
#: Half-height of the robots' and obstacles' cylinders and prisms, as a fraction of the radius.
_HEIGHT_FRACTION = 0.5


def import_mujoco():
    """The ``mujoco`` module, or a :class:`~newtonform.animation.MissingDependencyError`.

    Before the first import, ``MUJOCO_GL`` is set to ``egl`` when it is unset, an EGL
    library is present and ``PYOPENGL_PLATFORM`` is unset or ``egl``, so that offscreen
    frames (:mod:`newtonform.backends.mujoco_render`) need no display. Physics never
    needs GL.
    """
    import sys

    platform = os.environ.get("PYOPENGL_PLATFORM", "egl").lower()
    if "mujoco" not in sys.modules and not os.environ.get("MUJOCO_GL") and platform == "egl":
        import ctypes.util

        if ctypes.util.find_library("EGL"):
            os.environ["MUJOCO_GL"] = "egl"
    try:
        import mujoco
    except ImportError:
        from ..animation.save import MissingDependencyError

        raise MissingDependencyError(
            "the MuJoCo backend needs the 'mujoco' extra: pip install 'newtonform[mujoco]'"
        ) from None
    return mujoco


def servo_lag(speed, n_physics_steps: int, *, timestep: float = DEFAULT_TIMESTEP, servo_time=None):
    """How far a servoed robot trails a kinematic one, ``N`` physics steps after a command from rest.

    ``speed * servo_time * (1 - r^N)`` with ``r = 1 / (1 + timestep / servo_time)``
    (module docstring); ``speed`` of any shape, the result has its shape. It tends to
    ``speed * servo_time``.
    """
    tau = DEFAULT_SERVO_TIME if servo_time is None else float(servo_time)
    r = 1.0 / (1.0 + float(timestep) / tau)
    return np.asarray(speed, dtype=float) * tau * (1.0 - r ** int(n_physics_steps))


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def _check_xy(positions, where: str, name: str = "positions") -> np.ndarray:
    p = np.asarray(positions, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 1:
        if p.ndim == 2 and p.shape[1] == 3:
            raise InputError(f"{where}: the MuJoCo backend is planar (2-D); got 3-D {name} {p.shape}")
        raise InputError(f"{where}: {name} must have shape (n_robots, 2). Got {p.shape} instead.")
    if not np.all(np.isfinite(p)):
        raise InputError(f"{where}: {name} must be finite.")
    return p


def _obstacle_xml(world, hz: float) -> tuple[list[str], list[str]]:
    """Asset and worldbody lines of the obstacles of a 2-D world."""
    from ..world import Box, Circle, Polygon

    if world is None:
        return [], []
    if world.dim != 2:
        raise InputError(
            f"the MuJoCo backend is planar: it takes 2-D worlds only (circles, polygons, boxes); "
            f"got a {world.dim}-D world"
        )
    assets, geoms = [], []
    style = 'rgba="0.45 0.45 0.5 1" contype="2" conaffinity="1"'
    for k, o in enumerate(world.obstacles):
        if isinstance(o, Circle):
            geoms.append(
                f'<geom name="obstacle{k}" type="cylinder" size="{o.radius!r} {hz!r}" '
                f'pos="{_fmt(o.center)} {hz!r}" {style}/>'
            )
        elif isinstance(o, Box):
            c, h = (o.lo + o.hi) / 2.0, (o.hi - o.lo) / 2.0
            geoms.append(
                f'<geom name="obstacle{k}" type="box" size="{_fmt(h)} {hz!r}" '
                f'pos="{_fmt(c)} {hz!r}" {style}/>'
            )
        elif isinstance(o, Polygon):
            c = o.vertices.mean(axis=0)
            v = o.vertices - c
            prism = np.concatenate([np.c_[v, np.full(len(v), -hz)], np.c_[v, np.full(len(v), hz)]])
            assets.append(f'<mesh name="obstacle{k}" vertex="{_fmt(prism)}"/>')
            geoms.append(
                f'<geom name="obstacle{k}" type="mesh" mesh="obstacle{k}" pos="{_fmt(c)} {hz!r}" {style}/>'
            )
        else:  # pragma: no cover - World admits no other 2-D obstacle
            raise InputError(f"obstacle {k} ({o.kind}) has no MuJoCo geometry")
    return assets, geoms


def model_xml(
    positions,
    *,
    robot_radius: float,
    base: str = "holonomic",
    headings=None,
    world=None,
    timestep: float = DEFAULT_TIMESTEP,
    servo_time: float = DEFAULT_SERVO_TIME,
) -> str:
    """The MJCF model of ``n_robots`` planar robots starting at ``positions`` ``(n_robots, 2)``.

    Body ``robot{i}`` sits at ``positions[i]`` with joints ``x{i}``, ``y{i}`` (slides
    along the world axes, so ``qpos`` is the displacement from the start) and ``t{i}``
    (the hinge; its ``qpos`` is the heading, from ``headings`` ``(n_robots,)``, default
    0), a cylinder ``geom{i}`` and a site ``site{i}``. The three actuators of robot ``i``
    are ``ctrl[3 i : 3 i + 3]``: ``(vx, vy, turn rate)`` for ``holonomic``, ``(forward
    speed, lateral speed, turn rate)`` for ``unicycle`` (the lateral command stays 0).
    ``world`` is a 2-D :class:`~newtonform.world.World`; its obstacles are static geoms.
    """
    where = "model_xml"
    p = _check_xy(positions, where)
    n = p.shape[0]
    if base not in BASES:
        raise InputError(f"The 'base' parameter of {where} must be one of {', '.join(BASES)}. Got {base!r}.")
    r = check_float(robot_radius, "robot_radius", where, low=0.0, low_open=True)
    h = check_float(timestep, "timestep", where, low=0.0, low_open=True)
    tau = check_float(servo_time, "servo_time", where, low=0.0, low_open=True)
    th = np.zeros(n) if headings is None else np.asarray(headings, dtype=float)
    if th.shape != (n,) or not np.all(np.isfinite(th)):
        raise InputError(f"{where}: headings must be {n} finite angles. Got shape {th.shape}.")
    hz = _HEIGHT_FRACTION * r
    m = ROBOT_MASS
    izz = 0.5 * m * r * r
    ixx = m * (3 * r * r + (2 * hz) ** 2) / 12.0
    kv, kv_yaw = m / tau, izz / tau
    assets, obstacles = _obstacle_xml(world, hz)
    bodies, actuators = [], []
    for i in range(n):
        bodies.append(
            f'<body name="robot{i}" pos="{_fmt(p[i])} {hz!r}">'
            f'<joint name="x{i}" type="slide" axis="1 0 0"/>'
            f'<joint name="y{i}" type="slide" axis="0 1 0"/>'
            f'<joint name="t{i}" type="hinge" axis="0 0 1"/>'
            f'<inertial pos="0 0 0" mass="{m!r}" diaginertia="{ixx!r} {ixx!r} {izz!r}"/>'
            f'<geom name="geom{i}" type="cylinder" size="{r!r} {hz!r}" contype="1" conaffinity="3" '
            f'rgba="0.2 0.45 0.8 1"/>'
            f'<geom name="nose{i}" type="box" size="{0.45 * r!r} {0.12 * r!r} {0.3 * hz!r}" '
            f'pos="{0.5 * r!r} 0 {hz!r}" contype="0" conaffinity="0" rgba="0.95 0.85 0.2 1"/>'
            f'<site name="site{i}"/></body>'
        )
        if base == "holonomic":
            actuators += [
                f'<velocity name="vx{i}" joint="x{i}" kv="{kv!r}"/>',
                f'<velocity name="vy{i}" joint="y{i}" kv="{kv!r}"/>',
            ]
        else:
            actuators += [
                f'<velocity name="v{i}" site="site{i}" gear="1 0 0 0 0 0" kv="{kv!r}"/>',
                f'<velocity name="lat{i}" site="site{i}" gear="0 1 0 0 0 0" '
                f'kv="{LATERAL_GAIN_RATIO * kv!r}"/>',
            ]
        actuators.append(f'<velocity name="w{i}" joint="t{i}" kv="{kv_yaw!r}"/>')
    lo, hi = p.min(axis=0), p.max(axis=0)
    size = float(max(hi - lo)) + 4 * r
    centre = (lo + hi) / 2.0
    return "\n".join(
        [
            '<mujoco model="newtonform">',
            f'<option timestep="{h!r}" gravity="0 0 0" integrator="implicitfast"/>',
            '<visual><global offwidth="1280" offheight="1280"/>'
            '<headlight ambient="0.35 0.35 0.35" diffuse="0.3 0.3 0.3" specular="0 0 0"/></visual>',
            "<asset>",
            *assets,
            "</asset>",
            "<worldbody>",
            f'<light pos="{_fmt(centre)} {3 * size!r}" dir="0 0 -1" directional="true" '
            'diffuse="0.4 0.4 0.4"/>',
            f'<geom name="floor" type="plane" size="{size!r} {size!r} 0.1" pos="{_fmt(centre)} 0" '
            'contype="0" conaffinity="0" rgba="0.85 0.85 0.85 1"/>',
            *obstacles,
            *bodies,
            "</worldbody>",
            "<actuator>",
            *actuators,
            "</actuator>",
            "</mujoco>",
        ]
    )


class MujocoScene:
    """A compiled MuJoCo model of planar robots and its state (:func:`model_xml`).

    Parameters
    ----------
    positions : (n_robots, 2)
        Start positions of the robots' centres.
    robot_radius : float
    base : ``"holonomic"`` or ``"unicycle"``
    headings : (n_robots,), optional
        Start headings in radians, default 0.
    world : World, optional
        2-D obstacles.
    timestep, servo_time : float
        Physics step and servo time constant, in seconds.

    Attributes
    ----------
    mujoco : module
        The ``mujoco`` module (imported by :func:`import_mujoco`).
    model, data : mujoco.MjModel, mujoco.MjData
    n_robot_contacts, n_obstacle_contacts : int
        Robot-robot and robot-obstacle contacts summed over the physics steps so far.
    max_penetration : float
        Deepest contact so far (MuJoCo's ``-contact.dist``), 0 without contacts.
    """

    def __init__(
        self,
        positions,
        *,
        robot_radius: float,
        base: str = "holonomic",
        headings=None,
        world=None,
        timestep: float = DEFAULT_TIMESTEP,
        servo_time: float = DEFAULT_SERVO_TIME,
    ):
        mujoco = import_mujoco()
        self.mujoco = mujoco
        self.start = _check_xy(positions, "MujocoScene").copy()
        self.base = base
        self.robot_radius = float(robot_radius)
        self.timestep = float(timestep)
        self.servo_time = float(servo_time)
        self.xml = model_xml(
            self.start,
            robot_radius=robot_radius,
            base=base,
            headings=headings,
            world=world,
            timestep=timestep,
            servo_time=servo_time,
        )
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        n = self.n_robots
        # views of the state and the commands, robot by robot (MjData's arrays never move)
        self._qpos = self.data.qpos.reshape(n, 3)
        self._qvel = self.data.qvel.reshape(n, 3)
        self._ctrl = self.data.ctrl.reshape(n, 3)
        if headings is not None:
            self._qpos[:, 2] = np.asarray(headings, dtype=float)
        # body of each geom: 0 for the world's (obstacles), i + 1 for robot i
        self._geom_body = np.asarray(self.model.geom_bodyid).copy()
        mujoco.mj_forward(self.model, self.data)
        self.n_robot_contacts = 0
        self.n_obstacle_contacts = 0
        self.max_penetration = 0.0

    @property
    def n_robots(self) -> int:
        return int(self.start.shape[0])

    @property
    def positions(self) -> np.ndarray:
        """The robots' centres, shape ``(n_robots, 2)`` (a copy)."""
        return self.start + self._qpos[:, :2]

    @property
    def headings(self) -> np.ndarray:
        """The robots' headings in radians, shape ``(n_robots,)`` (unwrapped: the hinge angle)."""
        return self._qpos[:, 2].copy()

    @property
    def velocities(self) -> np.ndarray:
        """The centres' velocities, shape ``(n_robots, 2)``."""
        return self._qvel[:, :2].copy()

    def command_velocities(self, velocities, turn_rates=None) -> None:
        """Holonomic: servo the robots to world velocities ``(n_robots, 2)``, turn rates ``(n_robots,)``."""
        if self.base != "holonomic":
            raise InputError("command_velocities drives holonomic robots; use command_unicycle")
        u = self._ctrl
        u[:, :2] = velocities
        u[:, 2] = 0.0 if turn_rates is None else turn_rates

    def command_unicycle(self, speeds, turn_rates) -> None:
        """Unicycle: servo each robot to forward speed ``(n_robots,)`` and turn rate ``(n_robots,)``."""
        if self.base != "unicycle":
            raise InputError("command_unicycle drives unicycles; use command_velocities")
        u = self._ctrl
        u[:, 0] = speeds
        u[:, 1] = 0.0
        u[:, 2] = turn_rates

    def step(self, n_physics_steps: int = 1) -> None:
        """Advance the physics ``n_physics_steps`` steps, counting the contacts after each."""
        mj, m, d = self.mujoco, self.model, self.data
        body = self._geom_body
        for _ in range(int(n_physics_steps)):
            mj.mj_step(m, d)
            nc = d.ncon
            if nc:
                con = d.contact
                dist = con.dist[:nc]
                g = con.geom[:nc]
                robots = (body[g[:, 0]] > 0) & (body[g[:, 1]] > 0)
                self.n_robot_contacts += int(robots.sum())
                self.n_obstacle_contacts += int(nc - robots.sum())
                self.max_penetration = max(self.max_penetration, float(-dist.min()))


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
        centres (or their stopping points with ``compensate_lag``).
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
        with ``step_size``, this ``robot_radius`` and ``world`` and the ``**pipeline``
        keywords: the whole step pipeline (sensing, law, safety, step rule, schedule).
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

        scene = {"robot_radius": radius} if w is None else {"robot_radius": radius, "world": w}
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
        x0, robot_radius=radius, base=base, headings=headings, world=w, timestep=h, servo_time=servo_time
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
