"""Argument helpers shared by the subcommands."""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path

from ..exceptions import InputError
from ..formation import Formation
from ..shapes import get_formation

__all__ = [
    "positive_float",
    "positive_int",
    "nonneg_int",
    "int_arg",
    "formation_arg",
    "add_storage_argument",
    "prepare_output_dir",
    "make_output_dir",
    "add_stage_arguments",
    "stage_arguments",
]


def positive_float(text: str) -> float:
    """argparse type: a finite float > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0; got {text!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0; got {text!r}")
    return v


def positive_int(text: str) -> int:
    """argparse type: an int >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1; got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1; got {text!r}")
    return v


def nonneg_int(text: str) -> int:
    """argparse type: an int >= 0."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0; got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0; got {text!r}")
    return v


def int_arg(text: str) -> int:
    """argparse type: any int."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number; got {text!r}") from None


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
    from ..options import parse_option_text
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
        items = [s for s in text.split(",")] if lists else [text]
        values = [parse_option_text(opt, s) for s in items]
        out[name] = values if lists else values[0]
    return out
