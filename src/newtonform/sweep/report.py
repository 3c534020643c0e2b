"""Reports of Monte Carlo sweeps: ``report.md`` with PNG figures.

:func:`write_report` summarizes a results table with
:mod:`newtonform.sweep.summary` (whose functions are re-exported here) and draws
the figures with :mod:`newtonform.plotting.sweep`, imported when it is called.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import pandas as pd

from .._atomic import staged_directory
from ..metrics import MOTION_FRACTION, OSCILLATION_NET_FRACTION
from ..stats import normal_quantile
from ..trajectory import STALL_FRACTION
from .results import RESULT_COLUMNS
from .summary import (
    FAILURE_COUNT_COLUMNS,
    SPLIT_PARAMETERS,
    SUMMARY_INPUT_COLUMNS,
    SUMMARY_STAT_COLUMNS,
    _distinct,
    _fmt_value,
    _label_parameters,
    _need,
    fixed_parameters,
    load_results,
    method_labels,
    select_failed,
    summarize,
    variant_labels,
    variant_order,
    varying_parameters,
)

__all__ = [
    "load_results",
    "summarize",
    "write_report",
    "method_labels",
    "variant_labels",
    "varying_parameters",
    "fixed_parameters",
    "select_failed",
    "variant_order",
    "SPLIT_PARAMETERS",
    "SUMMARY_INPUT_COLUMNS",
    "SUMMARY_STAT_COLUMNS",
]

# -- the Markdown report ---------------------------------------------------------------

_PARAM_TEXT = {
    "n_robots": ("robots", "{}"),
    "dim": ("dimension", "{}"),
    "step_size": ("initial step size lambda (eq. 15)", "{:g}"),
    "adaptive": ("adaptive step size (halving rule)", "{}"),
    "box": ("initial positions", "uniform in [0, {:g}]^dim"),
    "n_steps": ("steps simulated per trial", "{}"),
    "tolerance": ("convergence tolerance on the max pair error", "{:g}"),
}


def _slug(name: str, taken: set[str]) -> str:
    base = re.sub(r"[^A-Za-z0-9._-]+", "_", str(name)).strip("._-") or "formation"
    slug, i = base, 2
    while slug in taken:
        slug, i = f"{base}-{i}", i + 1
    taken.add(slug)
    return slug


def _md_escape(text) -> str:
    return str(text).replace("|", "\\|")


def _fmt_num(v, spec: str = ".3g") -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    return format(float(v), spec)


def _fmt_steps(v) -> str:
    if isinstance(v, float) and math.isnan(v):
        return "n/a"
    return f"{v:.0f}" if float(v).is_integer() else f"{v:.1f}"


def _fmt_pct(v) -> str:
    return "n/a" if math.isnan(v) else f"{100 * v:.1f}%"


def _table(summary, varying: list[str], confidence: float) -> list[str]:
    level = f"{100 * confidence:g}%"
    head = [
        "formation",
        "method",
        *[f"`{p}`" for p in varying],
        "trials",
        "success",
        f"{level} Wilson interval",
        "steps: median",
        "steps: q25-q75",
        "final max error",
        "oscillation",
        "path length",
        "min distance: median",
        "min distance: min",
    ]
    align = [":--", ":--", *[":--"] * len(varying)] + ["--:"] * (len(head) - 2 - len(varying))
    lines = ["| " + " | ".join(head) + " |", "| " + " | ".join(align) + " |"]
    for d in summary.to_dict("records"):
        cells = [_md_escape(d["formation"]), _md_escape(d["method"])]
        cells += [_md_escape(_fmt_value(d[p])) for p in varying]
        quart = (
            "n/a"
            if math.isnan(d["steps_q25"])
            else f"{_fmt_steps(d['steps_q25'])}-{_fmt_steps(d['steps_q75'])}"
        )
        cells += [
            str(d["n"]),
            f"{_fmt_pct(d['success_rate'])} ({d['successes']}/{d['n']})",
            f"[{_fmt_pct(d['success_low'])}, {_fmt_pct(d['success_high'])}]",
            _fmt_steps(d["steps_median"]),
            quart,
            _fmt_num(d["final_max_error_median"]),
            _fmt_num(d["oscillation_median"]),
            _fmt_num(d["path_length_median"]),
            _fmt_num(d["min_distance_median"]),
            _fmt_num(d["min_distance_min"]),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _group_cells(d: dict, varying: list[str]) -> list[str]:
    return [
        _md_escape(d["formation"]),
        _md_escape(d["method"]),
        *[_md_escape(_fmt_value(d[p])) for p in varying],
    ]


def _grouped_table(summary, varying: list[str], heads: list[str], cells) -> list[str]:
    """A Markdown table of the summary's rows: formation, method, the varying parameters, then
    the columns ``heads`` whose entries ``cells(row)`` gives (a row is a dict of the summary)."""
    head = ["formation", "method", *[f"`{p}`" for p in varying], *heads]
    align = [":--"] * (2 + len(varying)) + ["--:"] * len(heads)
    lines = ["| " + " | ".join(head) + " |", "| " + " | ".join(align) + " |"]
    for d in summary.to_dict("records"):
        lines.append("| " + " | ".join(_group_cells(d, varying) + cells(d)) + " |")
    return lines


def _failure_table(summary, varying: list[str]) -> list[str]:
    """Failure classes per row of the summary: counts of the trials that did not converge."""
    heads = [
        "trials",
        "not converged",
        *[f"`{c}`" for c in FAILURE_COUNT_COLUMNS.values()],
        "`failed`",
        "mirrored",
    ]

    def cells(d):
        return [
            str(d["n"]),
            str(d["n"] - d["successes"]),
            *[str(int(d[k])) for k in FAILURE_COUNT_COLUMNS],
            str(int(d["n_failed"])),
            _fmt_pct(d["mirrored_share"]),
        ]

    return _grouped_table(summary, varying, heads, cells)


def _limit_table(summary, varying: list[str]) -> list[str]:
    """Speed against the physical limit, and steps to 1e-6, per row of the summary."""
    heads = [
        "physical limit: median",
        "steps: median",
        "steps / limit: median",
        "steps to 1e-6: median",
        "reaching 1e-6",
    ]

    def cells(d):
        return [
            _fmt_num(d["physical_limit_median"], ".4g"),
            _fmt_steps(d["steps_median"]),
            _fmt_num(d["steps_over_limit_median"], ".4g"),
            _fmt_steps(d["fine_steps_median"]),
            _fmt_pct(d["fine_share"]),
        ]

    return _grouped_table(summary, varying, heads, cells)


def _failure_definitions() -> list[str]:
    return [
        "Every trial that did not converge has one failure class (column `failure_class`, "
        "`newtonform.metrics.FAILURE_CLASSES`), from its maximum pair error over the last "
        "`oscillation_window` steps and its robots' motion over them (lambda: the initial step size, "
        f"threshold {MOTION_FRACTION:g} x window x lambda):",
        "",
        "- `still-moving`: the error was still falling (by at least "
        f"{STALL_FRACTION:g} x tolerance over the window) when the steps ran out;",
        "- `local-minimum`: the error stopped falling and no robot got as far as the threshold from where "
        "it was at the start of the window: the configuration has stopped (it may jitter in place);",
        "- `oscillation`: the error stopped falling, the robots move beyond the threshold and go back and "
        f"forth (the largest net displacement is below {OSCILLATION_NET_FRACTION:g} x the largest distance "
        "travelled);",
        "- `drift`: the error stopped falling and the robots move mostly one way;",
        "- `deadlock`: stuck while the safety filter changed moves; `failed`: a non-finite move.",
        "",
        "**Mirrored**: the share of all trials whose final positions are closer to the mirror image of the "
        "shape than to the shape (column `mirrored`).",
        "",
    ]


def _limit_definitions() -> list[str]:
    return [
        "The **physical limit** of a start (column `physical_limit`) is the smallest, over every placement "
        "of the shape (rotation, reflection, translation), of the largest distance a robot must travel, "
        "divided by the initial lambda: no law moving each robot at most lambda per step can form the shape "
        "in fewer steps. **Steps / limit** is the median over the successful trials of their convergence "
        "step divided by their own start's limit (column `steps_over_limit`). **Steps to 1e-6**: the "
        "median over the trials that get there of the first step from which the maximum pair error stays "
        "below 1e-6 (column `fine_convergence_step`), and their share of all trials.",
        "",
    ]


def _fixed_lines(fixed: dict, varying: list[str], df) -> list[str]:
    within = set(_label_parameters(df, varying))
    lines = []
    for p, v in fixed.items():
        text, spec = _PARAM_TEXT.get(p, (p, "{}"))
        try:
            value = spec.format(v)
        except (TypeError, ValueError):
            value = str(v)
        lines.append(f"- {text} (`{p}`): {value}")
    for p in varying:
        vals = ", ".join(_fmt_value(v) for v in _distinct(df[p]))
        text = _PARAM_TEXT.get(p, (p, "{}"))[0]
        how = (
            "the table rows are split by it"
            if p in within
            else "it follows the formation and is shown in the table"
        )
        lines.append(f"- {text} (`{p}`): varies ({vals}); {how}")
    return lines


def _definitions(fixed: dict, confidence: float) -> list[str]:
    tol = fixed.get("tolerance")
    tol_text = f"the tolerance {tol:g}" if tol is not None else "the tolerance of the row (`tolerance`)"
    z = normal_quantile(confidence)
    level = f"{100 * confidence:g}%"
    return [
        f"- **Success** is the `converged` flag of a trial: the maximum pair error "
        f"max_ij | ||X_i - X_j|| - d_ij | over the controlled pairs (eq. 18) is below "
        f"{tol_text} from some step until the last simulated step, and no non-finite move "
        "occurred. A trial that reaches the shape and leaves it again, or ends in another "
        "configuration, is a failure.",
        f"- **Success rate** is k/n for k successes in n trials; the **{level} Wilson interval** "
        f"is the score interval of Wilson (1927), (2k + z^2 ± z sqrt(z^2 + 4k(n - k)/n)) / "
        f"(2(n + z^2)) with z = {z:.4f}, the interval of success probabilities that a score test "
        "at this level does not reject. It stays inside [0, 1] and is not empty at 0/n or n/n.",
        "- **Steps** is the convergence step, the first step from which the maximum pair "
        "error stays below the tolerance, over the *successful* trials only: its median and "
        "quartiles q25-q75 (linear interpolation between order statistics). n/a when no "
        "trial succeeded.",
        "- **Final max error**: the maximum pair error at the last step; **oscillation**: the "
        "largest half peak-to-peak swing of a controlled pair distance over the final window "
        "of the trial (its recorded tail of steps, or else the last half of its recorded "
        "positions); **path length**: the mean distance travelled by a robot. Each is the "
        "median over *all* trials, successful or not.",
        "- **Min distance**: the closest approach of any two robots during a trial (a safety "
        "measure); median and minimum over all trials.",
    ]


def write_report(
    results,
    output_dir,
    *,
    confidence: float = 0.95,
    n_failed_examples: int = 4,
    dpi: int = 120,
    allow_partial: bool = False,
) -> Path:
    """Write ``report.md`` and its PNG figures into ``output_dir``.

    Parameters
    ----------
    results : str, os.PathLike or pandas.DataFrame
        A results directory or file (read with :func:`load_results`) or a
        results table already loaded.
    output_dir : str or os.PathLike
        Created if missing; existing files of the same names are replaced.
    confidence : float, default 0.95
        Level of the Wilson intervals.
    n_failed_examples : int, default 4
        Failed final configurations drawn per formation (0 for none).
    dpi : int, default 120
        Resolution of the PNG figures.
    allow_partial : bool, default False
        Report a sweep that lacks trials (chunks deleted, or stopped part way)
        instead of refusing it; the report then says how many trials are missing
        and the command that computes them.

    Returns
    -------
    pathlib.Path
        The path of ``report.md``. Beside it: ``success_rates.png``, one
        ``ecdf_<formation>.png`` per formation and one ``failed_<formation>.png``
        per formation with failed trials. The files are written into a staging
        directory and moved into ``output_dir`` together once every one is complete.

    Raises
    ------
    IncompleteSweepError
        (:mod:`newtonform.sweep.store`) For a sweep directory that lacks trials,
        without ``allow_partial``.
    """
    from .._validation import check_int

    n_failed_examples = check_int(n_failed_examples, "n_failed_examples", "write_report", low=0)
    dpi = check_int(dpi, "dpi", "write_report", low=10)
    if isinstance(results, pd.DataFrame):
        df, source = results, None
        _need(df, RESULT_COLUMNS, "write_report")
    else:
        df, source = load_results(results, allow_partial=allow_partial), os.fspath(results)
    with staged_directory(output_dir) as stage:
        _write_report_files(df, source, stage.root, confidence, n_failed_examples, dpi)
    return Path(os.fspath(output_dir)) / "report.md"


def _write_report_files(df, source, out: Path, confidence: float, n_failed_examples: int, dpi: int) -> None:
    """The files of :func:`write_report`, written into ``out``."""
    from ..plotting import sweep as psweep

    summary = summarize(df, confidence=confidence)
    varying, fixed = summary.attrs["varying"], summary.attrs["fixed"]
    level = f"{100 * confidence:g}%"

    formations = list(dict.fromkeys(summary["formation"]))
    methods = sorted(set(summary["method"]))
    text = ["# Formation control sweep report", ""]
    if source is not None:
        text += [f"Results: `{source}`", ""]
    state = df.attrs.get("completeness")
    if state is not None and not state.complete:
        text += [
            f"**Partial sweep: {state.missing_trials} of its {state.total_trials} trials are missing** "
            f"({state.reasons()}); this report describes the {state.present_trials} present. Compute "
            f"the missing ones with `{state.resume_command()}`, then write the report again.",
            "",
        ]
    text += [
        f"{len(df)} trials: {len(formations)} formation(s) ({', '.join(formations)}), "
        f"{len(methods)} method(s) ({', '.join(methods)}), {len(summary)} table row(s). "
        "A method is the controller name, with the pairwise weighting appended for "
        "`newton-pairwise` (eq. 12, 17, 19).",
        "",
        "## Definitions",
        "",
        *_definitions(fixed, confidence),
        "",
        "## Parameters",
        "",
        *_fixed_lines(fixed, varying, df),
        "",
    ]
    n_numeric = int(summary["n_failed"].sum())
    if n_numeric:
        text += [
            f"{n_numeric} trial(s) were stopped by a non-finite move (column `failed`); "
            "they count as failures.",
            "",
        ]
    text += ["## Results", "", *_table(summary, varying, confidence), ""]
    text += ["## Why trials failed", "", *_failure_definitions(), *_failure_table(summary, varying), ""]
    text += ["## Against the physical limit", "", *_limit_definitions(), *_limit_table(summary, varying), ""]

    fig, ax = psweep.new_figure(figsize=psweep.success_rates_figsize(summary))
    psweep.plot_success_rates(summary, ax=ax)
    fig.savefig(out / "success_rates.png", dpi=dpi)
    text += [
        "## Success rates",
        "",
        f"Bars: success rate per method, grouped by formation; error bars: the {level} "
        "Wilson interval; the numbers above the bars are successes/trials.",
        "",
        f"![Success rates with {level} Wilson intervals](success_rates.png)",
        "",
        "## Convergence steps",
        "",
        "Each curve is the fraction of a method's trials that had converged by step k: the "
        "empirical distribution function of the convergence step of the successful trials, "
        "divided by the number of all trials, so that its final height is the success rate.",
        "",
    ]
    taken: set[str] = set()
    slugs = {f: _slug(f, taken) for f in formations}
    for f in formations:
        fig, ax = psweep.new_figure(figsize=(8.0, 4.5))
        psweep.plot_convergence_ecdf(df, ax=ax, formation=f)
        name = f"ecdf_{slugs[f]}.png"
        fig.savefig(out / name, dpi=dpi)
        text += [f"### {f}", "", f"![Convergence steps, {f}]({name})", ""]

    numeric = [
        p
        for p in varying
        if p not in ("n_robots", "dim")
        and pd.api.types.is_numeric_dtype(summary[p])
        and not pd.api.types.is_bool_dtype(summary[p])
    ]
    if numeric:
        text += [
            "## Against the conditions",
            "",
            "Success rate (error bars: the "
            f"{level} Wilson interval) and median convergence step of the successful trials against each "
            "numeric parameter that varies, one line per method (and per value of the other varying "
            "parameters).",
            "",
        ]
    for p in numeric:
        pslug = _slug(p, taken)
        for f in formations:
            fig, axes = psweep.new_axes_grid(2, ncols=2, panel_size=4.2)
            psweep.plot_against_parameter(summary, p, f, axes=axes)
            name = f"against_{pslug}_{slugs[f]}.png"
            fig.savefig(out / name, dpi=dpi)
            text += [f"### {f}: {p}", "", f"![Success and steps against {p}, {f}]({name})", ""]

    text += ["## Failed final configurations", ""]
    if n_failed_examples == 0:
        text += ["Not drawn (n_failed_examples = 0).", ""]
    else:
        text += [
            "Final positions of failed trials (filled, numbered robots) with the desired shape "
            "moved rigidly onto them (open circles, orthogonal Procrustes with reflection; "
            "built-in formations only). Grey lines join each robot to its place in the shape; "
            "the shape error is the RMS distance of the robots to their places.",
            "",
        ]
    for f in formations if n_failed_examples else ():
        sub = df[df["formation"] == f]
        n_bad = int((~sub["converged"].astype(bool)).sum())
        text += [f"### {f}", ""]
        if n_bad == 0:
            text += [f"All {len(sub)} trials succeeded.", ""]
            continue
        shown = select_failed(df, f, n_failed_examples)
        artists = psweep.plot_failed_configurations(df, f, max_configs=n_failed_examples)
        name = f"failed_{slugs[f]}.png"
        artists[0].figure.savefig(out / name, dpi=dpi)
        text += [f"{n_bad} of {len(sub)} trials failed; {len(shown)} shown:", ""]
        for d in shown.to_dict("records"):
            text.append(
                f"- {_md_escape(d['variant'])}: trial {d['trial']} (seed key `{d['seed_key']}`), "
                f"final max error {_fmt_num(d['final_max_error'])}, shape error "
                f"{_fmt_num(d['shape_error'])}"
            )
        text += ["", f"![Failed final configurations, {f}]({name})", ""]

    (out / "report.md").write_text("\n".join(text), encoding="utf-8")
