"""``--progress/--no-progress``: progress bars on stderr, by default only when it is a terminal."""

from __future__ import annotations

import argparse
import sys

__all__ = ["add_progress_argument", "progress_enabled"]


def add_progress_argument(parser) -> None:
    """Add ``--progress/--no-progress`` (default: when stderr is a terminal)."""
    parser.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bars on stderr (default: when stderr is a terminal)",
    )


def progress_enabled(args) -> bool:
    """``--progress`` or ``--no-progress`` if given, else whether stderr is a terminal."""
    given = getattr(args, "progress", None)
    if given is not None:
        return bool(given)
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # replaced or closed stderr
        return False
