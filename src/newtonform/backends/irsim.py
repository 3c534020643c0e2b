"""IR-SIM backend: newtonform's laws drive the robots of an IR-SIM world (omni and diff).

IR-SIM (``hanruihua/ir-sim``, PyPI ``ir-sim``; extra ``pip install 'newtonform[irsim]'``)
integrates its robots itself. Here newtonform is the robots' behaviour: each step the
robots' positions are measured from the IR-SIM world, a
:class:`~newtonform.stream.FormationController` returns the waypoints, and each robot is
commanded the velocity that reaches its waypoint in one step,
``v = (waypoint - position) / step_time``, rotated into the robot's body frame (IR-SIM's
``omni`` actions are body-frame ``[forward, lateral]``). Two ways to hand the velocities
over (``mode``):

- ``"actions"``: per-step actions, ``env.step(actions, action_id=ids)``;
- ``"behavior"``: a group behaviour registered with IR-SIM under the name ``newtonform``
  (for ``omni`` robots), selected in the world file by
  ``group_behavior: {name: newtonform, formation: paper-triangle, step_size: 0.01, ...}``
  with any option of the pipeline; IR-SIM calls it every step.

The robots run headless (``irsim.make(..., headless=True)``: no figure, no window). IR-SIM
is imported only inside these functions: its import switches matplotlib's backend and
prints to stdout, so :func:`import_irsim` silences it and restores a backend chosen before.

IR-SIM's ``omni`` step is ``p(k+1) = p(k) + R(theta) v dt`` with ``theta`` fixed, after
clipping each body-frame component to ``[vel_min, vel_max]``. Without clipping the robots
therefore land on their waypoints up to floating-point rounding (``v dt`` is not exactly
the displacement): the closed loop is newtonform's own, to about ``1e-15`` per step.
Commands are pre-clipped here (IR-SIM then has nothing to clip, and skips its per-call
warning text); a clipped robot falls short of its waypoint and the next step starts from
where it really is. The number of clipped robot-steps is in the result's ``meta``.

Differential-drive (``diff``) robots are driven through their look-ahead points
(:mod:`newtonform.vehicles.transforms`): the law moves the point ``look_ahead`` ahead of
each robot, and the robot is commanded the ``(v, omega)`` that moves that point with the
waypoint's velocity.
"""

from __future__ import annotations

import contextlib
import io
import tempfile
import uuid
from pathlib import Path

import numpy as np

from ..exceptions import InputError

__all__ = [
    "import_irsim",
    "world_yaml",
    "run_irsim",
    "run_orca",
    "register_behavior",
    "NewtonformGroupBehavior",
    "BEHAVIOR_NAME",
    "DEFAULT_STEP_TIME",
    "DEFAULT_LOOK_AHEAD",
    "KINEMATICS",
]

#: The name of the group behaviour newtonform registers with IR-SIM.
BEHAVIOR_NAME = "newtonform"

#: IR-SIM's default ``world.step_time`` (seconds).
DEFAULT_STEP_TIME = 0.1

#: The IR-SIM kinematics the backend drives.
KINEMATICS = ("omni", "diff")

#: Default look-ahead distance (m) of diff robots: the law moves the point this far ahead.
DEFAULT_LOOK_AHEAD = 0.1


def import_irsim():
    """Import and return the ``irsim`` module, headless and quiet.

    ``import irsim`` tries matplotlib's TkAgg and Qt5Agg backends and prints each
    failure. Here its output is swallowed and a backend chosen before the import is
    restored (an automatic choice is left to IR-SIM, which falls back to Agg without a
    display).

    Raises
    ------
    MissingDependencyError
        IR-SIM is not installed (``pip install 'newtonform[irsim]'``).
    """
    import matplotlib

    before = dict.__getitem__(matplotlib.rcParams, "backend")
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            import irsim
    except ImportError as exc:
        from ..animation.save import MissingDependencyError

        raise MissingDependencyError(
            f"the IR-SIM backend needs the 'irsim' extra: pip install 'newtonform[irsim]' ({exc})"
        ) from None
    if isinstance(before, str) and dict.__getitem__(matplotlib.rcParams, "backend") != before:
        matplotlib.use(before)
    return irsim


def world_yaml(
    initial_positions,
    *,
    step_time: float = DEFAULT_STEP_TIME,
    robot_radius: float = 0.2,
    max_speed: float = 1.0,
    headings=None,
    goals=None,
    group_behavior: dict | None = None,
    kinematics: str = "omni",
    margin: float = 2.0,
) -> str:
    """The text of an IR-SIM world file with one omnidirectional robot per row of ``initial_positions``.

    Parameters
    ----------
    initial_positions : array_like, shape (n_robots, 2)
    step_time : float
        ``world.step_time`` in seconds.
    robot_radius : float
        The robots' circle radius.
    max_speed : float
        ``vel_max = [max_speed, max_speed]`` (body frame), ``vel_min`` its negative.
    headings : array_like, shape (n_robots,), optional
        ``theta`` of each robot (default 0: body frame = world frame).
    goals : array_like, shape (n_robots, 2), optional
        Each robot's goal (IR-SIM's own behaviours, such as ORCA, head for it).
    group_behavior : dict, optional
        The group's ``group_behavior`` entry (e.g. ``{"name": "orca"}``).
    kinematics : {"omni", "diff"}
        The robots' kinematics; diff robots get ``vel_max = [max_speed, max_speed / 0.05]``
        (the angular rate that a look-ahead of 0.05 m needs at top speed).
    margin : float
        Space around the robots' bounding box in the world's extent.

    Returns
    -------
    str
        The YAML text of the world file.

    Notes
    -----
    The world uses ``collision_mode: unobstructed``: IR-SIM's default ``stop`` would
    freeze a robot at its first contact. Contacts are counted by newtonform instead.
    """
    import yaml

    if kinematics not in KINEMATICS:
        raise InputError(f"kinematics must be one of {', '.join(KINEMATICS)}; got {kinematics!r}")
    x = _positions(initial_positions, "initial_positions")
    n = len(x)
    th = np.zeros(n) if headings is None else _vector(headings, n, "headings")
    lo, hi = x.min(axis=0) - margin, x.max(axis=0) + margin
    if goals is not None:
        g = _positions(goals, "goals", n)
        lo, hi = np.minimum(lo, g.min(axis=0) - margin), np.maximum(hi, g.max(axis=0) + margin)
    robot = {
        "number": n,
        "distribution": {"name": "manual"},
        "kinematics": {"name": kinematics},
        "shape": {"name": "circle", "radius": float(robot_radius)},
        "state": [[float(a), float(b), float(t)] for (a, b), t in zip(x, th, strict=True)],
        "vel_max": [float(max_speed), float(max_speed) * (1.0 if kinematics == "omni" else 20.0)],
    }
    robot["vel_min"] = [-v for v in robot["vel_max"]]
    if goals is not None:
        robot["goal"] = [[float(a), float(b), 0.0] for a, b in g]
    if group_behavior is not None:
        robot["group_behavior"] = dict(group_behavior)
    world = {
        "world": {
            "height": float(hi[1] - lo[1]),
            "width": float(hi[0] - lo[0]),
            "offset": [float(lo[0]), float(lo[1])],
            "step_time": float(step_time),
            "sample_time": float(step_time),
            "collision_mode": "unobstructed",
        },
        "robot": [robot],
    }
    return yaml.safe_dump(world, sort_keys=False)


def _positions(value, name: str, n: int | None = None) -> np.ndarray:
    from .._validation import check_array

    return check_array(value, name, "the IR-SIM backend", shape=(n, 2))


def _vector(value, n: int, name: str) -> np.ndarray:
    from .._validation import check_array

    return check_array(value, name, "the IR-SIM backend", shape=(n,))


@contextlib.contextmanager
def _env(world, **make_kwargs):
    """An IR-SIM environment of a world file (path) or world text, headless; ended on exit."""
    irsim = import_irsim()
    with tempfile.TemporaryDirectory(prefix="newtonform-irsim-") as tmp:
        if isinstance(world, str) and "\n" in world:
            path = Path(tmp) / "world.yaml"
            path.write_text(world, encoding="utf-8")
        else:
            path = Path(world)
            if not path.is_file():
                raise InputError(f"the IR-SIM world file {str(path)!r} does not exist")
        env = irsim.make(str(path), headless=True, display=False, log_level="ERROR", **make_kwargs)
        try:
            yield env
        finally:
            env.end(0)


def _robots(env, n_robots: int):
    """The world's robots, checked: ``n_robots`` robots of the kinematics driven here (omni, diff)."""
    robots = list(env.robot_list)
    if len(robots) != n_robots:
        raise InputError(f"the IR-SIM world has {len(robots)} robots but the formation has {n_robots}")
    kinds = sorted({r.kinematics for r in robots} - set(KINEMATICS))
    if kinds:
        raise InputError(
            f"the IR-SIM backend drives {' and '.join(KINEMATICS)} robots; "
            f"the world has {', '.join(kinds)} robots"
        )
    return robots


def _state(robots, look_ahead: float) -> tuple[np.ndarray, np.ndarray]:
    """The controlled points ``(n_robots, 2)`` and headings ``(n_robots,)`` of IR-SIM robots.

    An omni robot's point is its centre; a diff robot's its look-ahead point
    (:func:`newtonform.vehicles.transforms.look_ahead_point`).
    """
    from ..vehicles.transforms import look_ahead_point

    s = np.array([np.asarray(r.state, dtype=float)[:3, 0] for r in robots])
    x, th = s[:, :2].copy(), s[:, 2].copy()
    diff = _is_diff(robots)
    if diff.any():
        x[diff] = look_ahead_point(x[diff], th[diff], look_ahead)
    return x, th


def _is_diff(robots) -> np.ndarray:
    return np.array([r.kinematics == "diff" for r in robots])


def _place(robots, points, look_ahead: float) -> None:
    """Move the robots so that their controlled points are ``points`` ``(n_robots, 2)``, headings kept."""
    from ..vehicles.transforms import centre_from_look_ahead

    _, th = _state(robots, look_ahead)
    centres = np.array(points, dtype=float)
    diff = _is_diff(robots)
    if diff.any():
        centres[diff] = centre_from_look_ahead(centres[diff], th[diff], look_ahead)
    for r, p, t in zip(robots, centres, th, strict=True):
        r.set_state([float(p[0]), float(p[1]), float(t)], init=True)


def _commands(robots, points, headings, waypoints, step_time, look_ahead: float):
    """The actions ``(n_robots, 2)`` that carry each point to its waypoint in one step, pre-clipped.

    Omni robots: the body-frame velocity ``R(theta)^T (waypoint - point) / dt``. Diff robots:
    ``(v, omega)`` that move the look-ahead point with that velocity
    (:func:`newtonform.vehicles.transforms.si_to_unicycle`). Returns the actions and a bool
    ``(n_robots,)``: which robots were clipped to their ``[vel_min, vel_max]``.
    """
    from ..vehicles.transforms import si_to_unicycle

    v = (waypoints - points) / step_time
    c, s = np.cos(headings), np.sin(headings)
    out = np.column_stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1]])
    diff = _is_diff(robots)
    if diff.any():
        speed, turn = si_to_unicycle(v[diff], headings[diff], look_ahead)
        out[diff] = np.column_stack([speed, turn])
    lo = np.array([np.asarray(r.vel_min, dtype=float)[:2, 0] for r in robots])
    hi = np.array([np.asarray(r.vel_max, dtype=float)[:2, 0] for r in robots])
    clipped = np.clip(out, lo, hi)
    return clipped, (clipped != out).any(axis=1)


def run_irsim(
    formation,
    world=None,
    *,
    initial_positions=None,
    n_steps: int,
    step_size=0.01,
    method="newton-pairwise",
    mode: str = "actions",
    step_time: float = DEFAULT_STEP_TIME,
    robot_radius: float = 0.2,
    max_speed: float | None = None,
    headings=None,
    kinematics: str = "omni",
    look_ahead: float = DEFAULT_LOOK_AHEAD,
    stop_when_converged: bool = False,
    seed=None,
    irsim_seed: int | None = None,
    **options,
):
    """Run a newtonform law as the behaviour of the robots of an IR-SIM world (omni or diff).

    Parameters
    ----------
    formation : Formation or str
        A 2-D formation, or a built-in name.
    world : str or path, optional
        An IR-SIM world file whose robots (``omni`` or ``diff``, as many as the formation has) are
        the formation's robots, robot ``i`` the ``i``-th in the file. Without it, a world
        is written by :func:`world_yaml` from ``initial_positions``, ``step_time``,
        ``robot_radius``, ``max_speed`` and ``headings``.
    initial_positions : array_like, shape (n_robots, 2), optional
        Where the robots' controlled points start (the centre of an omni robot, the
        look-ahead point of a diff robot); with a world file, they are moved there first
        (default: the file's states).
    kinematics : {"omni", "diff"}
        The robots of a world written here.
    look_ahead : float
        Diff robots: the law moves the point ``look_ahead`` ahead of each robot's centre,
        an exact single integrator for the unicycle (``(v, omega)`` from
        :func:`newtonform.vehicles.transforms.si_to_unicycle`); IR-SIM's Euler step of
        the unicycle then misses the waypoint by at most ``lambda^2 / (2 look_ahead)``.
    n_steps : int
        Steps of IR-SIM (each ``step_time`` seconds).
    step_size, method, seed, **options
        The controller: the law and its pipeline, as in :func:`newtonform.simulate`.
    mode : {"actions", "behavior"}
        Per-step actions, or the registered group behaviour ``newtonform`` (the world
        written here selects it; a world file must select it itself).
    max_speed : float, optional
        ``vel_max`` of a world written here; default ``1.5 * max(step_size) / step_time``,
        so that no command is clipped.
    stop_when_converged : bool
        Stop at the first step whose max pair error is below the tolerance.
    irsim_seed : int, optional
        Seed of IR-SIM's own random numbers (random distributions, motion noise).

    Returns
    -------
    Trajectory
        The measured positions of every step; ``meta`` holds ``backend``, ``mode``,
        ``step_time`` and ``n_clipped`` (robot-steps whose velocity was clipped).
    """
    from .._validation import check_int
    from ..simulation import _resolve_formation
    from ..stream import FormationController

    f = _resolve_formation(formation)
    if f.dim != 2:
        raise InputError(f"IR-SIM robots move in the plane; formation {f.name!r} is {f.dim}-D")
    if mode not in ("actions", "behavior"):
        raise InputError(f"mode must be 'actions' or 'behavior'; got {mode!r}")
    n_steps = check_int(n_steps, "n_steps", "run_irsim", low=0)
    lam_max = float(np.max(step_size))
    written = world is None
    token = uuid.uuid4().hex
    if written:
        if initial_positions is None:
            raise InputError("run_irsim needs a world file or initial_positions")
        speed = 1.5 * lam_max / step_time if max_speed is None else float(max_speed)
        world = world_yaml(
            initial_positions,
            step_time=step_time,
            robot_radius=robot_radius,
            max_speed=speed,
            headings=headings,
            kinematics=kinematics,
            group_behavior={"name": BEHAVIOR_NAME, "run": token} if mode == "behavior" else None,
        )
        if mode == "behavior":  # the options reach the handler here (they need not be YAML)
            _RUNS[token] = dict(
                formation=f, step_size=step_size, method=method, seed=seed, look_ahead=look_ahead, **options
            )
    if mode == "behavior":
        register_behavior()
    make = {} if irsim_seed is None else {"seed": int(irsim_seed)}
    with _env(world, **make) as env, _forget(token):
        robots = _robots(env, f.n_robots)
        if initial_positions is not None and (not written or kinematics == "diff"):
            _place(robots, _positions(initial_positions, "initial_positions", f.n_robots), look_ahead)
        dt = float(env.step_time)
        if mode == "actions":
            ctrl = FormationController(f, step_size=step_size, method=method, seed=seed, **options)
            n_clipped = _drive_actions(env, robots, ctrl, n_steps, dt, stop_when_converged, look_ahead)
        else:
            ctrl, n_clipped = _drive_behavior(env, robots, f, n_steps, stop_when_converged)
            look_ahead = _handler(env, robots).look_ahead
        x, _ = _state(robots, look_ahead)
        ctrl.observe(x)
    return ctrl.trajectory(meta={"backend": "irsim", "mode": mode, "step_time": dt, "n_clipped": n_clipped})


def _drive_actions(env, robots, ctrl, n_steps: int, dt: float, stop: bool, look_ahead: float) -> int:
    """Step IR-SIM ``n_steps`` times with the controller's velocities as actions; clipped robot-steps."""
    ids = [r.id for r in robots]
    n_clipped = 0
    for _ in range(n_steps):
        x, th = _state(robots, look_ahead)
        if stop:
            ctrl.observe(x)
            if ctrl.converged:
                break
        w = ctrl.step(x)
        v, clipped = _commands(robots, x, th, w, dt, look_ahead)
        n_clipped += int(clipped.sum())
        env.step([v[i].reshape(2, 1) for i in range(len(robots))], action_id=ids)
    return n_clipped


def _handler(env, robots):
    """The group behaviour IR-SIM built for the robots' group (None if none)."""
    group = next((g for g in env._object_groups if robots[0] in g.members), None)
    return getattr(getattr(group, "group_behavior", None), "_invoke_func", None)


def _drive_behavior(env, robots, formation, n_steps: int, stop: bool):
    """Step IR-SIM with the registered group behaviour; its controller and clipped robot-steps."""
    group = next((g for g in env._object_groups if robots[0] in g.members), None)
    gb = getattr(group, "group_behavior", None)
    handler = _handler(env, robots)
    if not isinstance(handler, NewtonformGroupBehavior):
        params = dict(getattr(gb, "behavior_dict", None) or {})
        if params.get("name") != BEHAVIOR_NAME:
            raise InputError(
                f"the robots of the IR-SIM world have no group behaviour {BEHAVIOR_NAME!r}: add "
                f"'group_behavior: {{name: {BEHAVIOR_NAME}, formation: ...}}' to their entry"
            )
        NewtonformGroupBehavior(group.members, **params)  # IR-SIM only logged why it failed: raise it
        raise InputError(f"IR-SIM did not start the group behaviour {BEHAVIOR_NAME!r}")  # pragma: no cover
    from ..pipeline import _same_formation

    if not _same_formation(handler.controller.formation, formation):
        raise InputError(
            f"the world's group behaviour drives formation {handler.controller.formation.name!r}, "
            f"not {formation.name!r}"
        )
    for _ in range(n_steps):
        if stop:
            handler.controller.observe(_state(robots, handler.look_ahead)[0])
            if handler.controller.converged:
                break
        env.step()
    return handler.controller, handler.n_clipped


class NewtonformGroupBehavior:
    """IR-SIM group behaviour (``group_behavior: {name: newtonform, ...}``) of omni or diff robots.

    IR-SIM builds it once with the group's members and the ``group_behavior`` entry of
    the world file, then calls it every step with the members; it returns each
    member's action ``(2, 1)`` that carries its controlled point to its waypoint in one
    step (see :func:`run_irsim`).

    Parameters
    ----------
    members : list of IR-SIM robots
    formation : Formation or str
        The formation (the built-in name in a world file), as many robots as members.
    look_ahead : float
        Diff robots' look-ahead distance.
    **options
        ``step_size``, ``method``, ``seed`` and any pipeline option, as for
        :class:`~newtonform.stream.FormationController`.
    """

    def __init__(
        self,
        members,
        formation=None,
        name=BEHAVIOR_NAME,
        run: str | None = None,
        look_ahead: float = DEFAULT_LOOK_AHEAD,
        **options,
    ):
        from ..simulation import _resolve_formation
        from ..stream import FormationController

        if run is not None:  # a world written by run_irsim: its options
            options = dict(_RUNS[run])
            formation = options.pop("formation")
            look_ahead = options.pop("look_ahead")
        if formation is None:
            raise InputError(f"the group behaviour {BEHAVIOR_NAME!r} needs 'formation' (a built-in name)")
        f = _resolve_formation(formation)
        _robots_match(members, f.n_robots)
        self.controller = FormationController(f, **options)
        self.look_ahead = float(look_ahead)
        self.n_clipped = 0

    def __call__(self, members, **_):
        """The members' actions for this step: a list of ``(2, 1)`` arrays."""
        x, th = _state(members, self.look_ahead)
        w = self.controller.step(x)
        dt = float(members[0]._world_param.step_time)
        v, clipped = _commands(members, x, th, w, dt, self.look_ahead)
        self.n_clipped += int(clipped.sum())
        return [v[i].reshape(2, 1) for i in range(len(members))]


#: Options of the runs whose world run_irsim wrote, by the token in the world's group_behavior.
_RUNS: dict[str, dict] = {}


@contextlib.contextmanager
def _forget(token: str):
    """Drop a run's options from :data:`_RUNS` when it ends."""
    try:
        yield
    finally:
        _RUNS.pop(token, None)


def _robots_match(members, n_robots: int) -> None:
    if len(members) != n_robots:
        raise InputError(f"the IR-SIM group has {len(members)} robots but the formation has {n_robots}")


def register_behavior() -> None:
    """Register :class:`NewtonformGroupBehavior` with IR-SIM as ``newtonform`` for omni and diff robots."""
    import_irsim()
    from irsim.lib.behavior.behavior_registry import group_behaviors_class_map

    for kind in KINEMATICS:
        key = (kind, BEHAVIOR_NAME)
        if group_behaviors_class_map.get(key) is not NewtonformGroupBehavior:
            group_behaviors_class_map[key] = NewtonformGroupBehavior


def run_orca(
    formation,
    initial_positions,
    goals,
    *,
    n_steps: int,
    step_time: float = DEFAULT_STEP_TIME,
    robot_radius: float = 0.2,
    max_speed: float,
    tolerance: float | None = None,
    stop_when_converged: bool = False,
    stop_when_still: bool = False,
    **orca_options,
):
    """IR-SIM's own ORCA group behaviour (pyrvo) driving the robots to ``goals``.

    Parameters
    ----------
    formation : Formation or str
        Only for the record: errors are measured against its distances.
    initial_positions, goals : array_like, shape (n_robots, 2)
    n_steps : int
    max_speed : float
        ``vel_max`` of every robot; ORCA plans at this speed.
    tolerance : float, optional
        Default the project's; with ``stop_when_converged``, stop once the max pair
        error is below it.
    stop_when_still : bool
        Stop once no robot moved in a step (all arrived, or a deadlock: IR-SIM and ORCA
        are deterministic, so nothing moves again).
    **orca_options
        Options of IR-SIM's ORCA (``neighborDist``, ``timeHorizon``, ``safe_radius``, ...).

    Returns
    -------
    Trajectory
        ``method`` is ``"irsim-orca"``; the positions of every step as IR-SIM integrated them.
    """
    from .._tolerances import DEFAULT_TOLERANCE
    from .._validation import check_int
    from ..simulation import _resolve_formation
    from ..stepping import true_stats
    from ..trajectory import BatchResult

    f = _resolve_formation(formation)
    n_steps = check_int(n_steps, "n_steps", "run_orca", low=0)
    tol = DEFAULT_TOLERANCE if tolerance is None else float(tolerance)
    text = world_yaml(
        initial_positions,
        step_time=step_time,
        robot_radius=robot_radius,
        max_speed=max_speed,
        goals=goals,
        group_behavior={"name": "orca", **orca_options},
    )
    xs = []
    with _env(text) as env:
        robots = _robots(env, f.n_robots)
        for _ in range(n_steps + 1):
            x, _ = _state(robots, 0.0)
            xs.append(x)
            if len(xs) == n_steps + 1:
                break
            if stop_when_converged and true_stats(x[None], f)[0][0] <= tol:
                break
            if stop_when_still and len(xs) > 1 and np.array_equal(xs[-1], xs[-2]):
                break  # nothing moved: ORCA is deterministic, nothing will
            env.step()
        dt = float(env.step_time)
    pos = np.stack(xs)[None]  # (1, n_records, n, 2)
    err, _ = true_stats(pos[0], f)
    steps = np.diff(pos[0], axis=0)
    d = np.linalg.norm(pos[0][:, :, None] - pos[0][:, None], axis=-1)
    d[:, np.arange(f.n_robots), np.arange(f.n_robots)] = np.inf
    n_rec = pos.shape[1]
    batch = BatchResult(
        formation=f,
        method="irsim-orca",
        config=dict(orca_options),
        params={"method": "irsim-orca", "max_speed": float(max_speed)},
        tolerance=tol,
        steps=np.arange(n_rec),
        positions=pos,
        step_sizes=np.full((1, n_rec, f.n_robots), float(max_speed) * dt),
        max_error=err[None],
        min_distance=np.array([d.min()]),
        path_length=np.linalg.norm(steps, axis=-1).sum(axis=0)[None],
        n_degenerate=np.zeros(1, dtype=np.int64),
        failed=np.zeros(1, dtype=bool),
        meta=[{"backend": "irsim", "mode": "orca", "step_time": dt}],
    )
    return batch.trajectory(0)
