"""``newtonform simulate``: one run, written as CSV, JSON and figures."""

from __future__ import annotations

from pathlib import Path

from .._atomic import staged_directory
from .._tolerances import DEFAULT_TOLERANCE
from ..exceptions import InputError
from ..io import write_json, write_positions_csv, write_trajectory_csv
from ..scenario import FLAGS, RECORD_BUDGET, SCENARIO_FILE, Scenario, default_record_every, load_scenario
from ..simulation import DEFAULT_WINDOW
from ._common import (
    add_stage_arguments,
    add_storage_argument,
    nonneg_int,
    path_arg,
    positive_float,
    positive_int,
    prepare_output_dir,
    seed_int,
    stage_arguments,
)
from ._flags import flags_for, option_flags
from ._mujoco import add_backend_arguments, mujoco_stages, run_mujoco_args
from ._progress import add_progress_argument, progress_enabled

__all__ = [
    "add_parser",
    "run",
    "write_run_directory",
    "scenario_from_args",
    "default_record_every",
    "FINAL_POSITIONS",
    "RECORD_BUDGET",
    "RUN_KEYS",
]

#: The last positions of a run, in the CSV format of ``--init`` (to continue the run).
FINAL_POSITIONS = "final_positions.csv"

#: The flags of a run besides the pipeline's stages: each is a scenario key (newtonform.scenario).
RUN_KEYS = (
    "formation",
    "distance_storage",
    "graph",
    "init",
    "box",
    "seed",
    "steps",
    "step_size",
    "tolerance",
    "window",
    "record_every",
    "method",
)


def add_parser(sub) -> None:
    from ..laws import LAWS

    p = sub.add_parser(
        "simulate",
        help="simulate one formation run",
        description="Simulate one run and write trajectory.csv, final_positions.csv (for --init), "
        "trajectory.npz (what 'newtonform animate' "
        "reads), summary.json, scenario.yaml (the run in one file, for --scenario) and figures to DIR. Every "
        "stage of the step pipeline (sensing, law, safety, vehicle, schedule, step rule) and each of "
        "its options can be set.",
    )
    p.add_argument(
        "--scenario",
        metavar="FILE.yaml",
        default=None,
        help="read the run from a scenario file (keys: the flags' names with underscores; see "
        "docs/scenarios.md); flags given as well override the file",
    )
    p.add_argument(
        "--formation",
        default=None,
        metavar="NAME_OR_FILE",
        help="a built-in name (see 'newtonform formations') or a YAML formation file",
    )
    p.add_argument(
        "--graph",
        default=None,
        metavar="GRAPH",
        help="replace the formation's graph: complete, knn-K (each robot and its K nearest in the "
        "template) or henneberg (minimally rigid, seeded by --seed); a sparse graph of a large "
        "formation runs at O(edges) per step (default: the formation's own graph)",
    )
    p.add_argument(
        "--method",
        default=None,
        choices=LAWS.names(),
        help="formation law (default: newton-pairwise)",
    )
    p.add_argument(
        "--step-size",
        type=positive_float,
        default=None,
        metavar="LAMBDA",
        help="step size lambda (default: 0.01)",
    )
    p.add_argument(
        "--steps", type=nonneg_int, default=None, metavar="N", help="number of steps (default: 1400)"
    )
    p.add_argument(
        "--tolerance",
        type=positive_float,
        default=None,
        help=f"convergence tolerance on the max pair error (default: {DEFAULT_TOLERANCE})",
    )
    p.add_argument(
        "--window",
        type=positive_int,
        default=None,
        metavar="N",
        help="final steps of the steady-state error; with noise or a --path, a run converges only if "
        f"all of them are below the tolerance (default: {DEFAULT_WINDOW})",
    )
    add_storage_argument(p)
    p.set_defaults(distance_storage=None)  # the scenario's default applies unless given
    p.add_argument(
        "--record-every",
        type=positive_int,
        default=None,
        metavar="K",
        help="record the positions every K steps (and the last step): trajectory.csv, trajectory.npz and "
        f"the figures hold those (default: 1, or fewer records when steps x robots exceed "
        f"{RECORD_BUDGET:,}: every ceil(steps x robots / {RECORD_BUDGET:,}) steps)",
    )
    p.add_argument(
        "--init",
        metavar="FILE.csv",
        help="initial positions: header x1,x2[,x3...], one row per robot in index order (such as "
        "DIR/final_positions.csv of an earlier run, to continue it); a last column 'heading' gives "
        "each unicycle's heading at step 0 in radians",
    )
    p.add_argument(
        "--seed",
        type=seed_int,
        default=None,
        metavar="S",
        help="seed of the random start (numpy.random.default_rng(S), unless --init) and of the random "
        "conditions (noise, lost messages, asynchrony) (default: 0)",
    )
    p.add_argument(
        "--box",
        type=positive_float,
        default=None,
        metavar="L",
        help="random starts are uniform in [0, L]^dim, outside the obstacles of --world and at least "
        "twice the robot radius apart; not with --init (default: 10)",
    )
    add_stage_arguments(p, lists=False)
    add_backend_arguments(p)
    p.add_argument(
        "--output-dir",
        required=True,
        type=path_arg,
        metavar="DIR",
        help="directory for the results (created if missing; files of an earlier run there are replaced)",
    )
    p.add_argument(
        "--no-figures",
        action="store_true",
        help="skip the PNG figures (and delete those of an earlier run in DIR)",
    )
    p.add_argument(
        "--animation",
        metavar="FILE",
        default=None,
        help="also write an animation of the run: FILE.gif, FILE.mp4 (extra 'video') or FILE.html, "
        "with the defaults of 'newtonform animate'",
    )
    add_progress_argument(p)
    p.set_defaults(run=run)


def scenario_from_args(args) -> Scenario:
    """The run's :class:`~newtonform.scenario.Scenario`: ``--scenario`` (if given) overridden by the flags."""
    given = {k: getattr(args, k) for k in RUN_KEYS if getattr(args, k) is not None}
    given.update(stage_arguments(args, lists=False))
    if args.scenario is None and "formation" not in given:
        raise InputError("simulate needs --formation (or --scenario FILE.yaml)")
    base = load_scenario(args.scenario) if args.scenario is not None else None
    return Scenario.from_dict(given, source=FLAGS, under=base).validate()


def run(args) -> int:
    run_flags = {
        **option_flags(),
        "step_size": "--step-size",
        "n_steps": "--steps",
        "tolerance": "--tolerance",
        "window": "--window",
        "record_every": "--record-every",
    }
    with flags_for(run_flags):  # errors name the flags
        scenario = scenario_from_args(args)  # refuses bad input before any output
        stages = mujoco_stages(args, scenario.formation, scenario.stage_keywords())  # --backend mujoco
    if args.animation is not None:
        from ..animation import check_animation_path

        check_animation_path(args.animation)
    prepare_output_dir(args.output_dir)  # checked now, created once the run has succeeded
    with flags_for(run_flags):  # the run's own checks (scene, reach) name flags too
        if args.backend == "mujoco":
            traj = run_mujoco_args(args, scenario, stages)
        else:
            traj = scenario.simulate(progress=progress_enabled(args))
    # scenario.yaml reruns the builtin engine: a MuJoCo run directory has none
    keep = None if args.backend == "mujoco" else scenario
    out = write_run_directory(traj, args.output_dir, figures=not args.no_figures, scenario=keep)
    print(f"{traj.message}")
    print(f"wrote {out}")
    if args.animation is not None:
        from ..animation import save_animation

        print(f"wrote {save_animation(traj, args.animation, progress=progress_enabled(args))}")
    return 0


def write_run_directory(traj, output_dir, *, figures: bool = True, scenario: Scenario | None = None) -> Path:
    """Write the files of a run into ``output_dir``, all of them or none.

    ``trajectory.csv``, ``final_positions.csv`` (what ``--init`` reads), ``trajectory.npz``
    (what ``newtonform animate`` reads), ``summary.json``, with ``scenario`` its
    ``scenario.yaml`` (``--scenario DIR/scenario.yaml`` runs the same simulation again)
    and, with ``figures``, the PNG figures (without: the figures of an earlier run there
    are deleted, they would not show this run). The files are written into a staging directory and moved into
    ``output_dir`` once every one is complete (:func:`newtonform._atomic.staged_directory`):
    a failure part way (a full disk) leaves the directory as it was. To add a file, write it
    to ``stage.path(NAME)`` below.

    Returns
    -------
    pathlib.Path
        ``output_dir``.
    """
    from ..plotting.trajectory import RUN_FIGURES, save_run_figures

    with staged_directory(output_dir) as stage:
        write_trajectory_csv(traj.steps, traj.positions, stage.path("trajectory.csv"))
        write_positions_csv(traj.final_positions, stage.path(FINAL_POSITIONS))
        traj.save(stage.path("trajectory.npz"))
        write_json(traj.summary(), stage.path("summary.json"))
        if scenario is not None:
            scenario.write(stage.path(SCENARIO_FILE))
        if figures:
            save_run_figures(traj, stage.root)
        else:
            stage.remove(*RUN_FIGURES.values())
    return Path(output_dir)
