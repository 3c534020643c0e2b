"""Cost per step of each vehicle model against the single integrator, in the compiled engine.

Prints, in one run, for a batch of six-robot trials (paper triangle: trials in the
SIMD lanes) and for N = 1000 robots (one trial: the other robots in the lanes), the
time of the ideal run with each vehicle model as a ratio to the single integrator's.
Timings are the best of ``--repeat`` runs (compilation excluded); the machine may be
shared, so compare the ratios, which are measured in one run. ``--baseline REV`` instead
times the single integrator's ideal runs (1000 six-robot trials x 300 steps, and 1000
robots x 10 steps) by this tree and by git revision REV in two processes at once.

Usage::

    python benchmarks/bench_vehicles.py
    python benchmarks/bench_vehicles.py --threads 1 --repeat 7
    python benchmarks/bench_vehicles.py --cases 1000 --repeat 15
    python benchmarks/bench_vehicles.py --baseline 573c5b0 --repeat 25   # the single integrator, before/after
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numba

import newtonform as nf
from _timing import BASELINE_SCRIPT, best
from _timing import pipeline_case as case

VEHICLES = {
    "single-integrator": {"vehicle": "single-integrator"},
    "unicycle": {"vehicle": "unicycle"},
    "unicycle, limits binding": {
        "vehicle": "unicycle",
        "max_speed": 0.008,
        "max_turn_rate": 0.1,
        "max_wheel_speed": 0.009,
    },
    "double-integrator": {"vehicle": "double-integrator"},
    "double-integrator, max_accel": {"vehicle": "double-integrator", "max_accel": 0.001},
}


def time_vehicle(f, x0, n_steps: int, kw: dict, repeat: int) -> float:
    """Best time of the ideal run of ``f`` from ``x0`` with the vehicle options ``kw``."""
    return best(lambda: nf.simulate_batch(f, x0, n_steps=n_steps, record_every=None, seed=1, **kw), repeat)


def side_by_side(rev: str, repeat: int) -> dict[str, dict[str, float]]:
    """Single-integrator ideal runs of this tree and of git revision ``rev``, in two processes at once.

    Both run the same cases on one numba thread each, at the same time, so that a shared
    machine's load weighs on both alike; returns ``{"this": {...}, rev: {...}}`` (seconds).
    """
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "archive", rev, "src"], cwd=root, capture_output=True, check=True)
        subprocess.run(["tar", "-x", "-C", tmp], input=archive.stdout, check=True)
        trees = {"this": root / "src", rev: Path(tmp) / "src"}
        procs = {}
        for label, src in trees.items():
            env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(Path(tmp) / f"cache-{label}"))
            procs[label] = subprocess.Popen(
                [sys.executable, "-c", BASELINE_SCRIPT, "1", str(repeat), "1000"],
                env=env,
                stdout=subprocess.PIPE,
                text=True,
            )
        return {label: json.loads(p.communicate()[0].strip().splitlines()[-1]) for label, p in procs.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", type=int, default=None, help="numba threads (default: all)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cases", default="batch,1000", help="comma list of: batch, 1000")
    ap.add_argument(
        "--baseline",
        metavar="REV",
        help="instead: time the single integrator of this tree and of git revision REV side by side",
    )
    args = ap.parse_args(argv)
    cases = args.cases.split(",")
    if args.baseline:
        res = side_by_side(args.baseline, args.repeat)
        print(f"single integrator, one thread each, best of {args.repeat}, run side by side")
        for name in ("batch", "1000"):
            a, b = res[args.baseline][name], res["this"][name]
            print(f"{name:>6}: {args.baseline} {a:.4f} s, this tree {b:.4f} s, ratio {a / b:.2f}")
        return 0
    if args.threads:
        numba.set_num_threads(args.threads)
    print(f"numba threads: {numba.get_num_threads()}; best of {args.repeat}")
    for name, label in (
        ("batch", "2000 trials x 6 robots x 300 steps"),
        ("1000", "1 trial x 1000 robots x 10 steps"),
    ):
        if name not in cases:
            continue
        f, x0, n_steps = case(name)
        times = {veh: time_vehicle(f, x0, n_steps, kw, args.repeat) for veh, kw in VEHICLES.items()}
        base = times["single-integrator"]
        steps = x0.shape[0] * n_steps
        print(f"\n{label}")
        print(f"{'vehicle':>30} {'seconds':>9} {'x single':>9} {'us/trial-step':>14}")
        for veh, t in times.items():
            print(f"{veh:>30} {t:9.4f} {t / base:9.2f} {1e6 * t / steps:14.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
