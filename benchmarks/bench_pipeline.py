"""Cost of the pipeline's conditions, and the ideal engine against an earlier revision.

Prints, in one run:

* for a batch of six-robot trials (paper triangle) and for N = 1000 robots, the
  time of the ideal step (the paper's world) and of each condition alone (sensing
  noise, range noise, delay, lost messages, asynchronous updates, limited range)
  and of all of them together, as ratios to the ideal run;
* with ``--baseline REV``, the ideal runs of the same cases by the code of git
  revision REV (extracted with ``git archive`` into a temporary folder and run in a
  subprocess), as a ratio to this tree's.

Timings are the best of ``--repeat`` runs; the machine may be shared, so compare the
ratios, which are measured in one run.

Usage::

    python benchmarks/bench_pipeline.py                      # both cases, all threads
    python benchmarks/bench_pipeline.py --threads 1 --baseline bc526de
"""

from __future__ import annotations

import argparse
import json
import sys

import numba

import newtonform as nf
from _timing import BASELINE_SCRIPT, best, run_at_revision
from _timing import pipeline_case as case

CONDITIONS = {
    "ideal": {},
    "noise_std=0.05": {"noise_std": 0.05},
    "range_noise_std=0.05": {"range_noise_std": 0.05},
    "delay_steps=50": {"delay_steps": 50},
    "loss_prob=0.5": {"loss_prob": 0.5},
    "update_prob=0.5": {"update_prob": 0.5},
    "sensing_radius=8": {"sensing_radius": 8.0},
    "all of them": {
        "noise_std": 0.05,
        "delay_steps": 50,
        "loss_prob": 0.5,
        "update_prob": 0.5,
        "sensing_radius": 8.0,
    },
}


def run_conditions(name: str, repeat: int) -> dict[str, float]:
    f, x0, n_steps = case(name)
    out = {}
    for label, kw in CONDITIONS.items():
        out[label] = best(
            lambda kw=kw: nf.simulate_batch(f, x0, n_steps=n_steps, record_every=None, seed=1, **kw), repeat
        )
    return out


def run_baseline(rev: str, threads: int, repeat: int) -> dict[str, float]:
    out = run_at_revision(rev, BASELINE_SCRIPT, str(threads), str(repeat), "2000")
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", type=int, default=None, help="numba threads (default: all)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--baseline", metavar="REV", help="also time the ideal runs of git revision REV")
    args = ap.parse_args(argv)
    if args.threads:
        numba.set_num_threads(args.threads)
    threads = numba.get_num_threads()
    print(f"numba threads: {threads}; best of {args.repeat}")
    results = {}
    for name, label in (
        ("batch", "2000 trials x 6 robots x 300 steps"),
        ("1000", "1 trial x 1000 robots x 10 steps"),
    ):
        f, x0, n_steps = case(name)
        pairs = x0.shape[0] * f.n_robots * (f.n_robots - 1) * n_steps
        res = run_conditions(name, args.repeat)
        results[name] = res
        print(f"\n{label}")
        print(f"{'condition':>22} {'seconds':>9} {'x ideal':>8} {'pairs/s':>10}")
        for cond, t in res.items():
            print(f"{cond:>22} {t:9.4f} {t / res['ideal']:8.2f} {pairs / t:10.3g}")
    if args.baseline:
        base = run_baseline(args.baseline, threads, args.repeat)
        print(f"\nideal runs against revision {args.baseline} (ratio > 1: this tree is faster)")
        for name in ("batch", "1000"):
            print(
                f"{name:>8}: {args.baseline} {base[name]:.4f} s, this tree {results[name]['ideal']:.4f} s, "
                f"ratio {base[name] / results[name]['ideal']:.2f}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
