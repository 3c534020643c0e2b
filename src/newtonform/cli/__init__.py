"""The ``newtonform`` command line: a thin layer over the public API.

Each subcommand lives in a module of this package that defines
``add_parser(subparsers)`` and ``run(args) -> int``. Library errors (bad input)
become one line on stderr and exit code 2; ``--debug`` shows the traceback.
Ctrl-C (SIGINT) and SIGTERM stop a command the same way: what is computed stays
(a sweep keeps its finished chunks), ``newtonform: interrupted`` on stderr, exit
code 130 (SIGINT) or 143 (SIGTERM).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import signal
import sys
import threading

from .._version import __version__
from ..exceptions import NewtonformError

__all__ = ["main", "build_parser", "COMMAND_MODULES", "Terminated"]

#: Subcommand modules, in the order ``--help`` lists them.
COMMAND_MODULES = (
    "simulate",
    "animate",
    "reproduce",
    "navigate",
    "formations",
    "sweep",
    "report",
    "robotarium",
)


class CLIError(Exception):
    """A problem with the command line itself (exit code 2)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that it unwinds like Ctrl-C."""


def _raise_terminated(signum, frame):
    raise Terminated()


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """Within, SIGTERM raises :class:`Terminated` (in the main thread; elsewhere nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise CLIError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="newtonform",
        description="Multi-robot formation control with potential functions and Newton's iteration.",
    )
    parser.add_argument("--version", action="version", version=f"newtonform {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(f".{name}", __name__).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    try:
        with _sigterm_as_interrupt():
            parser = build_parser()
            _check_flags(parser, argv)
            args = parser.parse_args(argv)
            return int(args.run(args) or 0)
    except CLIError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0
    except (NewtonformError, OSError) as exc:
        if debug:
            raise
        print(f"newtonform: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (Terminated)
        print("newtonform: interrupted", file=sys.stderr)
        return 128 + (signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT)
    except Exception as exc:  # a defect of newtonform, not of the input
        if debug:
            raise
        print(
            f"newtonform: internal error: {type(exc).__name__}: {_one_line(exc)} "
            "(rerun with --debug for the traceback, and please report it)",
            file=sys.stderr,
        )
        return 1


def _check_flags(parser: argparse.ArgumentParser, argv: list[str]) -> None:
    """Refuse a missing command, and an unknown flag with the nearest known one.

    argparse reports a mistyped required flag (``--formaton``) as the required one
    missing, and offers no suggestion for others (``--nois-std``): this check runs first.
    """
    import difflib

    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    words = [a for a in argv if a != "--debug"]
    if not words:
        raise CLIError(
            f"usage: newtonform [--version] [--debug] COMMAND ... with COMMAND one of {', '.join(commands)}; "
            "see 'newtonform --help' and 'newtonform COMMAND --help'"
        )
    command = next((a for a in words if not a.startswith("-")), None)
    if command not in commands:
        return  # argparse names the unknown command and lists the valid ones
    sub = commands[command]
    rest = argv[argv.index(command) + 1 :]
    nested = [a for a in sub._actions if isinstance(a, argparse._SubParsersAction)]
    if nested:  # a command of commands (robotarium export): check the flags of the one named
        name = next((a for a in rest if not a.startswith("-")), None)
        if name not in nested[0].choices:
            return  # argparse names the missing or unknown one
        sub, command, rest = nested[0].choices[name], f"{command} {name}", rest[rest.index(name) + 1 :]
    known = sorted(o for o in sub._option_string_actions if o.startswith("--"))
    for word in rest:
        if word == "--":
            break
        flag = word.split("=", 1)[0]
        if not flag.startswith("--") or flag in known or any(k.startswith(flag) for k in known):
            continue  # a value, a known flag or an abbreviation argparse accepts
        near = difflib.get_close_matches(flag, known, n=1, cutoff=0.6)
        hint = f"; did you mean {near[0]}?" if near else ""
        raise CLIError(
            f"newtonform {command}: unknown option {flag}{hint} (see 'newtonform {command} --help')"
        )


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.filename is not None:
        text = f"{exc.strerror or exc}: {exc.filename}"
    else:
        text = str(exc)
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
