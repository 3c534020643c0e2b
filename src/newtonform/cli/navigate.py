"""``newtonform navigate``: one robot, stationary targets (eq. 9-10)."""

from __future__ import annotations

import numpy as np

from .._atomic import staged_directory
from ..exceptions import InputError
from ..io import write_json, write_positions_csv
from ..navigation import navigate
from ._common import nonneg_int, path_arg, positive_float, prepare_output_dir
from ._flags import flags_for

__all__ = ["add_parser", "run"]

PAPER_TARGETS = "1,1;2,3;3,8"
#: Paths or targets beyond this magnitude are not drawn (the zero curves overflow).
PLOT_LIMIT = 1e12


def _points(text: str, what: str):
    """The points written as ``'1,1;2,3'``; errors number them from 1, as the docs and the paper do."""
    items = text.split(";")
    pts = []
    for k, item in enumerate(items, start=1):
        if not item.strip():
            raise InputError(f"{what}: point {k} of {len(items)} is empty in {text!r} (write 'X,Y;X,Y;...')")
        try:
            pts.append([float(v) for v in item.split(",")])
        except ValueError:
            raise InputError(
                f"{what}: point {k} ({item.strip()!r}) must be numbers like '1,1'; got {text!r}"
            ) from None
    if len({len(p) for p in pts}) != 1:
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
        type=path_arg,
        metavar="DIR",
        help="directory for path.csv, navigation.json and navigation.png (created if missing)",
    )
    p.set_defaults(run=run)


def run(args) -> int:
    targets = _points(args.targets, "--targets")
    (start,) = _points(args.start, "--start")[:1]
    prepare_output_dir(args.output_dir)  # checked now, created once the navigation has run
    flags = {
        n: "--" + n.replace("_", "-") for n in ("targets", "start", "step_size", "max_steps", "tolerance")
    }
    with flags_for(flags):
        res = navigate(
            targets, start, step_size=args.step_size, tolerance=args.tolerance, max_steps=args.max_steps
        )
    with staged_directory(args.output_dir) as stage:  # every file or none
        write_positions_csv(res.path, stage.path("path.csv"))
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
            stage.path("navigation.json"),
        )
        extent = float(np.abs(np.vstack([res.path, res.target_function.targets])).max())
        note = None
        stage.remove("navigation.png")  # an earlier run's figure, unless this run draws one
        if res.target_function.n == 2 and extent > PLOT_LIMIT:
            note = f"no figure: the path reaches {extent:.3g}, beyond the plottable range {PLOT_LIMIT:g}"
        elif res.target_function.n == 2:
            from ..plotting.navigation import plot_navigation
            from ..plotting.trajectory import new_axes, save_figure

            ax = new_axes()
            plot_navigation(res, ax=ax)
            save_figure(ax, stage.path("navigation.png"))
    out = stage.target
    if note is not None:
        print(note)
    print(res.message)
    print(f"wrote {out}")
    return 0
