"""Timing helpers and benchmark cases shared by the scripts in ``benchmarks/``.

The scripts run as ``python benchmarks/NAME.py``, so this folder is on their path
and they import this module as ``_timing``.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

#: A self-contained script (it must run against an older revision of the package, which
#: has no ``_timing``): ``python -c BASELINE_SCRIPT THREADS REPEAT N_TRIALS`` prints, as
#: JSON, the best time of the ideal ``simulate_batch`` of the two :func:`pipeline_case`
#: cases, ``batch`` (``N_TRIALS`` paper-triangle trials) and ``1000``.
BASELINE_SCRIPT = textwrap.dedent("""
    import json, sys, time
    import numba, numpy as np
    import newtonform as nf
    numba.set_num_threads(int(sys.argv[1]))
    out = {}
    for name in ("batch", "1000"):
        rng = np.random.default_rng(1)
        if name == "batch":
            f = nf.get_formation("paper-triangle")
            x0 = nf.random_initial_positions(f, n_trials=int(sys.argv[3]), rng=rng)
            n_steps = 300
        else:
            side = 3.0 * np.sqrt(1000)
            f = nf.Formation.from_points(rng.uniform(0.0, side, (1000, 2)), name="random-1000")
            x0 = rng.uniform(0.0, side, (1, 1000, 2)); n_steps = 10
        run = lambda: nf.simulate_batch(f, x0, n_steps=n_steps, record_every=None)
        run()
        b = float("inf")
        for _ in range(int(sys.argv[2])):
            t0 = time.perf_counter(); run(); b = min(b, time.perf_counter() - t0)
        out[name] = b
    print(json.dumps(out))
""")


def best(fn, repeat: int, warmup: bool = True) -> float:
    """Best seconds of one call of ``fn`` over ``repeat`` calls, after one untimed call (compile/load)
    unless ``warmup`` is False."""
    if warmup:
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


def run_at_revision(rev: str | None, script: str, *args: str) -> str:
    """Stdout of ``python -c script *args`` with the package of git revision ``rev``.

    ``rev`` None: this working tree's ``src``. Otherwise the revision's ``src`` is extracted
    with ``git archive`` into a temporary folder, with its own numba cache.
    """
    root = subprocess.run(
        ["git", "rev-parse", "--show-toplevel"], capture_output=True, text=True, check=True
    ).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(root) / "src"
        cache = {}
        if rev is not None:
            archive = subprocess.run(
                ["git", "archive", rev, "src"], cwd=root, capture_output=True, check=True
            )
            subprocess.run(["tar", "-x", "-C", tmp], input=archive.stdout, check=True)
            src = Path(tmp) / "src"
            cache = {"NUMBA_CACHE_DIR": str(Path(tmp) / "cache")}
        env = {"PYTHONPATH": str(src), "PATH": "/usr/bin:/bin", **cache}
        r = subprocess.run(
            [sys.executable, "-c", script, *args], env=env, capture_output=True, text=True, check=True
        )
        return r.stdout
