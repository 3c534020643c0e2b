"""The table of per-trial results shared by sweeps and reports.

One row per trial: the grid parameters of its cell, its trial index and seed
key, every metric of :data:`newtonform.metrics.METRIC_COLUMNS`, and its final
configuration (flattened, ``n_robots * dim`` floats in robot-major order).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..exceptions import InputError
from ..metrics import METRIC_COLUMNS, batch_metrics
from ..pipeline import option_table, pipeline_columns
from ..trajectory import BatchResult
from .store import check_complete, verify_results_directory

__all__ = [
    "CORE_COLUMNS",
    "PARAM_COLUMNS",
    "column_dtypes",
    "RESULT_COLUMNS",
    "rows_from_batch",
    "final_positions_of",
    "result_files",
    "read_results",
]

#: Parameters of a trial that are not the pipeline's, in column order.
CORE_COLUMNS = (
    "method",  # str, a registered law name
    "formation",  # str, built-in name or file stem
    "n_robots",  # int
    "dim",  # int
    "step_size",  # float, initial lambda
    "box",  # float L: initial positions uniform in [0, L]^dim
    "n_steps",  # int
    "tolerance",  # float
)

#: Grid parameters of a trial's cell, in column order: the core ones, then the
#: pipeline's stage choices and every option of every registered stage
#: (:func:`newtonform.pipeline.pipeline_columns`; missing where the cell's stage
#: does not take the option).
PARAM_COLUMNS = (*CORE_COLUMNS, *(c for c in pipeline_columns() if c != "method"))

#: Every column of a results table, in order.
RESULT_COLUMNS = (*PARAM_COLUMNS, "cell", "trial", "seed_key", *METRIC_COLUMNS, "final_positions")

_DTYPES = {str: "string", float: "float64", int: "Int64", bool: "boolean"}


def column_dtypes() -> dict[str, str]:
    """The pandas dtype of every parameter column (nullable, so chunks share one schema)."""
    out = {
        "method": "string",
        "formation": "string",
        "n_robots": "int64",
        "dim": "int64",
        "step_size": "float64",
        "box": "float64",
        "n_steps": "int64",
        "tolerance": "float64",
    }
    for c in pipeline_columns():
        out.setdefault(c, "string")
    for name, (_, opt) in option_table().items():
        out[name] = _DTYPES[opt.type]
    return out


def rows_from_batch(batch: BatchResult, params: dict, trials, seed_keys):
    """Results rows of a batch as a ``pandas.DataFrame`` with :data:`RESULT_COLUMNS`.

    Parameters
    ----------
    batch : BatchResult
    params : dict
        Values of :data:`CORE_COLUMNS` except ``n_robots`` and ``dim`` (taken from
        the batch's formation), and ``cell``; the pipeline's columns come from
        ``batch.params``.
    trials : array_like of int, shape (n_trials,)
    seed_keys : sequence of str, length n_trials
    """
    import pandas as pd

    n = batch.n_trials
    m = batch_metrics(batch)
    values = {**batch.params, **params, "n_robots": batch.formation.n_robots, "dim": batch.formation.dim}
    dtypes = column_dtypes()
    data = {k: pd.array([values.get(k)] * n, dtype=dtypes[k]) for k in PARAM_COLUMNS}
    data["cell"] = np.full(n, int(params.get("cell", -1)), dtype=np.int64)
    data["trial"] = np.asarray(trials, dtype=np.int64)
    data["seed_key"] = list(seed_keys)
    for k in METRIC_COLUMNS:
        data[k] = m[k]
    data["final_positions"] = list(batch.final_positions.reshape(n, -1))
    return pd.DataFrame(data, columns=list(RESULT_COLUMNS))


def final_positions_of(row) -> np.ndarray:
    """The final configuration ``(n_robots, dim)`` of a results row."""
    return np.asarray(row["final_positions"], dtype=float).reshape(int(row["n_robots"]), int(row["dim"]))


def _ignored(relative: Path) -> bool:
    """Names pyarrow's dataset discovery skips: a path part starting with '_' or '.'."""
    return any(part.startswith(("_", ".")) for part in relative.parts)


def result_files(directory) -> list[Path]:
    """The results files below ``directory``, sorted.

    Every ``*.parquet`` file, skipping names that start with ``_`` or ``.`` (the
    sweep manifest and lock, temporary files, a report written inside).
    """
    root = Path(os.fspath(directory))
    return sorted(f for f in root.rglob("*.parquet") if f.is_file() and not _ignored(f.relative_to(root)))


def read_results(path, *, columns=None, allow_partial: bool = False):
    """Read a results table: a directory of Parquet files, or one Parquet file.

    Hive-style ``key=value`` subdirectories become columns. A directory without
    results files gives an empty table with :data:`RESULT_COLUMNS` (or
    ``columns``). The chunks of a sweep's results directory (one with a
    manifest, ``_sweep.json``), and a single chunk file inside one, are checked
    against their recorded size and SHA-256 first
    (:func:`newtonform.sweep.store.verify_results_directory`); plain Parquet
    files are read as they are.

    A sweep's directory must also hold every trial of its manifest: one with
    chunks deleted (recorded in the journal but gone) or never written (a sweep
    stopped part way) is refused, saying how many trials are missing and the
    command that computes them (``newtonform sweep --resume DIR``), unless
    ``allow_partial``.

    Parameters
    ----------
    path : path-like
    columns : list of str, optional
    allow_partial : bool, default False
        Read a partial sweep's trials as they are. The table's
        ``attrs["completeness"]`` (a
        :class:`~newtonform.sweep.store.SweepCompleteness`) then says how many
        are missing; it is set for every sweep directory read.

    Returns
    -------
    pandas.DataFrame

    Raises
    ------
    InputError
        If the path does not exist or a file cannot be read.
    ResultsDirectoryError
        (an :class:`InputError`) If a sweep's manifest was edited, or one of
        its chunk files is damaged or not recorded; the message names the file
        and how to repair it. :class:`~newtonform.sweep.store.IncompleteSweepError`
        (a :class:`ResultsDirectoryError`) for a partial sweep without
        ``allow_partial``.
    """
    import pandas as pd
    import pyarrow as pa
    import pyarrow.dataset as ds

    root = Path(os.fspath(path))
    if not root.exists():
        raise InputError(f"results path {str(root)!r} does not exist")
    state = None
    if root.is_dir():
        files = result_files(root)
        doc = verify_results_directory(root, files)
        if doc is not None:
            state = check_complete(root, doc, files, allow_partial=allow_partial)
        if not files:
            df = pd.DataFrame({c: [] for c in (columns or RESULT_COLUMNS)})
            if state is not None:
                df.attrs["completeness"] = state
            return df
        kwargs = {"partitioning": "hive", "partition_base_dir": str(root)}
    else:
        files, kwargs = [root], {}
        verify_results_directory(root.parent, files)
    try:
        table = ds.dataset([str(f) for f in files], format="parquet", **kwargs).to_table(
            columns=list(columns) if columns is not None else None
        )
    except (pa.ArrowException, OSError) as exc:
        raise InputError(f"cannot read results {str(root)!r}: {exc}") from None
    df = table.to_pandas()
    for col in df.columns:
        if df[col].dtype.name == "category":  # hive partition keys
            df[col] = df[col].astype(df[col].cat.categories.dtype)
    if state is not None:
        df.attrs["completeness"] = state
    return df
