"""Argument helpers shared by the subcommands."""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

from ..exceptions import InputError, ParameterError
from ..formation import Formation
from ..options import Option
from ..shapes import get_formation

__all__ = [
    "positive_float",
    "positive_int",
    "nonneg_int",
    "int_arg",
    "seed_int",
    "path_arg",
    "option_type",
    "formation_arg",
    "add_storage_argument",
    "prepare_output_dir",
    "make_output_dir",
    "add_stage_arguments",
    "stage_arguments",
]


def option_type(option: Option):
    """An argparse ``type`` that parses and checks a flag's text with ``option`` (its one range check)."""

    def parse(text: str):
        try:
            return option.parse(text)
        except ParameterError as exc:
            raise argparse.ArgumentTypeError(exc.render(lambda name: "").strip()) from None

    parse.__name__ = option.type.__name__  # argparse names the type in some messages
    return parse


#: argparse types of the common kinds of flag (every one finite and bounded, see :class:`Option`).
positive_float = option_type(Option("value", float, None, "", low=0.0, low_open=True))
positive_int = option_type(Option("value", int, None, "", low=1))
nonneg_int = option_type(Option("value", int, None, "", low=0))
int_arg = option_type(Option("value", int, None, ""))
#: A seed of ``numpy.random.default_rng`` / ``SeedSequence``: any int64 >= 0.
seed_int = option_type(Option("seed", int, None, "", low=0, high=2**63 - 1))


def path_arg(text: str) -> str:
    """argparse type of a file or directory flag: any path but an empty one (which means ``.``)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(
            f"must be a path; got {text!r} (write '.' for the current directory)"
        )
    return text


def formation_arg(value: str, distance_storage: str = "matrix") -> Formation:
    """A built-in formation name, or a path to a YAML formation file, with that distance storage."""
    p = Path(value)
    if p.suffix.lower() in (".yaml", ".yml") or p.exists():
        return Formation.from_file(p, distance_storage=distance_storage)
    return get_formation(value, distance_storage=distance_storage)


def add_storage_argument(parser) -> None:
    """Add ``--distance-storage {auto,matrix,template}`` (``Formation.from_points``'s keyword)."""
    from ..formation import STORAGE_CHOICES

    parser.add_argument(
        "--distance-storage",
        choices=STORAGE_CHOICES,
        default="auto",
        help="how the formation holds its desired distances: an N x N matrix, or only its template "
        "(distances computed pair by pair: O(N) memory, for large N); auto: template for formations "
        "given by points (built-ins, files with 'points'), matrix for files with 'distances' "
        "(default: auto)",
    )


def prepare_output_dir(path: str) -> Path:
    """Check that ``path`` can become the output directory, without creating anything.

    ``path`` must be a directory or not exist yet, and its nearest existing ancestor
    must be a writable directory. Call :func:`make_output_dir` once the inputs have
    validated and the results are ready to write, so a refusal leaves nothing behind.
    """
    if not str(path).strip():
        raise InputError(
            f"output directory {str(path)!r} is empty: give a directory name ('.' for the current directory)"
        )
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InputError(f"output directory {str(out)!r} is not writable: it is a file")
    probe = out
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(f"output directory {str(out)!r} is not writable: {str(probe)!r} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(
            f"output directory {str(out)!r} is not writable: permission denied on {str(probe)!r}"
        )
    return out


def make_output_dir(path) -> Path:
    """Create the output directory ``path`` (checked by :func:`prepare_output_dir`) and probe it."""
    out = prepare_output_dir(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=out, prefix=".write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InputError(f"output directory {str(out)!r} is not writable: {exc.strerror or exc}") from None
    return out


def add_stage_arguments(parser, *, lists: bool) -> None:
    """Add a flag for every stage choice and every option of every registered stage.

    The flags come from the registries (:func:`newtonform.pipeline.option_table`):
    ``--sensing``, ``--safety``, ``--vehicle``, ``--schedule``, ``--step-rule`` and
    one per option (``--weighting``, ``--gain``, ``--noise-std``, ...). With
    ``lists`` each takes a comma-separated list (a sweep axis).
    """
    from ..pipeline import STAGE_KEYWORDS, option_table, registries

    regs = registries()
    g = parser.add_argument_group(
        "pipeline stages and their options" + (" (comma-separated lists: grid axes)" if lists else "")
    )
    for kind, keyword in STAGE_KEYWORDS.items():
        if kind == "law":
            continue
        reg = regs[kind]
        g.add_argument(
            "--" + keyword.replace("_", "-"),
            dest=keyword,
            default=None,
            metavar="LIST" if lists else "NAME",
            help=f"{kind.replace('_', ' ')} stage: {', '.join(reg.names())} (default: {reg.default})",
        )
    for name, (kind, opt) in option_table().items():
        takers = [n for n, cls in regs[kind].items() if any(o.name == name for o in cls.options)]
        if opt.default is not None:
            default = f"; default: {opt.default}"
        else:  # no fixed default: the option's help says what the stage does without it
            default = "" if "default" in opt.help else "; default: none"
        g.add_argument(
            opt.flag,
            dest=name,
            default=None,
            metavar="LIST" if lists else "X",
            help=f"{opt.help} ({', '.join(takers)}; {opt.describe_range()}{default})",
        )


def stage_arguments(args, *, lists: bool) -> dict:
    """The stage choices and options given on the command line, parsed (lists split at commas)."""
    from ..pipeline import STAGE_KEYWORDS, option_table

    out = {}
    for kind, keyword in STAGE_KEYWORDS.items():
        text = getattr(args, keyword, None) if kind != "law" else None
        if text is not None:
            items = [s.strip() for s in text.split(",")] if lists else [text.strip()]
            if not all(items):
                raise InputError(
                    f"--{keyword.replace('_', '-')}: expected a comma-separated list; got {text!r}"
                )
            out[keyword] = items if lists else items[0]
    for name, (_, opt) in option_table().items():
        text = getattr(args, name, None)
        if text is None:
            continue
        items = text.split(",") if lists else [text]
        if lists and not all(s.strip() for s in items):
            raise InputError(f"{opt.flag}: expected a comma-separated list; got {text!r}")
        values = [opt.parse(s) for s in items]
        out[name] = values if lists else values[0]
    return out
