"""Start-up of the command line and the overhead of a sweep run through it.

Prints, in one run:

* the wall time of ``newtonform --help``, ``newtonform formations`` and
  ``newtonform sweep --help`` against ``python -c "import numpy"`` (the floor of
  any command of a NumPy package), as ratios;
* the wall time of a paper-triangle sweep through the command line
  (``newtonform sweep``, 10,000 trials x 2,000 steps, adaptive step, 2 workers)
  with an empty compile cache ("cold") and again with the cache the first run
  filled ("warm"), and its ratio to the bare kernel on the same batch
  (``simulate_batch`` of all trials in one call, timed in a process whose
  kernels are already compiled), so that the overhead of Dask, Parquet and
  imports is visible;
* the compile time of each kernel the cold sweep compiles (numba's compile events, the
  sweep run once more in one process with an empty cache).

Usage::

    python benchmarks/bench_cli.py                      # everything (about a minute)
    python benchmarks/bench_cli.py --trials 2000 --steps 500
    python benchmarks/bench_cli.py --no-sweep

Wall times are the best of ``--repeat`` runs. The machine may be shared: the
ratios, measured in one run, are what to compare.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

BIN = Path(sys.executable).parent / "newtonform"

KERNEL_SNIPPET = """
import json, time
import newtonform as nf
f = nf.get_formation("paper-triangle")
x0 = nf.random_initial_positions(f, n_trials={trials}, rng=0)
nf.simulate_batch(f, x0[:4], n_steps=10, step_rule="adaptive", record_every=None)  # compile / load
best = float("inf")
for _ in range({repeat}):
    t0 = time.perf_counter()
    b = nf.simulate_batch(f, x0, n_steps={steps}, step_rule="adaptive", record_every=None, tail=100)
    best = min(best, time.perf_counter() - t0)
print(json.dumps({{"kernel": best, "converged": float(b.converged.mean())}}))
"""


COMPILE_SNIPPET = """
import json, sys, time
from numba.core import event

stack, top = [], {{}}


class Timer(event.Listener):
    def on_start(self, ev):
        stack.append(time.perf_counter())

    def on_end(self, ev):
        t = time.perf_counter() - stack.pop()
        if not stack:  # a kernel the sweep called, with everything it compiled for it
            name = ev.data["dispatcher"].py_func.__qualname__
            top[name] = top.get(name, 0.0) + t


event.register("numba:compile", Timer())
from newtonform.cli import main

t0 = time.perf_counter()
try:
    main({argv!r})
except SystemExit:
    pass
print(json.dumps({{"total": time.perf_counter() - t0, "compile": top}}))
"""


def wall(cmd, *, env=None, repeat: int = 1) -> float:
    """Best wall seconds of ``repeat`` runs of ``cmd`` (which must succeed).

    ``cmd`` is an argument list, or a function of the run's index giving one
    (a sweep needs a new results folder each time, or it would only resume).
    """
    best = float("inf")
    for r in range(repeat):
        args = cmd(r) if callable(cmd) else cmd
        t0 = time.perf_counter()
        subprocess.run(args, env=env, check=True, capture_output=True)
        best = min(best, time.perf_counter() - t0)
    return best


def startup(args) -> None:
    print(f"== command-line start-up (best of {args.repeat}) ==")
    floor = wall([sys.executable, "-c", "import numpy"], repeat=args.repeat)
    label = 'python -c "import numpy"'
    print(f"  {label:32s} {floor:6.3f} s  (1.00)")
    for cmd in (["--help"], ["formations"], ["sweep", "--help"], ["simulate", "--help"]):
        t = wall([str(BIN), *cmd], repeat=args.repeat)
        print(f"  {'newtonform ' + ' '.join(cmd):32s} {t:6.3f} s  ({t / floor:.2f}x import numpy)")


def sweep(args) -> None:
    trials, steps = args.trials, args.steps
    print(f"\n== sweep through the CLI: {trials} paper-triangle trials x {steps} steps, adaptive, 2 workers")
    cache = tempfile.mkdtemp(prefix="nf-numba-cache-")
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    cmd = [
        str(BIN),
        "sweep",
        "--methods",
        "newton-pairwise",
        "--formations",
        "paper-triangle",
        "--step-rule",
        "adaptive",
        "--trials",
        str(trials),
        "--steps",
        str(steps),
        "--chunk-size",
        str(args.chunk_size),
        "--workers",
        "2",
        "--no-progress",
    ]
    try:
        times = {}
        with tempfile.TemporaryDirectory() as out:
            for label in ("cold", "warm"):
                runs = 1 if label == "cold" else args.repeat
                times[label] = wall(
                    lambda r, label=label: [*cmd, "--results", str(Path(out) / f"{label}{r}")],
                    env=env,
                    repeat=runs,
                )
            # the same cold sweep in one process, numba's compile events timed per kernel
            cold_cache = tempfile.mkdtemp(prefix="nf-numba-cache-")
            argv = [*cmd[1:], "--results", str(Path(out) / "events")]
            out_events = subprocess.run(
                [sys.executable, "-c", COMPILE_SNIPPET.format(argv=argv)],
                env=dict(os.environ, NUMBA_CACHE_DIR=cold_cache),
                check=True,
                capture_output=True,
                text=True,
            ).stdout
            shutil.rmtree(cold_cache, ignore_errors=True)
            events = json.loads(out_events.strip().splitlines()[-1])
        code = textwrap.dedent(KERNEL_SNIPPET.format(trials=trials, steps=steps, repeat=args.repeat))
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True
        ).stdout
        kernel = json.loads(out.strip().splitlines()[-1])["kernel"]
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    print(f"  bare kernel (simulate_batch, warm, all threads) {kernel:6.2f} s  (1.00)")
    for label in ("cold", "warm"):
        t = times[label]
        print(f"  newtonform sweep, {label:4s} compile cache     {t:6.2f} s  ({t / kernel:.2f}x)")
    compiled = events["compile"]
    print(
        f"  the cold sweep in one process: {events['total']:.2f} s, of which compiling "
        f"{sum(compiled.values()):.2f} s:"
    )
    for name, t in sorted(compiled.items(), key=lambda kv: -kv[1]):
        print(f"    {name:40s} {t:6.2f} s")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--trials", type=int, default=10_000)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--chunk-size", type=int, default=5000, help="trials per sweep task (default 5000)")
    p.add_argument("--no-sweep", action="store_true")
    args = p.parse_args(argv)
    if not BIN.exists():
        p.error(f"no newtonform command beside {sys.executable}: install the package first")
    startup(args)
    if not args.no_sweep:
        sweep(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
