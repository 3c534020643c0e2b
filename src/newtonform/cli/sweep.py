"""``newtonform sweep``: run a parameter sweep into a Parquet results directory.

The options build a :class:`newtonform.sweep.SweepSpec` and call
:func:`newtonform.sweep.run_sweep`. With ``--config FILE.yaml`` the file gives
the spec and any option given on the command line replaces that field.
"""

from __future__ import annotations

import argparse

from ..exceptions import InputError
from ..laws import LAWS
from ..sweep.run import SpecError, SweepSpec, run_sweep, sweep_status
from ..sweep.store import CORRUPT
from ._common import add_stage_arguments, path_arg, stage_arguments
from ._flags import flag_message, flags_for
from ._progress import progress_enabled

__all__ = ["add_parser", "run", "spec_from_args"]

#: Command-line option -> SweepSpec field.
_FIELDS = {
    "methods": "methods",
    "formations": "formations",
    "sizes": "sizes",
    "step_sizes": "step_sizes",
    "boxes": "boxes",
    "trials": "trials",
    "steps": "n_steps",
    "tolerance": "tolerance",
    "seed": "seed",
    "chunk_size": "chunk_size",
    "oscillation_window": "oscillation_window",
}


def _names(text: str) -> list[str]:
    items = [s.strip() for s in text.split(",")]
    if not all(items):
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of names, got {text!r}")
    return items


def _floats(text: str) -> list[float]:
    out = []
    for s in text.split(","):
        try:
            out.append(float(s))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{s.strip()!r} is not a number (in {text!r})") from None
    return out


def _sizes(text: str) -> list[int | str]:
    return [int(s) if s.isdigit() else s for s in _names(text)]


def add_parser(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="run many random trials over a grid of methods and settings",
        description="Run a sweep: methods x formations (x sizes) x step sizes x boxes x any stage and "
        "option of the pipeline (law options, sensing conditions, schedule, step rule), "
        "TRIALS random starts per cell, in parallel through Dask. One row per trial is "
        "written to a Parquet dataset in --results as chunks complete; running the same command "
        "again finishes an interrupted sweep. See docs/sweep.md.",
    )
    g = p.add_argument_group("grid (comma-separated lists; override --config)")
    g.add_argument("--methods", type=_names, metavar="LIST", help=f"methods: {', '.join(sorted(LAWS))}")
    g.add_argument(
        "--formations",
        type=_names,
        metavar="LIST",
        help="built-in names (see 'newtonform formations'), families such as polygon-N "
        "with --sizes, or YAML files",
    )
    g.add_argument(
        "--sizes",
        type=_sizes,
        metavar="LIST",
        help="sizes for family patterns: --formations polygon-N --sizes 4,6,8",
    )
    g.add_argument(
        "--step-sizes",
        "--step-size",
        dest="step_sizes",
        type=_floats,
        metavar="LIST",
        help="initial step sizes lambda (default 0.01)",
    )
    g.add_argument(
        "--boxes",
        type=_floats,
        metavar="LIST",
        help="box sizes L: initial positions uniform in [0, L]^dim (default 10)",
    )
    g.add_argument("--trials", type=int, metavar="N", help="random starts per cell (default 100)")
    g.add_argument("--steps", type=int, metavar="N", help="steps per trial (default 3000)")
    g.add_argument(
        "--tolerance",
        type=float,
        metavar="X",
        help="convergence tolerance on the max pair error (default 0.05)",
    )
    g.add_argument("--seed", type=int, metavar="N", help="master seed (default 0)")
    g.add_argument(
        "--chunk-size", type=int, metavar="N", help="trials per task and per results file (default 500)"
    )
    g.add_argument(
        "--oscillation-window",
        type=int,
        metavar="N",
        help="final steps over which oscillation is measured (default 100)",
    )
    add_stage_arguments(p, lists=True)
    p.add_argument("--config", metavar="FILE.yaml", help="read the sweep from a YAML file")
    p.add_argument(
        "--results", type=path_arg, metavar="DIR", help="results directory (required, unless --resume)"
    )
    p.add_argument(
        "--resume",
        type=path_arg,
        metavar="DIR",
        default=None,
        help="finish the sweep recorded in the results directory DIR (its _sweep.json): compute the "
        "trials it lacks, keep the rest; takes no grid options",
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        metavar="K",
        help="local cores to use (default: every core; 0: run in this process with its numba threads)",
    )
    p.add_argument(
        "--executor",
        choices=("auto", "threads", "processes"),
        default="auto",
        help="local runs: numba threads in this process, or a local Dask cluster of --workers processes "
        "(default auto: threads when every stage is compiled)",
    )
    where.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on an existing Dask cluster, e.g. tcp://HOST:8786"
    )
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar on stderr (default: when stderr is a terminal)",
    )
    p.set_defaults(run=run)


def spec_from_args(args) -> SweepSpec:
    """The :class:`SweepSpec` that the command-line options describe."""
    given = {field: getattr(args, opt) for opt, field in _FIELDS.items() if getattr(args, opt) is not None}
    axes = stage_arguments(args, lists=True)
    data = {}
    if args.config is not None:
        data = SweepSpec.from_yaml(args.config).to_dict()
    else:
        missing = [f"--{k}" for k in ("methods", "formations") if k not in given]
        if missing:
            raise InputError(f"sweep needs {' and '.join(missing)} (or --config FILE.yaml)")
    try:
        return SweepSpec(**SweepSpec.split({**data, **given, **axes}))
    except SpecError as exc:
        if exc.key in given or exc.key in axes:  # name the option the user typed
            flag = next((o for o, f in _FIELDS.items() if f == exc.key), exc.key).replace("_", "-")
            raise InputError(flag_message(f"--{flag}", exc)) from None
        raise


def _resume_target(args) -> str | None:
    """The results directory of ``--resume`` (refusing grid options beside it), or None."""
    if args.resume is None:
        if args.results is None:
            raise InputError("sweep needs --results DIR (or --resume DIR)")
        return None
    given = [f"--{o.replace('_', '-')}" for o in _FIELDS if getattr(args, o) is not None]
    given += [f"--{k.replace('_', '-')}" for k in stage_arguments(args, lists=True)]
    if args.config is not None:
        given.append("--config")
    if given:
        raise InputError(
            f"--resume takes the sweep recorded in {args.resume}; drop {', '.join(given)} "
            "(a different sweep goes into a new --results directory)"
        )
    if args.results is not None and args.results != args.resume:
        raise InputError(f"--resume {args.resume} and --results {args.results} name different directories")
    return args.resume


def run(args) -> int:
    resume = _resume_target(args)
    if resume is not None:
        from ..sweep.run import recorded_spec

        args.results = resume
        spec = recorded_spec(resume)
    else:
        spec = spec_from_args(args)
    before = sweep_status(args.results, spec).done_trials
    progress = progress_enabled(args)
    with flags_for({"workers": "--workers", "scheduler": "--scheduler"}):
        path = run_sweep(
            spec,
            args.results,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=progress,
            executor=args.executor,
        )
    status = sweep_status(path, spec)
    moved = getattr(path, "moved_aside", ())
    if moved:
        print(
            f"moved {len(moved)} corrupt chunk(s) aside to {path / CORRUPT} and ran them again: "
            f"{', '.join(moved)}"
        )
    print(f"results: {path}")
    print(
        f"trials: {status.done_trials - before} run now, {before} already there, "
        f"{status.total_trials} in the sweep "
        f"({len(spec.cells())} cell{'s' * (len(spec.cells()) != 1)} x {spec.trials} trials)"
    )
    return 0
