"""Cost per step of each vehicle model against the single integrator, in the compiled engine.

Prints, in one run, for a batch of six-robot trials (paper triangle: trials in the
SIMD lanes) and for N = 1000 robots (one trial: the other robots in the lanes), the
time of the ideal run with each vehicle model as a ratio to the single integrator's.
Timings are the best of ``--repeat`` runs (compilation excluded); the machine may be
shared, so compare the ratios, which are measured in one run.

Usage::

    python benchmarks/bench_vehicles.py
    python benchmarks/bench_vehicles.py --threads 1 --repeat 7
    python benchmarks/bench_vehicles.py --cases 1000 --repeat 15
"""

from __future__ import annotations

import argparse
import sys
import time

import numba
import numpy as np

import newtonform as nf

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


def case(name: str):
    """(formation, initial positions, n_steps) of a benchmark case (those of bench_pipeline.py)."""
    rng = np.random.default_rng(1)
    if name == "batch":
        f = nf.get_formation("paper-triangle")
        return f, nf.random_initial_positions(f, n_trials=2000, rng=rng), 300
    n = 1000
    side = 3.0 * np.sqrt(n)
    f = nf.Formation.from_points(rng.uniform(0.0, side, (n, 2)), name="random-1000")
    return f, rng.uniform(0.0, side, (1, n, 2)), 10


def best(fn, repeat: int) -> float:
    fn()  # compile, or load from the cache
    out = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out = min(out, time.perf_counter() - t0)
    return out


def time_vehicle(f, x0, n_steps: int, kw: dict, repeat: int) -> float:
    """Best time of the ideal run of ``f`` from ``x0`` with the vehicle options ``kw``."""
    return best(lambda: nf.simulate_batch(f, x0, n_steps=n_steps, record_every=None, seed=1, **kw), repeat)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", type=int, default=None, help="numba threads (default: all)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cases", default="batch,1000", help="comma list of: batch, 1000")
    args = ap.parse_args(argv)
    cases = args.cases.split(",")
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
