"""Monte Carlo sweeps: the grid (:mod:`.spec`), the results directory (:mod:`.store`),
running (:mod:`.run`), the results table (:mod:`.results`), its summary
(:mod:`.summary`) and the Markdown report (:mod:`.report`).

The names below are the public API; :mod:`.report` (which draws figures) is not
imported here, so ``import newtonform.sweep`` stays free of matplotlib.
"""

from .results import PARAM_COLUMNS, RESULT_COLUMNS, read_results, rows_from_batch
from .run import (
    SweepStatus,
    initial_positions,
    load_results,
    recorded_spec,
    resume_sweep,
    run_sweep,
    run_trials,
    seed_key,
    sweep_status,
)
from .spec import SpecError, SweepCell, SweepChunk, SweepSpec
from .store import IncompleteSweepError, ResultsDirectoryError, SweepCompleteness, SweepError

__all__ = [
    "IncompleteSweepError",
    "PARAM_COLUMNS",
    "RESULT_COLUMNS",
    "ResultsDirectoryError",
    "SpecError",
    "SweepCell",
    "SweepChunk",
    "SweepError",
    "SweepCompleteness",
    "SweepSpec",
    "SweepStatus",
    "initial_positions",
    "load_results",
    "read_results",
    "recorded_spec",
    "resume_sweep",
    "rows_from_batch",
    "run_sweep",
    "run_trials",
    "seed_key",
    "sweep_status",
]
