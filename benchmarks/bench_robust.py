"""Step cost of ``newton-robust`` in the compiled engine against ``newton-pairwise`` (docs/methods.md).

One trial of a 25 x 40 grid (spacing 0.2, N = 1000 robots, complete graph: 999,000
ordered pairs per step) runs ``--steps`` steps of the fused engine
(``simulate_batch``, the robots-in-lanes engine since N > 32) per law, compile
excluded; the time per step is the best of ``--repeat`` runs. The ratios are measured
in one run, so they hold on a shared machine; the absolute times do not.

Usage::

    nice python benchmarks/bench_robust.py                 # N = 1000, 50 steps, 5 repeats
    nice python benchmarks/bench_robust.py --n-side 10,10 --steps 200
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np

import newtonform as nf

LAWS = (
    ("newton-pairwise", {}),
    ("newton-robust", {}),
    ("gradient-squared", {}),
    ("newton-robust", {"delay_steps": 5}),
    ("newton-pairwise", {"delay_steps": 5}),
)


def grid_formation(rows: int, cols: int, spacing: float = 0.2) -> nf.Formation:
    """The ``rows x cols`` grid of ``spacing`` on the complete graph."""
    g = np.stack(np.meshgrid(np.arange(cols), np.arange(rows)), -1).reshape(-1, 2) * spacing
    return nf.Formation.from_points(g.astype(float), name=f"grid-{rows}x{cols}")


def step_seconds(f, x0, method, opts, steps: int, repeat: int) -> float:
    """Best seconds per step of ``simulate_batch`` over ``repeat`` runs (after one compile run)."""

    def run(n):
        nf.simulate_batch(f, x0, n_steps=n, method=method, record_every=None, seed=1, **opts)

    run(2)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        run(steps)
        best = min(best, (time.perf_counter() - t0) / steps)
    return best


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n-side", default="25,40", help="grid rows,cols (default 25,40: N = 1000)")
    p.add_argument("--steps", type=int, default=50)
    p.add_argument("--repeat", type=int, default=5)
    a = p.parse_args(argv)
    rows, cols = (int(v) for v in a.n_side.split(","))
    f = grid_formation(rows, cols)
    x0 = nf.random_initial_positions(f, n_trials=1, rng=0)
    n = f.n_robots
    print(
        f"N = {n} ({rows} x {cols} grid), {n * (n - 1)} ordered pairs per step, {a.steps} steps, "
        f"best of {a.repeat}, {numba.get_num_threads()} threads"
    )
    base = None
    for method, opts in LAWS:
        s = step_seconds(f, x0, method, opts, a.steps, a.repeat)
        base = s if base is None else base
        label = method + "".join(f" {k}={v}" for k, v in opts.items())
        print(
            f"  {label:36s} {1e3 * s:8.2f} ms/step  {n * (n - 1) / s / 1e6:8.1f} M pairs/s  "
            f"x{s / base:.2f} of newton-pairwise"
        )


if __name__ == "__main__":
    main()
