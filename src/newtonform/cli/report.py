"""``newtonform report RESULTS``: a Markdown report with figures from sweep results."""

from __future__ import annotations

from pathlib import Path

from ._flags import flags_for

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    p = sub.add_parser(
        "report",
        help="write a Markdown report with PNG figures from sweep results",
        description="Summarize a results table written by 'newtonform sweep': per method and "
        "formation the success rate with its Wilson interval, convergence steps, final error, "
        "oscillation, path length and closest approach; bar chart, ECDFs and failed "
        "configurations as PNG figures. Prints the path of report.md.",
    )
    p.add_argument(
        "results", metavar="RESULTS", help="results directory of Parquet files (or one .parquet file)"
    )
    p.add_argument(
        "--output",
        "-o",
        metavar="DIR",
        default=None,
        help="output directory (default: RESULTS/_report; for a single file "
        "FILE.parquet: FILE-report beside it, or DIR-FILE-report beside its folder DIR when that is a "
        "results folder)",
    )
    p.add_argument(
        "--confidence",
        type=float,
        default=0.95,
        metavar="LEVEL",
        help="level of the Wilson intervals (default: 0.95)",
    )
    p.add_argument(
        "--failed-examples",
        type=int,
        default=4,
        metavar="N",
        help="failed final configurations drawn per formation (default: 4)",
    )
    p.add_argument(
        "--allow-partial",
        action="store_true",
        help="report a sweep that lacks trials (chunks deleted, or a sweep stopped part way) instead of "
        "refusing it; the report says how many are missing and how to compute them",
    )
    p.set_defaults(run=run)


def run(args) -> int:
    from ..sweep.report import write_report  # pandas and matplotlib: only when a report is written

    results = Path(args.results)
    if args.output is not None:
        output = Path(args.output)
        _refuse_inside_results(output)
    else:
        output = _default_output(results)
    with flags_for({"confidence": "--confidence", "n_failed_examples": "--failed-examples"}):
        path = write_report(
            results,
            output,
            confidence=args.confidence,
            n_failed_examples=args.failed_examples,
            allow_partial=args.allow_partial,
        )
    if args.allow_partial:
        _note_partial(results)
    print(path)
    return 0


def _note_partial(results: Path) -> None:
    """Say on stderr how many trials a partial sweep's report lacks."""
    import sys

    from ..sweep.results import result_files
    from ..sweep.store import read_manifest, sweep_completeness

    if not results.is_dir():
        return
    doc = read_manifest(results)
    if doc is None:
        return
    state = sweep_completeness(results, doc, result_files(results))
    if not state.complete:
        print(f"newtonform: note: partial sweep: {state.describe()}", file=sys.stderr)


def _is_results_dir(path: Path, besides: Path | None = None) -> bool:
    """A sweep's folder (``_sweep.json``) or a folder of Parquet files (other than ``besides``)."""
    if not path.is_dir():
        return False
    return (path / "_sweep.json").exists() or any(
        p.name != getattr(besides, "name", None) for p in path.glob("*.parquet")
    )


def _default_output(results: Path) -> Path:
    """``RESULTS/_report`` for a directory, ``<stem>-report`` beside a single file.

    The leading underscore keeps the report out of the results table: pyarrow's
    dataset discovery (``pandas.read_parquet(RESULTS)``) and the sweep's check
    for foreign files both skip names starting with ``_``. A single file inside a
    results folder (a sweep's chunk) gets ``<folder>-<stem>-report`` beside the
    folder, never a folder inside it.
    """
    if results.is_file():
        if _is_results_dir(results.parent, besides=results):
            folder = results.parent.resolve()
            return folder.with_name(f"{folder.name}-{results.stem}-report")
        return results.with_name(f"{results.stem}-report")
    return results / "_report"


def _refuse_inside_results(output: Path) -> None:
    """Refuse an ``--output`` inside a results folder unless its name there starts with ``_``."""
    from ..exceptions import InputError

    out = output.resolve()
    for parent in out.parents:
        if _is_results_dir(parent):
            first = out.relative_to(parent).parts[0]
            if not first.startswith("_"):
                raise InputError(
                    f"--output {str(output)!r} is inside the results folder {str(parent)!r}; the report "
                    "would be read as results and stop the sweep from resuming. Choose a folder outside "
                    f"it, or one whose name starts with '_' (like the default {str(parent / '_report')!r})"
                )
            return
