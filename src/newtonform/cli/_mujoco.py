"""``newtonform simulate --backend mujoco``: the run's stages drive MuJoCo bodies instead of the models.

The flags of ``simulate`` keep their meaning; what the MuJoCo backend adds or reads
differently:

* ``--vehicle`` chooses the base: ``single-integrator`` (the default) runs holonomic
  bodies, ``unicycle`` runs unicycles; ``--look-ahead`` and ``--initial-heading`` keep
  their meaning (defaults: twice the robot radius, and 0); no other vehicle, and none
  of the other vehicle options (the bodies' servos replace them), is accepted;
* ``--robot-radius`` is the bodies' radius (default: the formation's, else
  :data:`~newtonform.backends.mujoco.DEFAULT_ROBOT_RADIUS`), also for the random start
  (unicycles: the radius plus the look-ahead, the disc the safety stage keeps apart);
* ``--control-period``, ``--physics-step``, ``--servo-time`` and ``--compensate-lag``
  are :func:`~newtonform.backends.mujoco.run_mujoco`'s keywords;
* every control step is recorded (``--record-every`` other than 1 is refused).

The module is a thin layer: :func:`mujoco_stages` checks the flags before anything
runs, :func:`run_mujoco_args` calls :func:`~newtonform.backends.mujoco.run_mujoco`.
"""

from __future__ import annotations

from ..exceptions import InputError
from ._common import positive_float

__all__ = ["BACKENDS", "add_backend_arguments", "mujoco_stages", "run_mujoco_args"]

#: ``--backend`` choices: the engine of :func:`newtonform.simulate`, or MuJoCo bodies.
BACKENDS = ("builtin", "mujoco")
#: MuJoCo-only flags: argparse destination -> flag.
_MUJOCO_FLAGS = {
    "control_period": "--control-period",
    "physics_step": "--physics-step",
    "servo_time": "--servo-time",
    "compensate_lag": "--compensate-lag",
}
#: Vehicle options the MuJoCo bodies take.
_KEPT_VEHICLE_OPTIONS = ("look_ahead", "initial_heading")


def add_backend_arguments(p) -> None:
    """Add ``--backend`` and the MuJoCo flags to the ``simulate`` parser ``p``."""
    from ..backends.mujoco import DEFAULT_CONTROL_PERIOD, DEFAULT_SERVO_TIME, DEFAULT_TIMESTEP

    g = p.add_argument_group("backend")
    g.add_argument(
        "--backend",
        choices=BACKENDS,
        default="builtin",
        help="builtin: newtonform's engine (NumPy or compiled); mujoco: rigid MuJoCo bodies with contacts "
        "(extra 'mujoco'; 2-D; --vehicle single-integrator or unicycle chooses holonomic bodies or "
        "unicycles) (default: builtin)",
    )
    g.add_argument(
        "--control-period",
        type=positive_float,
        default=None,
        metavar="S",
        help=f"mujoco: seconds between two law steps (default: {DEFAULT_CONTROL_PERIOD})",
    )
    g.add_argument(
        "--physics-step",
        type=positive_float,
        default=None,
        metavar="S",
        help=f"mujoco: MuJoCo's time step in seconds; the control period must be a whole number of them "
        f"(default: {DEFAULT_TIMESTEP})",
    )
    g.add_argument(
        "--servo-time",
        type=positive_float,
        default=None,
        metavar="S",
        help=f"mujoco: time constant of the bodies' velocity servos (default: {DEFAULT_SERVO_TIME})",
    )
    g.add_argument(
        "--compensate-lag",
        action="store_true",
        default=None,
        help="mujoco, holonomic bodies: the law sees each body's stopping point instead of its centre",
    )


def mujoco_stages(args, formation, stages: dict) -> dict:
    """Check the flags of a run and return its stages; with ``--backend mujoco``, as MuJoCo reads them.

    Without ``--backend mujoco`` the MuJoCo flags are refused and ``stages`` is returned
    as is. With it: the extra is imported (or a
    :class:`~newtonform.animation.MissingDependencyError`), the flags MuJoCo has no use
    for are refused, and ``robot_radius`` is set to the bodies' radius.
    """
    if args.backend != "mujoco":
        given = [flag for dest, flag in _MUJOCO_FLAGS.items() if getattr(args, dest, None) is not None]
        if given:
            raise InputError(f"{given[0]} is an option of --backend mujoco")
        return stages
    from ..backends.mujoco import DEFAULT_ROBOT_RADIUS, import_mujoco
    from ..pipeline import option_table

    import_mujoco()
    if formation.dim != 2:
        raise InputError(
            f"--backend mujoco is planar: formation {formation.name!r} is {formation.dim}-D, it needs 2-D"
        )
    vehicle = stages.get("vehicle", "single-integrator")
    if vehicle not in ("single-integrator", "unicycle"):
        raise InputError(
            "--vehicle: --backend mujoco runs holonomic bodies (single-integrator) or unicycles; "
            f"got {vehicle!r}"
        )
    for name, (kind, opt) in option_table().items():
        if kind == "vehicle" and name in stages and name not in _KEPT_VEHICLE_OPTIONS:
            raise InputError(f"{opt.flag}: --backend mujoco does not take it (the bodies' servos replace it)")
    if vehicle != "unicycle" and "look_ahead" in stages:
        raise InputError(
            "--look-ahead: holonomic MuJoCo bodies have no look-ahead point (use --vehicle unicycle)"
        )
    if args.compensate_lag and vehicle == "unicycle":
        raise InputError("--compensate-lag is for holonomic bodies (a unicycle drives its look-ahead point)")
    if args.record_every not in (None, 1):
        raise InputError("--record-every: --backend mujoco records every control step")
    out = dict(stages)
    if out.get("robot_radius") is None:
        out["robot_radius"] = float(formation.robot_radius or DEFAULT_ROBOT_RADIUS)
    return out


def run_mujoco_args(args, scenario, stages: dict):
    """:func:`~newtonform.backends.mujoco.run_mujoco` with the run of ``scenario`` and the flags of ``args``.

    ``stages`` are :func:`mujoco_stages`'s (checked). Returns the
    :class:`~newtonform.backends.mujoco.MujocoTrajectory`, its ``meta`` the run's seed,
    start and version.
    """
    import numpy as np

    from .._version import __version__
    from ..backends.mujoco import run_mujoco

    formation = scenario.formation
    seed = scenario.get("seed")
    init = scenario.get("init")
    x0 = scenario.initial_positions
    rest = dict(stages)
    vehicle = rest.pop("vehicle", "single-integrator")
    heading = rest.pop("initial_heading", None)
    radius = rest.pop("robot_radius")
    if vehicle == "unicycle" and init is None:
        # the safety stage keeps the discs of radius r + look-ahead around the driven points
        # apart (run_mujoco): a random start where they already overlap leaves it no move
        from ..simulation import random_initial_positions

        guard = radius + float(rest.get("look_ahead") or 2.0 * radius)
        x0 = random_initial_positions(
            formation, rng=seed, box=(0.0, scenario.get("box")), world=rest.get("world"), robot_radius=guard
        )
    headings = scenario.initial_headings
    if headings is None and heading is not None:
        headings = np.full(formation.n_robots, float(heading))
    options = {
        key: value
        for key, value in (
            ("control_period", args.control_period),
            ("timestep", args.physics_step),
            ("servo_time", args.servo_time),
            ("look_ahead", rest.pop("look_ahead", None)),
        )
        if value is not None
    }
    traj = run_mujoco(
        formation,
        x0,
        n_steps=scenario.get("steps"),
        base="unicycle" if vehicle == "unicycle" else "holonomic",
        robot_radius=radius,
        world=rest.pop("world", None),
        headings=headings,
        compensate_lag=bool(args.compensate_lag),
        step_size=scenario.get("step_size"),
        tolerance=scenario.get("tolerance"),
        window=scenario.get("window"),
        method=scenario.get("method"),
        seed=seed,
        **options,
        **rest,
    )
    traj.meta = {
        "seed": seed,
        "init": init if isinstance(init, str) or init is None else "inline",
        "box": None if init is not None else scenario.get("box"),
        "step_size": scenario.get("step_size"),
        "version": __version__,
    }
    return traj
