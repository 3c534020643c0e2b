"""A small simulation on the NumPy step loop, with small steps on one thread or on all.

The NumPy loop (taken when a stage runs in Python, here the ``cbf`` safety filter)
calls the compiled law once per step. A six-robot step is far less work than waking
numba's other threads, so steps below ``kernels.step.FEW_THREADS_WORK`` pair updates
run on one thread. This prints the time of a 300-step single run both ways (best of
``--repeat``) and their ratio; on a busy machine the difference is largest.

Usage::

    python benchmarks/bench_threads.py
"""

from __future__ import annotations

import argparse
import time

import newtonform as nf
from newtonform.kernels import step as kstep


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--steps", type=int, default=300)
    args = p.parse_args(argv)
    f = nf.get_formation("paper-triangle")
    x0 = nf.random_initial_positions(f, rng=1)

    def run() -> float:
        t0 = time.perf_counter()
        nf.simulate(f, x0, n_steps=args.steps, safety="cbf", robot_radius=0.1)
        return time.perf_counter() - t0

    run()  # compile / load
    few = min(run() for _ in range(args.repeat))
    kstep.FEW_THREADS_WORK = 0
    every = min(run() for _ in range(args.repeat))
    print(f"small steps on one thread: {few:.3f} s; every step on all threads: {every:.3f} s")
    print(f"ratio {every / few:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
