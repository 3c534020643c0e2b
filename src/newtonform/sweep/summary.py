"""Summaries of sweep results: load a results table, group it, and summarize it.

A results table has one row per trial and the columns of
:data:`newtonform.sweep.results.RESULT_COLUMNS` (``newtonform sweep`` writes it as a
Parquet dataset). Trials are grouped by *method* -- the controller name, with the
weighting appended for weighted methods (``newton-pairwise/error``) -- by
formation, and by every grid parameter that takes more than one value in the
table; parameters with a single value are reported as fixed. Numeric only
(pandas, NumPy); :mod:`newtonform.sweep.report` writes the Markdown report.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from ..exceptions import InputError
from ..pipeline import option_table
from ..stats import median_iqr, normal_quantile, wilson_interval
from .results import PARAM_COLUMNS, RESULT_COLUMNS, read_results, result_files

__all__ = [
    "load_results",
    "summarize",
    "method_labels",
    "variant_labels",
    "varying_parameters",
    "fixed_parameters",
    "select_failed",
    "variant_order",
    "LABEL_OPTIONS",
    "SPLIT_PARAMETERS",
    "SUMMARY_INPUT_COLUMNS",
    "SUMMARY_STAT_COLUMNS",
    "FAILURE_COUNT_COLUMNS",
]

#: Law options that name a variant of the law (string options, e.g. ``weighting``):
#: they are part of the report's method label (``newton-pairwise/error``).
LABEL_OPTIONS = tuple(
    name for name, (kind, opt) in option_table().items() if kind == "law" and opt.type is str
)

#: Grid parameters that split the summary rows when they take several values
#: within one method (an option that differs only between methods, such as the
#: default gain of each baseline, does not split them).
SPLIT_PARAMETERS = tuple(p for p in PARAM_COLUMNS if p not in ("method", "formation", *LABEL_OPTIONS))

#: Columns :func:`summarize` needs (the grid parameters are used when present).
SUMMARY_INPUT_COLUMNS = (
    "method",
    "formation",
    "converged",
    "convergence_step",
    "final_max_error",
    "oscillation",
    "path_length_mean",
    "min_distance",
    "failed",
)

#: Statistic columns of a summary, after the grouping columns.
SUMMARY_STAT_COLUMNS = (
    "n",
    "successes",
    "success_rate",
    "success_low",
    "success_high",
    "steps_median",
    "steps_q25",
    "steps_q75",
    "steps_iqr",
    "final_max_error_median",
    "oscillation_median",
    "path_length_median",
    "min_distance_median",
    "min_distance_min",
    "n_failed",
    "n_still_moving",
    "n_local_minimum",
    "n_oscillation",
    "n_drift",
    "n_deadlock",
    "mirrored_share",
    "physical_limit_median",
    "steps_over_limit_median",
    "fine_steps_median",
    "fine_share",
)

#: The failure class counted by each ``n_<class>`` column of a summary (``failure_class``
#: of :data:`newtonform.metrics.FAILURE_CLASSES`; ``failed`` is ``n_failed``).
FAILURE_COUNT_COLUMNS = {
    "n_still_moving": "still-moving",
    "n_local_minimum": "local-minimum",
    "n_oscillation": "oscillation",
    "n_drift": "drift",
    "n_deadlock": "deadlock",
}


def _failure_stats(g, conv: np.ndarray) -> dict:
    """The failure and physical-limit statistics of one group (NaN / 0 for tables without the columns)."""
    out: dict = {k: 0 for k in FAILURE_COUNT_COLUMNS}
    if "failure_class" in g.columns:
        cls = g["failure_class"].astype(object).to_numpy()
        out.update({k: int((cls == v).sum()) for k, v in FAILURE_COUNT_COLUMNS.items()})
    nan = math.nan
    out["mirrored_share"] = (
        float(g["mirrored"].astype(bool).to_numpy().mean()) if "mirrored" in g.columns else nan
    )
    col = g.get("physical_limit")
    out["physical_limit_median"] = nan if col is None else median_iqr(col.to_numpy(dtype=float)).median
    col = g.get("steps_over_limit")
    out["steps_over_limit_median"] = (
        nan if col is None else median_iqr(col.to_numpy(dtype=float), where=conv).median
    )
    col = g.get("fine_convergence_step")
    if col is None:
        out["fine_steps_median"] = out["fine_share"] = nan
    else:
        fine = col.to_numpy(dtype=float)
        reached = fine >= 0
        out["fine_steps_median"] = median_iqr(fine, where=reached).median
        out["fine_share"] = float(reached.mean())
    return out


# -- loading ---------------------------------------------------------------------------


def load_results(path, *, allow_partial: bool = False) -> pd.DataFrame:
    """Read a results table: a directory of Parquet files or one Parquet file.

    In a directory every ``*.parquet`` file below it is read (hive-style
    ``key=value`` subdirectories become columns); files and directories whose
    name starts with ``_`` or ``.`` (e.g. the sweep manifest ``_sweep.json``)
    and files of other types (e.g. a report written inside the directory) are
    skipped.

    A sweep's results directory must hold every trial of its manifest (see
    :func:`newtonform.sweep.results.read_results`).

    Parameters
    ----------
    path : str or os.PathLike
    allow_partial : bool, default False
        Read a sweep that lacks trials (chunks deleted, or stopped part way) as it
        is; ``attrs["completeness"]`` says how many are missing.

    Returns
    -------
    pandas.DataFrame
        One row per trial, with at least the columns of
        :data:`newtonform.sweep.results.RESULT_COLUMNS`.

    Raises
    ------
    InputError
        The path does not exist, holds no Parquet files, cannot be read, has no
        rows, or lacks columns (the message names them). For a sweep's results
        directory also (:class:`~newtonform.sweep.store.ResultsDirectoryError`)
        when its manifest was edited or a chunk file is damaged or unrecorded:
        the message names the file and says to run the same sweep again; and
        (:class:`~newtonform.sweep.store.IncompleteSweepError`) when trials are
        missing, without ``allow_partial``.
    """
    root = Path(os.fspath(path))
    df = read_results(root, allow_partial=allow_partial)  # a sweep with no chunk yet: refused as partial
    if root.is_dir() and not result_files(root) and "completeness" not in df.attrs:
        raise InputError(
            f"no Parquet files (*.parquet) in results directory {str(root)!r}; "
            "expected the output directory of 'newtonform sweep'"
        )
    missing = [c for c in RESULT_COLUMNS if c not in df.columns]
    if missing:
        raise InputError(
            f"results {str(root)!r} lack column(s) {', '.join(missing)}; a results table has "
            "the columns of newtonform.sweep.results.RESULT_COLUMNS"
        )
    if len(df) == 0:
        raise InputError(f"results {str(root)!r} hold no rows")
    _check_types(df, f"results {str(root)!r}")
    return df


def _check_types(df, source: str) -> None:
    if not pd.api.types.is_bool_dtype(df["converged"]):
        raise InputError(
            f"column 'converged' of {source} must be boolean; got dtype {df['converged'].dtype} "
            "(missing values?)"
        )
    for col in ("convergence_step", "final_max_error", "oscillation", "path_length_mean", "min_distance"):
        if col in df.columns and not pd.api.types.is_numeric_dtype(df[col]):
            raise InputError(f"column {col!r} of {source} must be numeric; got dtype {df[col].dtype}")
    bad = df["converged"].to_numpy(dtype=bool) & (df["convergence_step"].to_numpy() < 0)
    if bad.any():
        raise InputError(
            f"{source}: {int(bad.sum())} row(s) are marked converged but have a negative convergence_step"
        )


# -- grouping --------------------------------------------------------------------------


def method_labels(df) -> pd.Series:
    """The report's method name of each row: ``method``, then ``/value`` of each label option.

    Label options (:data:`LABEL_OPTIONS`, e.g. ``weighting``) are appended where
    the row's law takes them: ``newton-pairwise/error``; other methods keep
    their name.
    """
    _need(df, ("method",), "method_labels")
    m = df["method"].astype(str)
    for name in LABEL_OPTIONS:
        if name in df.columns:
            w = df[name].astype(object).where(df[name].notna(), "").astype(str)
            m = m.where(w == "", m + "/" + w)
    return m.rename("method")


def _distinct(values) -> list:
    """Distinct values in ascending order, NaN (if any) last."""
    s = pd.Series(values)
    out = sorted(s.dropna().unique().tolist())
    if s.isna().any():
        out.append(math.nan)
    return out


def varying_parameters(df) -> list[str]:
    """Grid parameters (of :data:`SPLIT_PARAMETERS`) with several values for one method and formation.

    ``n_robots`` and ``dim`` count when they vary at all (between formations); a
    value that follows from the method and formation (a baseline's default gain)
    does not count.
    """
    out = []
    keys = [method_labels(df)] if "method" in df.columns else []
    if "formation" in df.columns:
        keys.append(df["formation"])
    for p in SPLIT_PARAMETERS:
        if p not in df.columns or len(_distinct(df[p])) < 2:
            continue
        if p in ("n_robots", "dim") or not keys:
            out.append(p)
        elif (df.groupby(keys, dropna=False)[p].nunique(dropna=False) > 1).any():
            out.append(p)
    return out


def fixed_parameters(df) -> dict:
    """Grid parameters (of :data:`SPLIT_PARAMETERS`) with a single value in ``df``, and that value.

    Parameters no row uses (missing everywhere) are left out.
    """
    out = {}
    for p in SPLIT_PARAMETERS:
        if p in df.columns:
            vals = _distinct(df[p])
            if len(vals) == 1 and not (isinstance(vals[0], float) and math.isnan(vals[0])):
                out[p] = _plain(vals[0])
    return out


def _plain(v):
    """A NumPy scalar as the Python scalar it holds."""
    return v.item() if isinstance(v, np.generic) else v


def _label_parameters(df, varying: list[str]) -> list[str]:
    """Varying parameters that vary within at least one formation (n_robots usually does not)."""
    return [p for p in varying if (df.groupby("formation", dropna=False)[p].nunique(dropna=False) > 1).any()]


def _fmt_value(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (float, np.floating)):
        return f"{float(v):g}"
    return str(v)


def _variant_strings(methods, keys: dict[str, list], params: list[str]) -> list[str]:
    out = []
    for i, m in enumerate(methods):
        extra = ", ".join(f"{p}={_fmt_value(keys[p][i])}" for p in params)
        out.append(f"{m}, {extra}" if extra else str(m))
    return out


def variant_labels(df) -> pd.Series:
    """Each row's series label in the figures: the method plus the parameters that vary.

    ``newton-pairwise/error`` when only the method varies within a formation,
    ``newton-pairwise/error, adaptive=True`` when ``adaptive`` varies too.
    Parameters that vary only between formations (``n_robots``, usually) are
    left out: the figures are per formation.
    """
    varying = varying_parameters(df)
    params = _label_parameters(df, varying)
    methods = method_labels(df).tolist()
    keys = {p: df[p].tolist() for p in params}
    return pd.Series(_variant_strings(methods, keys, params), index=df.index, name="variant")


def _need(df, columns, where: str) -> None:
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise InputError(f"{where} needs column(s) {', '.join(missing)} in the results table")


# -- summary ---------------------------------------------------------------------------


def summarize(df, *, confidence: float = 0.95) -> pd.DataFrame:
    """One row per method x formation x value of every varying grid parameter.

    Parameters
    ----------
    df : pandas.DataFrame
        A results table (one row per trial) with at least
        :data:`SUMMARY_INPUT_COLUMNS`; the grid parameters present among
        :data:`SPLIT_PARAMETERS` split the rows when they vary.
    confidence : float, default 0.95
        Level of the Wilson interval.

    Returns
    -------
    pandas.DataFrame
        Columns ``formation``, ``method`` (the method label of
        :func:`method_labels`), the varying parameters, then
        :data:`SUMMARY_STAT_COLUMNS`, then ``variant`` (see
        :func:`variant_labels`). Rows are sorted by formation, method and the
        varying parameters. ``attrs`` holds ``confidence``, ``varying`` and
        ``fixed`` (:func:`fixed_parameters`).

        ``n``
            trials; ``successes`` those with ``converged`` set;
            ``success_rate = successes / n``; ``success_low``, ``success_high``
            the Wilson score interval (:func:`newtonform.stats.wilson_interval`).
        ``steps_median``, ``steps_q25``, ``steps_q75``, ``steps_iqr``
            median, quartiles and interquartile range of ``convergence_step``
            over the successful trials only (NaN when there are none).
        ``final_max_error_median``, ``oscillation_median``, ``path_length_median``
            medians over all trials of ``final_max_error``, ``oscillation`` and
            ``path_length_mean`` (NaN entries ignored).
        ``min_distance_median``, ``min_distance_min``
            median and minimum over all trials of ``min_distance``, the closest
            approach of two robots during a trial.
        ``n_failed``
            trials stopped by a non-finite move (column ``failed``).
        ``n_still_moving``, ``n_local_minimum``, ``n_oscillation``, ``n_drift``, ``n_deadlock``
            trials of each failure class (column ``failure_class``,
            :data:`FAILURE_COUNT_COLUMNS`).
        ``mirrored_share``
            share of all trials whose final shape is closer to the mirror image (``mirrored``).
        ``physical_limit_median``
            median over all trials of ``physical_limit`` (steps).
        ``steps_over_limit_median``
            median of ``steps_over_limit`` over the successful trials.
        ``fine_steps_median``, ``fine_share``
            median ``fine_convergence_step`` (steps to 1e-6) over the trials that reach
            it, and their share of all trials.

        Tables without the failure columns (written before they existed) get zero
        counts and NaN for the others.

    Raises
    ------
    InputError
        Missing columns (named), no rows, or inconsistent ``converged`` and
        ``convergence_step`` values.
    """
    normal_quantile(confidence)  # validates the level before any work
    _need(df, SUMMARY_INPUT_COLUMNS, "summarize")
    if len(df) == 0:
        raise InputError("summarize needs at least one row in the results table")
    _check_types(df, "the results table")
    varying = varying_parameters(df)
    label_params = _label_parameters(df, varying)
    work = df.assign(method=method_labels(df))
    keys = ["formation", "method", *varying]
    rows = []
    for key, g in work.groupby(keys, sort=True, dropna=False):
        conv = g["converged"].to_numpy(dtype=bool)
        steps = median_iqr(g["convergence_step"].to_numpy(dtype=float), where=conv)
        md = g["min_distance"].to_numpy(dtype=float)
        md = md[~np.isnan(md)]
        rows.append(
            {
                **dict(zip(keys, key, strict=True)),
                "n": len(g),
                "successes": int(conv.sum()),
                "steps_median": steps.median,
                "steps_q25": steps.q25,
                "steps_q75": steps.q75,
                "steps_iqr": steps.iqr,
                "final_max_error_median": median_iqr(g["final_max_error"].to_numpy(dtype=float)).median,
                "oscillation_median": median_iqr(g["oscillation"].to_numpy(dtype=float)).median,
                "path_length_median": median_iqr(g["path_length_mean"].to_numpy(dtype=float)).median,
                "min_distance_median": median_iqr(md).median,
                "min_distance_min": float(md.min()) if md.size else math.nan,
                "n_failed": int(g["failed"].to_numpy(dtype=bool).sum()),
                **_failure_stats(g, conv),
            }
        )
    out = pd.DataFrame(rows)
    out["n"] = out["n"].astype(np.int64)
    out["successes"] = out["successes"].astype(np.int64)
    for col in ("n_failed", *FAILURE_COUNT_COLUMNS):
        out[col] = out[col].astype(np.int64)
    out["success_rate"] = out["successes"] / out["n"]
    low, high = wilson_interval(out["successes"].to_numpy(), out["n"].to_numpy(), confidence)
    out["success_low"], out["success_high"] = low, high
    out["variant"] = _variant_strings(
        out["method"].tolist(), {p: out[p].tolist() for p in label_params}, label_params
    )
    out = out[[*keys, *SUMMARY_STAT_COLUMNS, "variant"]].reset_index(drop=True)
    out.attrs = {"confidence": float(confidence), "varying": list(varying), "fixed": fixed_parameters(df)}
    return out


def select_failed(df, formation: str, n: int = 4) -> pd.DataFrame:
    """Up to ``n`` trials of ``formation`` that did not converge, spread over the methods.

    Trials are taken round-robin over the variants (:func:`variant_labels`), in
    the summary's order, lowest ``trial`` index first, so that every method
    with failures is shown before any shows a second one.

    Returns
    -------
    pandas.DataFrame
        The selected rows, with an extra ``variant`` column.
    """
    _need(df, ("formation", "converged", "trial"), "select_failed")
    labels = variant_labels(df)
    sub = df.assign(variant=labels)
    sub = sub[(sub["formation"] == formation) & ~sub["converged"].astype(bool)]
    if sub.empty or n <= 0:
        return sub.iloc[:0]
    order = variant_order(df)
    sub = sub.sort_values("trial", kind="stable")
    queues = {v: list(g.index) for v, g in sub.groupby("variant", sort=False)}
    picked: list = []
    while len(picked) < n and any(queues.values()):
        for v in order:
            q = queues.get(v)
            if q and len(picked) < n:
                picked.append(q.pop(0))
    return sub.loc[picked]


def variant_order(df) -> list[str]:
    """The distinct :func:`variant_labels` of a results table, ordered by method and parameters.

    The order of the summary rows within a formation; the figures use it for
    their series and colours.
    """
    varying = varying_parameters(df)
    keyed = df.assign(method=method_labels(df), variant=variant_labels(df))
    keyed = keyed[["method", *varying, "variant"]]
    keyed = keyed.sort_values(["method", *varying], kind="stable", na_position="last")
    return list(dict.fromkeys(keyed["variant"]))
