"""``newtonform formations``: list the built-in formations, or check one's rigidity."""

from __future__ import annotations

from ..shapes import get_formation, list_formations

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    p = sub.add_parser(
        "formations",
        help="list the built-in formations, or check a formation's rigidity",
        description="List the built-in formations (use a name or a YAML file "
        "wherever --formation is asked for). With --check, print the rigidity report "
        "of one formation instead.",
    )
    p.add_argument("--robots", action="store_true", help="also print each fixed shape's template points")
    p.add_argument(
        "--check",
        metavar="FILE_OR_NAME",
        help="print whether the formation's graph (a built-in name or a YAML file) is rigid, "
        "minimally, redundantly and globally rigid at its template",
    )
    p.set_defaults(run=run)


def run(args) -> int:
    if args.check is not None:
        from ..rigidity import analyze_rigidity
        from ._common import formation_arg

        print(analyze_rigidity(formation_arg(args.check)).summary())
        return 0
    for e in list_formations():
        print(f"{e.pattern:<22} {e.description}")
        if args.robots and "N" not in e.pattern and "RxC" not in e.pattern:
            f = get_formation(e.pattern)
            for i, p in enumerate(f.template):
                print(f"    robot {i}: ({', '.join(f'{v:.6g}' for v in p)})")
    return 0
