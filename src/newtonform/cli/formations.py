"""``newtonform formations``: list the built-in formations."""

from __future__ import annotations

from ..shapes import get_formation, list_formations


def add_parser(sub) -> None:
    p = sub.add_parser(
        "formations",
        help="list the built-in formations",
        description="List the built-in formations (use a name or a YAML file "
        "wherever --formation is asked for).",
    )
    p.add_argument("--robots", action="store_true", help="also print each fixed shape's template points")
    p.set_defaults(run=run)


def run(args) -> int:
    for e in list_formations():
        print(f"{e.pattern:<22} {e.description}")
        if args.robots and "N" not in e.pattern and "RxC" not in e.pattern:
            f = get_formation(e.pattern)
            for i, p in enumerate(f.template):
                print(f"    robot {i}: ({', '.join(f'{v:.6g}' for v in p)})")
    return 0
