"""``newtonform robotarium export``: write an experiment the Robotarium accepts."""

from __future__ import annotations

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    from ..robotarium import constants as C
    from ..robotarium._main_template import BARRIERS_CODE, MAPPINGS_CODE
    from ..robotarium.formation_law import LAWS
    from ._common import nonneg_int, positive_float, positive_int

    barriers, mappings = tuple(BARRIERS_CODE), tuple(MAPPINGS_CODE)

    p = sub.add_parser(
        "robotarium",
        help="experiments for the Robotarium's robots",
        description="Experiments for the Robotarium (docs/robotarium.md).",
    )
    actions = p.add_subparsers(dest="action", metavar="ACTION")
    actions.required = True
    e = actions.add_parser(
        "export",
        help="write an experiment (main.py and formation_law.py) for the Robotarium",
        description="Write an experiment for the Robotarium: main.py (written against its "
        "simulator rps) and formation_law.py (the law in plain NumPy), at the Robotarium's "
        "units, arena and limits, importing only what the Robotarium offers.",
    )
    e.add_argument("--formation", required=True, help="a built-in 2-D formation name or a YAML file")
    e.add_argument("--output-dir", required=True, help="directory for the experiment's files")
    e.add_argument(
        "--law", choices=tuple(LAWS), default="newton-robust", help="the law (default: newton-robust)"
    )
    e.add_argument(
        "--barrier",
        choices=barriers,
        default="si-with-boundary",
        help="rps's barrier certificate (default: si-with-boundary)",
    )
    e.add_argument(
        "--mapping",
        choices=mappings,
        default="projection",
        help="rps's map to unicycle commands: projection (create_si_to_uni_mapping) or dynamics "
        "(create_si_to_uni_dynamics) (default: projection)",
    )
    e.add_argument(
        "--size",
        type=positive_float,
        default=1.0,
        help=f"metres between the formation's two farthest robots, at most {C.MAX_FORMATION_SIZE:g} "
        "(default: 1.0)",
    )
    e.add_argument(
        "--speed", type=positive_float, default=0.1, help="the law's top speed in m/s (default: 0.1)"
    )
    e.add_argument(
        "--tolerance",
        type=positive_float,
        default=0.02,
        help="metres: the experiment ends once the max pair error stays below it (default: 0.02)",
    )
    e.add_argument(
        "--max-iterations", type=positive_int, default=3000, help="iterations at most (default: 3000)"
    )
    e.add_argument("--seed", type=nonneg_int, default=0, help="seed of the initial poses (default: 0)")
    e.add_argument("--overwrite", action="store_true", help="replace existing experiment files")
    e.set_defaults(run=run)


def run(args) -> int:
    from ..robotarium.export import export_experiment
    from ._common import formation_arg, prepare_output_dir

    out = prepare_output_dir(args.output_dir)
    exp = export_experiment(
        formation_arg(args.formation),
        out,
        law=args.law,
        barrier=args.barrier,
        mapping=args.mapping,
        size=args.size,
        speed=args.speed,
        tolerance=args.tolerance,
        max_iterations=args.max_iterations,
        seed=args.seed,
        overwrite=args.overwrite,
    )
    print(
        f"wrote {', '.join(str(p) for p in exp.files)}: {exp.formation.name!r} ({exp.formation.n_robots} "
        f"robots, scaled by {exp.scale:.4g} to {args.size:g} m), law {exp.law}, barrier {exp.barrier}, "
        f"mapping {exp.mapping}; run it with: python {exp.main_script.name} (rps on the path)"
    )
    return 0
