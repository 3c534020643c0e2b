"""``newtonform reproduce``: the paper's section III simulations and report."""

from __future__ import annotations

from ..reproduce import reproduce_paper
from ._common import path_arg, prepare_output_dir
from ._progress import add_progress_argument, progress_enabled

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    p = sub.add_parser(
        "reproduce",
        help="reproduce the paper's simulations (figs 3-11) and report",
        description="Run the paper's three simulations (triangle fixed step, triangle adaptive, "
        "parallelogram adaptive; N = 6, lambda = 0.01), write figures like figs 3-11 and "
        "report.md comparing each claim with the measurement, plus the success fraction "
        "over seeded random starts.",
    )
    p.add_argument(
        "--output-dir",
        required=True,
        type=path_arg,
        metavar="DIR",
        help="directory for report.md and the figures (created if missing)",
    )
    p.add_argument(
        "--trials", type=int, default=100, metavar="N", help="seeded random starts per run (default: 100)"
    )
    add_progress_argument(p)
    p.set_defaults(run=run)


def run(args) -> int:
    if args.trials < 1:
        from ..exceptions import InputError

        raise InputError(f"--trials must be at least 1; got {args.trials}")
    prepare_output_dir(args.output_dir)
    from ..reproduce import check_paper_memory

    check_paper_memory(args.trials)
    path = reproduce_paper(args.output_dir, n_trials=args.trials, progress=progress_enabled(args))
    print(f"wrote {path}")
    return 0
