"""``newtonform navigate``: one robot, stationary targets (eq. 9-10)."""

from __future__ import annotations

import numpy as np

from ..exceptions import InputError
from ..io import write_json, write_positions_csv
from ..navigation import navigate
from ._common import make_output_dir, nonneg_int, positive_float, prepare_output_dir

__all__ = ["add_parser", "run"]

PAPER_TARGETS = "1,1;2,3;3,8"
#: Paths or targets beyond this magnitude are not drawn (the zero curves overflow).
PLOT_LIMIT = 1e12


def _points(text: str, what: str):
    try:
        pts = [[float(v) for v in p.split(",")] for p in text.split(";") if p.strip()]
    except ValueError:
        raise InputError(f"{what} must be numbers like '1,1;2,3'; got {text!r}") from None
    if not pts or len({len(p) for p in pts}) != 1:
        raise InputError(f"{what} must be points of equal dimension like '1,1;2,3'; got {text!r}")
    return pts


def add_parser(sub) -> None:
    p = sub.add_parser(
        "navigate",
        help="Newton navigation of one robot to stationary targets",
        description="Build Erkmen's target function for the targets (default: the paper's "
        "example (1,1), (2,3), (3,8)), move a robot by Newton steps and draw the zero curves of "
        "the target function with the path.",
    )
    p.add_argument(
        "--targets",
        default=PAPER_TARGETS,
        metavar="X,Y;X,Y;...",
        help=f"target points (default: {PAPER_TARGETS})",
    )
    p.add_argument("--start", default="2.5,2", metavar="X,Y", help="start position (default: 2.5,2)")
    p.add_argument(
        "--step-size",
        type=positive_float,
        default=None,
        metavar="LAMBDA",
        help="limit each step to this length (default: full Newton steps)",
    )
    p.add_argument(
        "--max-steps", type=nonneg_int, default=100, metavar="N", help="stop after N steps (default: 100)"
    )
    p.add_argument(
        "--tolerance",
        type=positive_float,
        default=1e-9,
        help="a target is reached within this distance of it (default: 1e-09)",
    )
    p.add_argument(
        "--output-dir",
        required=True,
        metavar="DIR",
        help="directory for path.csv, navigation.json and navigation.png (created if missing)",
    )
    p.set_defaults(run=run)


def run(args) -> int:
    targets = _points(args.targets, "--targets")
    (start,) = _points(args.start, "--start")[:1]
    prepare_output_dir(args.output_dir)  # checked now, created once the navigation has run
    res = navigate(
        targets, start, step_size=args.step_size, tolerance=args.tolerance, max_steps=args.max_steps
    )
    out = make_output_dir(args.output_dir)
    write_positions_csv(res.path, out / "path.csv")
    write_json(
        {
            "targets": targets,
            "start": start,
            "status": res.status,
            "target": res.target_label,  # Z_1..Z_m, numbered from 1 like the paper
            "target_number": None if res.target_index is None else res.target_index + 1,
            "distance": res.distance,
            "n_steps": res.n_steps,
        },
        out / "navigation.json",
    )
    extent = float(np.abs(np.vstack([res.path, res.target_function.targets])).max())
    if res.target_function.n == 2 and extent > PLOT_LIMIT:
        print(f"no figure: the path reaches {extent:.3g}, beyond the plottable range {PLOT_LIMIT:g}")
    elif res.target_function.n == 2:
        from ..plotting.navigation import plot_navigation
        from ..plotting.trajectory import new_axes, save_figure

        ax = new_axes()
        plot_navigation(res, ax=ax)
        save_figure(ax, out / "navigation.png")
    print(res.message)
    print(f"wrote {out}")
    return 0
