"""``newtonform report RESULTS``: a Markdown report with figures from sweep results."""

from __future__ import annotations

from pathlib import Path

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
        "FILE.parquet: FILE-report beside it)",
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
    p.set_defaults(run=run)


def run(args) -> int:
    from ..sweep.report import write_report  # pandas and matplotlib: only when a report is written

    results = Path(args.results)
    if args.output is not None:
        output = Path(args.output)
    else:
        output = _default_output(results)
    path = write_report(results, output, confidence=args.confidence, n_failed_examples=args.failed_examples)
    print(path)
    return 0


def _default_output(results: Path) -> Path:
    """``RESULTS/_report`` for a directory, ``<stem>-report`` beside a single file.

    The leading underscore keeps the report out of the results table: pyarrow's
    dataset discovery (``pandas.read_parquet(RESULTS)``) and the sweep's check
    for foreign files both skip names starting with ``_``.
    """
    if results.is_file():
        return results.with_name(f"{results.stem}-report")
    return results / "_report"
