"""The MuJoCo model of planar robots: the MJCF, the servos and the compiled scene.

See :mod:`newtonform.backends.mujoco` for the robots, the bases and the servo lag;
:func:`model_xml` writes the model, :class:`MujocoScene` compiles it and steps it.

Shapes: positions and velocities ``(n_robots, 2)``; headings, speeds and turn rates
``(n_robots,)``.
"""

from __future__ import annotations

import os

import numpy as np

from .._validation import check_float
from ..exceptions import InputError

__all__ = [
    "BASES",
    "DEFAULT_TIMESTEP",
    "DEFAULT_SERVO_TIME",
    "ROBOT_MASS",
    "LATERAL_GAIN_RATIO",
    "import_mujoco",
    "model_xml",
    "servo_lag",
    "MujocoScene",
    "obstacle_corners",
    "FLOOR_MARGIN",
]

#: The robot bases.
BASES = ("holonomic", "unicycle")
#: Physics time step in seconds (MuJoCo's own default).
DEFAULT_TIMESTEP = 0.01
#: Time constant ``m / kv`` of every velocity servo, in seconds.
DEFAULT_SERVO_TIME = 0.02
#: Mass of a robot (kg); its yaw inertia is that of a solid disc, ``m r^2 / 2``.
ROBOT_MASS = 1.0
#: A unicycle's lateral servo is this much stiffer than its forward one (no slip).
LATERAL_GAIN_RATIO = 10.0
#: The floor reaches this many robot radii beyond everything it covers (:func:`model_xml`).
FLOOR_MARGIN = 4.0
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


def obstacle_corners(world) -> np.ndarray:
    """Points whose bounding box holds every obstacle of a 2-D world: ``(n_points, 2)``, maybe empty.

    Circles give the corners of their bounding squares, boxes their two corners,
    polygons their vertices.
    """
    from ..world import Box, Circle, Polygon

    pts = [np.zeros((0, 2))]
    for o in () if world is None else world.obstacles:
        if isinstance(o, Circle):
            pts.append(np.array([o.center - o.radius, o.center + o.radius]))
        elif isinstance(o, Box):
            pts.append(np.array([o.lo, o.hi]))
        elif isinstance(o, Polygon):
            pts.append(np.asarray(o.vertices))
    return np.concatenate([np.asarray(p, dtype=float).reshape(-1, 2) for p in pts])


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
    extent=None,
) -> str:
    """The MJCF model of ``n_robots`` planar robots starting at ``positions`` ``(n_robots, 2)``.

    Body ``robot{i}`` sits at ``positions[i]`` with joints ``x{i}``, ``y{i}`` (slides
    along the world axes, so ``qpos`` is the displacement from the start) and ``t{i}``
    (the hinge; its ``qpos`` is the heading, from ``headings`` ``(n_robots,)``, default
    0), a cylinder ``geom{i}`` and a site ``site{i}``. The three actuators of robot ``i``
    are ``ctrl[3 i : 3 i + 3]``: ``(vx, vy, turn rate)`` for ``holonomic``, ``(forward
    speed, lateral speed, turn rate)`` for ``unicycle`` (the lateral command stays 0).
    ``world`` is a 2-D :class:`~newtonform.world.World`; its obstacles are static geoms.

    The floor (geom ``floor``, a plane that only shows: no contacts) covers the
    bounding box of the start positions, the obstacles and the points ``extent``
    ``(n_points, 2)`` (say, where a reference path takes the robots), with
    :data:`FLOOR_MARGIN` robot radii to spare on every side.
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
    covered = [p, obstacle_corners(world)]
    if extent is not None:
        covered.append(_check_xy(extent, where, "extent"))
    covered = np.concatenate(covered)
    lo, hi = covered.min(axis=0) - FLOOR_MARGIN * r, covered.max(axis=0) + FLOOR_MARGIN * r
    half = (hi - lo) / 2.0
    centre = (lo + hi) / 2.0
    size = float(max(hi - lo))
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
            f'<geom name="floor" type="plane" size="{_fmt(half)} 0.1" pos="{_fmt(centre)} 0" '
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
    extent : (n_points, 2), optional
        More points the floor must cover (:func:`model_xml`).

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
        extent=None,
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
            extent=extent,
        )
        self.world = world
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
