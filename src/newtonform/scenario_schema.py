"""The table of scenario keys in docs/scenarios.md, written from the keys' declarations.

The page's table lies between two marker lines; :func:`render_page` replaces what is
between them with :func:`schema_table`, so the page lists exactly the keys that
:func:`newtonform.scenario.scenario_keys` declares (a test compares them). Rewrite
the page after declaring an option::

    python -m newtonform.scenario_schema docs/scenarios.md
"""

from __future__ import annotations

import sys
from pathlib import Path

from .scenario import FILE_KEYS, INLINE_KEYS, SIMULATE_ONLY_KEYS, SWEEP_FIELDS, scenario_keys

__all__ = ["BEGIN", "END", "schema_table", "render_page", "write_page", "main"]

BEGIN = "<!-- scenario keys: begin (written by python -m newtonform.scenario_schema) -->"
END = "<!-- scenario keys: end -->"

#: What the text value of a file key is.
_FILES = {
    "formation": "a built-in name, or a formation file",
    "init": "a CSV file",
    "world": "a world file",
    "path": "a path file",
}


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _default(key: str, default) -> str:
    if key == "formation":
        return "required"
    if default is None:
        return "`null`"
    if isinstance(default, float) and default == float("inf"):
        return "`.inf`"
    return f"`{default}`"


def schema_table() -> str:
    """The Markdown tables of every scenario key: the run's, then each stage kind's."""
    from .pipeline import STAGE_KEYWORDS, registries

    regs = registries()
    keys = scenario_keys()
    head = "| key | flag | value | default | meaning |\n|---|---|---|---|---|\n"
    groups: dict[str, list[str]] = {}
    for name, k in keys.items():
        opt = k.option
        value = opt.describe_range()
        if name in FILE_KEYS:
            value = f"{_FILES[name]} (relative to the scenario's folder)"
        if name in INLINE_KEYS:
            value += f"; or inline: {INLINE_KEYS[name]}"
        meaning = opt.help
        if k.group != "run" and not k.is_choice:
            takers = [n for n, c in regs[k.group].items() if any(o.name == name for o in c.options)]
            meaning += f" (taken by {', '.join(takers)})"
        notes = []
        if name in SWEEP_FIELDS:
            notes.append(f"a sweep also reads it as `{SWEEP_FIELDS[name]}`")
        if name in SIMULATE_ONLY_KEYS:
            notes.append("simulate only")
        if notes:
            meaning += "; " + "; ".join(notes)
        row = (
            f"| `{name}` | `{opt.flag}` | {_cell(value)} | {_default(name, opt.default)} | {_cell(meaning)} |"
        )
        groups.setdefault(k.group, []).append(row)
    parts = ["### The run\n\n" + head + "\n".join(groups.pop("run")) + "\n"]
    for kind, rows in groups.items():
        title = f"### The {regs[kind].label} stage (`{STAGE_KEYWORDS[kind]}`)"
        parts.append(f"{title}\n\n{head}" + "\n".join(rows) + "\n")
    return "\n".join(parts)


def render_page(text: str) -> str:
    """``text`` (the page) with the part between :data:`BEGIN` and :data:`END` rewritten."""
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        raise ValueError(f"the page must hold the lines {BEGIN!r} and {END!r} once each, in that order")
    before, rest = text.split(BEGIN)
    after = rest.split(END)[1]
    return f"{before}{BEGIN}\n\n{schema_table()}\n{END}{after}"


def write_page(path) -> bool:
    """Rewrite the table of the page ``path``; returns whether its text changed."""
    path = Path(path)
    old = path.read_text(encoding="utf-8")
    new = render_page(old)
    if new != old:
        path.write_text(new, encoding="utf-8")
    return new != old


def main(argv: list[str] | None = None) -> int:
    """``python -m newtonform.scenario_schema PAGE.md``: rewrite the page's table."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m newtonform.scenario_schema docs/scenarios.md", file=sys.stderr)
        return 2
    changed = write_page(argv[0])
    print(f"{'rewrote' if changed else 'unchanged'}: {argv[0]}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
