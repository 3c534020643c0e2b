"""Many small formations against one large one: pair updates per second of every compiled law.

Prints, in one run, for every compiled law (and each weighting of ``newton-pairwise``,
whose code paths differ):

* the throughput of ``--trials`` paper-triangle trials (6 robots, the trials in the
  SIMD lanes) and of one trial of ``--robots`` random robots (the other robots in the
  SIMD lanes), in pair updates per second, and their ratio;
* for the small-formation batch of ``newton-pairwise``, the cost of the pipeline's
  conditions (sensing noise, delay, lost messages, asynchronous updates, and all of them
  together, with and without a limited sensing range) as a ratio to the ideal batch;
* the cost of their random numbers per ordered pair and step, as a ratio to the ideal
  batch's cost per pair: one counter-based 64-bit draw (a lost message, an asleep
  robot) and one pair of Gaussian deviates (sensing noise in 2-D, float32 Box-Muller).

Every run is ``simulate_batch`` with ``record_every=None`` (no trajectory kept), the
best of ``--repeat``. The machine may be shared: compare the ratios, measured in one run.

Usage::

    python benchmarks/bench_lanes.py                  # all threads
    python benchmarks/bench_lanes.py --threads 1 --trials 2000
"""

from __future__ import annotations

import argparse

import numba
import numpy as np
from numba import njit

import newtonform as nf
from _timing import best
from newtonform.kernels import _loops as L

LAWS = {
    "newton-pairwise (error)": ("newton-pairwise", {"weighting": "error"}),
    "newton-pairwise (inverse)": ("newton-pairwise", {"weighting": "inverse"}),
    "newton-pairwise (sum)": ("newton-pairwise", {"weighting": "sum"}),
    "gradient-squared": ("gradient-squared", {}),
    "gradient-distance": ("gradient-distance", {}),
    "consensus": ("consensus", {}),
    "newton-robust": ("newton-robust", {}),
}

CONDITIONS = {
    "noise_std=0.05": {"noise_std": 0.05},
    "delay_steps=50": {"delay_steps": 50},
    "loss_prob=0.5": {"loss_prob": 0.5},
    "update_prob=0.5": {"update_prob": 0.5},
    "noise, delay, loss, async": {"noise_std": 0.05, "delay_steps": 50, "loss_prob": 0.5, "update_prob": 0.5},
    "the same and sensing_radius=8": {
        "noise_std": 0.05,
        "delay_steps": 50,
        "loss_prob": 0.5,
        "update_prob": 0.5,
        "sensing_radius": 8.0,
    },
}


def cases(n_trials: int, n_robots: int):
    rng = np.random.default_rng(1)
    small = nf.get_formation("paper-triangle")
    x_small = nf.random_initial_positions(small, n_trials=n_trials, rng=rng)
    side = 3.0 * np.sqrt(n_robots)
    large = nf.Formation.from_points(rng.uniform(0.0, side, (n_robots, 2)), name=f"random-{n_robots}")
    x_large = rng.uniform(0.0, side, (1, n_robots, 2))
    return (small, x_small), (large, x_large)


def rate(formation, x0, n_steps, repeat, method="newton-pairwise", **kw) -> tuple[float, float]:
    """(pair updates per second, seconds) of one ideal or conditioned batch."""
    n_trials, n, _ = x0.shape
    t = best(
        lambda: nf.simulate_batch(
            formation,
            x0,
            n_steps=n_steps,
            method=method,
            record_every=None,
            seed=1,
            check_rigidity=False,
            **kw,
        ),
        repeat,
    )
    return n_trials * n_steps * n * (n - 1) / t, t


@njit(**L.JIT)
def _draws(keys, n_pairs, reps, out):
    """``reps`` steps of one 64-bit draw per ordered pair and trial (the lanes' loss/schedule draw)."""
    B = keys.shape[0]
    for k in range(reps):
        for p in range(n_pairs):
            for ln in range(B):
                out[ln] += np.float64(L.lane_u24(keys[ln], k, p, 1, 3))


@njit(**L.JIT)
def _normals(keys, n_pairs, reps, z, out):
    """``reps`` steps of two Gaussian deviates per ordered pair and trial (the lanes' noise draw)."""
    B = keys.shape[0]
    for k in range(reps):
        for p in range(n_pairs):
            L._trial_normals(keys, 0, k, p, 1, 3, z)
            for ln in range(B):
                out[ln] += np.float64(z[0, ln]) + np.float64(z[1, ln])


def parts(ideal_ns: float, repeat: int) -> None:
    """Cost per ordered pair and step of the conditions' parts, against the ideal cost per pair."""
    B, n_pairs, reps = 256, 30, 400
    keys = np.arange(B, dtype=np.uint64) * np.uint64(0x9E3779B97F4A7C15)
    out = np.zeros(B)
    z = np.empty((2, B), np.float32)
    work = B * n_pairs * reps
    one = numba.get_num_threads()  # these loops run on one thread: scale to all threads
    t_draw = best(lambda: _draws(keys, n_pairs, reps, out), repeat) / work / one * 1e9
    t_norm = best(lambda: _normals(keys, n_pairs, reps, z, out), repeat) / work / one * 1e9
    print(
        f"\n  parts, per ordered pair and step ({one} thread(s) assumed busy; ideal {ideal_ns:.2f} ns/pair)"
    )
    print(f"    one 64-bit draw (loss, schedule)      {t_draw:6.2f} ns  x{t_draw / ideal_ns:5.2f} ideal")
    print(f"    two Gaussian deviates (noise, 2-D)    {t_norm:6.2f} ns  x{t_norm / ideal_ns:5.2f} ideal")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--threads", type=int, default=None, help="numba threads (default: all)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--trials", type=int, default=10_000, help="trials of the small-formation batch")
    ap.add_argument("--steps", type=int, default=200, help="steps of the small-formation batch")
    ap.add_argument("--robots", type=int, default=1000, help="robots of the large formation")
    ap.add_argument("--no-conditions", action="store_true")
    args = ap.parse_args(argv)
    if args.threads:
        numba.set_num_threads(args.threads)
    (fs, xs), (fl, xl) = cases(args.trials, args.robots)
    print(f"numba threads: {numba.get_num_threads()}; best of {args.repeat}")
    print(
        f"\n{args.trials} x N=6 (trials in the lanes, {args.steps} steps) against 1 x N={args.robots}"
        " (robots in the lanes, 10 steps): pair updates per second"
    )
    print(f"{'law':>28} {'N=6 batch':>11} {'N=' + str(args.robots):>11} {'ratio':>7}")
    ideal = None
    for label, (method, kw) in LAWS.items():
        r_small, t_small = rate(fs, xs, args.steps, args.repeat, method, **kw)
        r_large, _ = rate(fl, xl, 10, args.repeat, method, **kw)
        if ideal is None:
            ideal = t_small
        print(f"{label:>28} {r_small:11.3g} {r_large:11.3g} {r_small / r_large:7.2f}")
    if args.no_conditions:
        return 0
    print(f"\nnewton-pairwise (error), {args.trials} x N=6, {args.steps} steps: cost against the ideal batch")
    for label, kw in CONDITIONS.items():
        _, t = rate(fs, xs, args.steps, args.repeat, **kw)
        print(f"{label:>32} {t:8.4f} s  x{t / ideal:5.2f}")
    ideal_ns = ideal / (args.trials * args.steps * 30) * 1e9
    parts(ideal_ns, args.repeat)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
