"""Timing helpers and benchmark cases shared by the scripts in ``benchmarks/``.

The scripts run as ``python benchmarks/NAME.py``, so this folder is on their path
and they import this module as ``_timing``.
"""

from __future__ import annotations

import time

import numpy as np


def best(fn, repeat: int) -> float:
    """Best seconds of one call of ``fn`` over ``repeat`` calls, after one untimed call (compile/load)."""
    fn()
    out = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out = min(out, time.perf_counter() - t0)
    return out


def best_time(fn, *, repeat: int, min_time: float) -> float:
    """Best seconds per call of ``fn`` over ``repeat`` runs of at least ``min_time`` each."""
    fn()
    out = np.inf
    for _ in range(repeat):
        calls, t0 = 0, time.perf_counter()
        while True:
            fn()
            calls += 1
            dt = time.perf_counter() - t0
            if dt >= min_time:
                break
        out = min(out, dt / calls)
    return out


def pipeline_case(name: str):
    """(formation, initial positions, n_steps) of a pipeline benchmark case: ``batch`` or ``1000``.

    ``batch``: 2000 paper-triangle trials, 300 steps; ``1000``: one trial of 1000 random
    robots, 10 steps.
    """
    import newtonform as nf

    rng = np.random.default_rng(1)
    if name == "batch":
        f = nf.get_formation("paper-triangle")
        return f, nf.random_initial_positions(f, n_trials=2000, rng=rng), 300
    n = 1000
    side = 3.0 * np.sqrt(n)
    f = nf.Formation.from_points(rng.uniform(0.0, side, (n, 2)), name="random-1000")
    return f, rng.uniform(0.0, side, (1, n, 2)), 10
