"""``newtonform simulate``: one run, written as CSV, JSON and figures."""

from __future__ import annotations

from .._tolerances import DEFAULT_TOLERANCE
from .._version import __version__
from ..io import read_positions_csv, write_json, write_positions_csv, write_trajectory_csv
from ..simulation import DEFAULT_WINDOW, random_initial_positions, simulate
from ._common import (
    add_stage_arguments,
    add_storage_argument,
    formation_arg,
    make_output_dir,
    nonneg_int,
    positive_float,
    positive_int,
    prepare_output_dir,
    stage_arguments,
)
from ._flags import flags_for, option_flags
from ._progress import add_progress_argument, progress_enabled

__all__ = ["add_parser", "run", "default_record_every", "FINAL_POSITIONS", "RECORD_BUDGET"]

#: The last positions of a run, in the CSV format of ``--init`` (to continue the run).
FINAL_POSITIONS = "final_positions.csv"

#: Robot-steps recorded by default: a longer run records every ``ceil(steps x robots / budget)``
#: steps (``--record-every``), so a 20,000-robot run does not store every step.
RECORD_BUDGET = 2_000_000


def default_record_every(n_steps: int, n_robots: int) -> int:
    """``--record-every``'s default: the smallest K >= 1 with ``(n_steps / K) n_robots <= RECORD_BUDGET``."""
    return max(1, -(-n_steps * n_robots // RECORD_BUDGET))


def add_parser(sub) -> None:
    from ..laws import LAWS

    p = sub.add_parser(
        "simulate",
        help="simulate one formation run",
        description="Simulate one run and write trajectory.csv, final_positions.csv (for --init), "
        "trajectory.npz (what 'newtonform animate' "
        "reads), summary.json and figures to DIR. Every "
        "stage of the step pipeline (sensing, law, safety, vehicle, schedule, step rule) and each of "
        "its options can be set.",
    )
    p.add_argument(
        "--formation",
        required=True,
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
        default="newton-pairwise",
        choices=LAWS.names(),
        help="formation law (default: newton-pairwise)",
    )
    p.add_argument(
        "--step-size",
        type=positive_float,
        default=0.01,
        metavar="LAMBDA",
        help="step size lambda (default: 0.01)",
    )
    p.add_argument(
        "--steps", type=nonneg_int, default=1400, metavar="N", help="number of steps (default: 1400)"
    )
    p.add_argument(
        "--tolerance",
        type=positive_float,
        default=DEFAULT_TOLERANCE,
        help=f"convergence tolerance on the max pair error (default: {DEFAULT_TOLERANCE})",
    )
    p.add_argument(
        "--window",
        type=positive_int,
        default=DEFAULT_WINDOW,
        metavar="N",
        help="final steps of the steady-state error; with noise or a --path, a run converges only if "
        f"all of them are below the tolerance (default: {DEFAULT_WINDOW})",
    )
    add_storage_argument(p)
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
        "DIR/final_positions.csv of an earlier run, to continue it)",
    )
    p.add_argument(
        "--seed",
        type=nonneg_int,
        default=None,
        metavar="S",
        help="seed of the random start (numpy.random.default_rng(S), unless --init) and of the random "
        "conditions (noise, lost messages, asynchrony) (default: 0)",
    )
    p.add_argument(
        "--box",
        type=positive_float,
        default=10.0,
        metavar="L",
        help="random starts are uniform in [0, L]^dim, outside the obstacles of --world and at least "
        "twice the robot radius apart (default: 10)",
    )
    add_stage_arguments(p, lists=False)
    p.add_argument(
        "--output-dir",
        required=True,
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


def run(args) -> int:
    formation = formation_arg(args.formation, args.distance_storage)
    stages = stage_arguments(args, lists=False)
    seed = 0 if args.seed is None else args.seed
    if args.graph is not None:
        from ..graphs import with_graph

        formation = with_graph(formation, args.graph, seed=seed)
    if args.init:
        x0 = read_positions_csv(args.init, n_robots=formation.n_robots, dim=formation.dim)
    else:
        x0 = random_initial_positions(
            formation,
            rng=seed,
            box=(0.0, args.box),
            world=stages.get("world"),
            robot_radius=stages.get("robot_radius"),
        )
    from ..pipeline import build_pipeline

    with flags_for(option_flags()):  # refuse bad options before any output
        build_pipeline(formation, method=args.method, **stages)
    if args.animation is not None:
        from ..animation import check_animation_path

        check_animation_path(args.animation)
    prepare_output_dir(args.output_dir)  # checked now, created once the run has succeeded
    traj = simulate(
        formation,
        x0,
        n_steps=args.steps,
        step_size=args.step_size,
        method=args.method,
        seed=seed,
        tolerance=args.tolerance,
        window=args.window,
        record_every=args.record_every or default_record_every(args.steps, formation.n_robots),
        progress=progress_enabled(args),
        meta={
            "seed": seed,
            "init": args.init,
            "box": None if args.init else args.box,
            "step_size": args.step_size,
            "version": __version__,
        },
        **stages,
    )
    out = make_output_dir(args.output_dir)
    write_trajectory_csv(traj.steps, traj.positions, out / "trajectory.csv")
    write_positions_csv(traj.final_positions, out / FINAL_POSITIONS)  # what --init reads
    traj.save(out / "trajectory.npz")
    write_json(traj.summary(), out / "summary.json")
    if not args.no_figures:
        _figures(traj, out)
    else:
        _remove_old_figures(out)
    print(f"{traj.message}")
    print(f"wrote {out}")
    if args.animation is not None:
        from ..animation import save_animation

        print(f"wrote {save_animation(traj, args.animation, progress=progress_enabled(args))}")
    return 0


def _figures(traj, out) -> None:
    from ..plotting.trajectory import save_run_figures

    save_run_figures(traj, out)


def _remove_old_figures(out) -> None:
    """Delete the figures an earlier run left in ``out``: they would not show this run."""
    from ..plotting.trajectory import RUN_FIGURES

    for name in RUN_FIGURES.values():
        (out / name).unlink(missing_ok=True)
