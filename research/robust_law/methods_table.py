"""The registered laws of newtonform, measured with this folder's metrics (docs/methods.md).

Every row runs ``newtonform.simulate_batch`` with a registered method (the compiled
engine for every law but newton-single), from
``newtonform.random_initial_positions(f, n_trials=T, rng=seed)``, lambda = 0.01,
tolerance 0.05, and summarizes it with ``harness.summarize`` (success with Wilson
interval, median steps, steps / physical limit, steps to 1e-6, failure classes).

    nice -n 19 .venv/bin/python research/robust_law/methods_table.py nominal --trials 2000
    nice -n 19 .venv/bin/python research/robust_law/methods_table.py sensing --trials 500
    nice -n 19 .venv/bin/python research/robust_law/methods_table.py 3d --trials 200
    nice -n 19 .venv/bin/python research/robust_law/methods_table.py sparse --trials 500
    nice -n 19 .venv/bin/python research/robust_law/methods_table.py large --trials 1
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import newtonform as nf  # noqa: E402
from newtonform.metrics import convergence_steps  # noqa: E402
from newtonform.shapes import octahedron, paper_parallelogram, paper_triangle  # noqa: E402

import failures  # noqa: E402
import limit  # noqa: E402
from harness import HEADER, LAM, TOL, summarize, wilson  # noqa: E402

LAWS = [
    ("newton-pairwise (eq. 19, fixed lambda)", "newton-pairwise", {}, 4000),
    ("newton-pairwise (eq. 19, adaptive)", "newton-pairwise", {"step_rule": "adaptive"}, 4000),
    ("gradient-squared (gain_rule gershgorin)", "gradient-squared", {}, 4000),
    (
        "gradient-squared (gain_rule stability-bound)",
        "gradient-squared",
        {"gain_rule": "stability-bound"},
        4000,
    ),
    ("gradient-distance (gain_rule gershgorin)", "gradient-distance", {}, 4000),
    (
        "gradient-distance (gain_rule stability-bound)",
        "gradient-distance",
        {"gain_rule": "stability-bound"},
        4000,
    ),
    ("consensus (common frame)", "consensus", {}, 4000),
    ("newton-robust (robust_gain 0.1, snapshot)", "newton-robust", {}, 2000),
    ("newton-robust (robust_gain 1)", "newton-robust", {"robust_gain": 1.0}, 2000),
]


def run(f, x0, method, n_steps, **opts):
    b = nf.simulate_batch(f, x0, n_steps=n_steps, method=method, record_every=None, tail=200, seed=1, **opts)
    return b.max_error, b.tail_positions


def cmd_nominal(a):
    only = a.laws.split(",") if a.laws else None
    for f in (paper_triangle(), paper_parallelogram()):
        x0 = nf.random_initial_positions(f, n_trials=a.trials, rng=a.seed)
        lim = limit.physical_limit(x0, f.template, LAM)
        print(
            f"\n### {f.name}, {a.trials} starts (seed {a.seed}); physical limit median {np.median(lim):.1f}\n"
        )
        print(HEADER)
        laws = list(LAWS)
        if a.single:
            laws.insert(2, ("newton-single (approach 1, eq. 11)", "newton-single", {}, 2000))
        for name, method, opts, n_steps in laws:
            if only and not any(o in name for o in only):
                continue
            t = time.time()
            err, tail = run(f, x0, method, n_steps, **opts)
            print(summarize(name, err, tail, lim, f.template, f" ({time.time() - t:.0f} s)"), flush=True)


def _sensing_row(name, f, x0, lim, opts, n_steps=2000):
    t = time.time()
    b = nf.simulate_batch(
        f, x0, n_steps=n_steps, method="newton-robust", record_every=None, tail=200, seed=1, **opts
    )
    err = b.max_error
    ok = err[:, -1] < TOL
    lo, hi = wilson(int(ok.sum()), len(ok))
    late = err[:, -200:].mean(1)
    k = convergence_steps(err, TOL)
    kk = k >= 0
    med = np.median(k[kk]) if kk.any() else float("nan")
    rat = np.median(k[kk] / lim[kk]) if kk.any() else float("nan")
    cls = failures.classify(err, b.tail_positions, f.template, LAM, TOL)
    cond = ", ".join(f"{k_}={v}" for k_, v in opts.items())
    return (
        f"| {cond} | {name} ({time.time() - t:.0f} s) | {100 * ok.mean():.1f} % [{100 * lo:.1f}, {100 * hi:.1f}] | "
        f"{np.median(late):.4f} / {np.percentile(late, 95):.4f} | {med:.0f} | {rat:.3f} | {failures.summarize(cls)} |"
    )


SENSING_HEADER = (
    "| condition | law | final max err < 0.05 [95 % Wilson] | late max err (median / p95) | "
    "median steps | median steps / limit | failures |\n|---|---|---|---|---|---|---|"
)


def cmd_sensing(a):
    conds = [
        {"noise_std": 0.05},
        {"delay_steps": 5},
        {"noise_std": 0.05, "delay_steps": 5},
        {"delay_steps": 50},
        {"delay_steps": 50, "own_position": "current"},
        {"loss_prob": 0.9},
    ]
    for f in (paper_triangle(), paper_parallelogram()):
        x0 = nf.random_initial_positions(f, n_trials=a.trials, rng=a.seed)
        lim = limit.physical_limit(x0, f.template, LAM)
        print(
            f"\n### {f.name}, {a.trials} starts (seed {a.seed}), 2000 steps; limit median {np.median(lim):.1f}\n"
        )
        print(SENSING_HEADER)
        for opts in conds:
            print(_sensing_row("newton-robust", f, x0, lim, opts), flush=True)


def cmd_3d(a):
    f = octahedron(side=6.0)
    x0 = nf.random_initial_positions(f, n_trials=a.trials, rng=a.seed)
    t = time.time()
    lim = limit.physical_limit(x0, f.template, LAM)
    print(
        f"\n### octahedron side 6, {a.trials} starts in [0,10]^3 (seed {a.seed}); limit median "
        f"{np.median(lim):.1f} (search-based, {time.time() - t:.0f} s)\n"
    )
    print(HEADER)
    for name, method, opts, n_steps in LAWS:
        if "adaptive" in name or "consensus" in name:
            continue
        t = time.time()
        err, tail = run(f, x0, method, n_steps, **opts)
        print(summarize(name, err, tail, lim, f.template, f" ({time.time() - t:.0f} s)"), flush=True)
    print("\n" + SENSING_HEADER)
    for opts in ({"noise_std": 0.05}, {"delay_steps": 5}):
        print(_sensing_row("newton-robust", f, x0, lim, opts), flush=True)


def cmd_sparse(a):
    """newton-robust on a k-nearest-neighbour graph (each robot fits its neighbours and itself)."""
    for base, k in ((paper_parallelogram(), 3), (paper_parallelogram(), 4), (paper_triangle(), 3)):
        f = nf.Formation.from_points(
            base.template, edges=nf.rigidity.knn_graph(base.template, k), name=f"{base.name}-knn{k}"
        )
        rep = nf.rigidity.analyze_rigidity(f)
        x0 = nf.random_initial_positions(f, n_trials=a.trials, rng=a.seed)
        lim = limit.physical_limit(x0, f.template, LAM)
        print(
            f"\n### {f.name}: {len(f.edges)} edges, infinitesimally rigid {rep.infinitesimally_rigid}, globally rigid {rep.globally_rigid}, {a.trials} starts; limit median "
            f"{np.median(lim):.1f}\n"
        )
        print(HEADER)
        for name, method, opts, n_steps in LAWS:
            if "adaptive" in name or "consensus" in name or "robust_gain 1" in name:
                continue
            t = time.time()
            err, tail = run(f, x0, method, n_steps, **opts)
            print(summarize(name, err, tail, lim, f.template, f" ({time.time() - t:.0f} s)"), flush=True)


def cmd_large(a):
    """N = 1000 (25 x 40 grid, spacing 0.2, complete graph), one start, the compiled engine."""
    g = np.stack(np.meshgrid(np.arange(40), np.arange(25)), -1).reshape(-1, 2) * 0.2
    f = nf.Formation.from_points(g.astype(float), name="grid-25x40")
    x0 = nf.random_initial_positions(f, n_trials=a.trials, rng=a.seed)
    t = time.time()
    lim = limit.physical_limit(x0, f.template, LAM)
    print(f"\n### N = 1000 (25 x 40 grid, spacing 0.2), {a.trials} start(s) (seed {a.seed}); limit {lim} "
          f"({time.time() - t:.0f} s)\n")
    print("| law | condition | final max err | steps to 0.05 | steps / limit | steps to 1e-6 | wall |")
    print("|---|---|---|---|---|---|---|")
    for method, opts in (
        ("newton-robust", {}),
        ("newton-robust", {"noise_std": 0.05}),
        ("newton-robust", {"delay_steps": 5}),
        ("gradient-squared", {"gain_rule": "stability-bound"}),
        ("newton-pairwise", {}),
    ):
        if a.laws and method not in a.laws.split(","):
            continue
        t = time.time()
        b = nf.simulate_batch(f, x0, n_steps=a.steps, method=method, record_every=None, seed=1, **opts)
        err = b.max_error
        k = convergence_steps(err, TOL)
        k6 = convergence_steps(err, 1e-6)
        cond = ", ".join(f"{k_}={v}" for k_, v in opts.items()) or "nominal"
        print(f"| {method} | {cond} | {np.round(err[:, -1], 6)} | {k} | {np.round(k / lim, 3)} | {k6} | "
              f"{time.time() - t:.0f} s |", flush=True)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("cmd", choices=["nominal", "sensing", "3d", "sparse", "large"])
    p.add_argument("--trials", type=int, default=2000)
    p.add_argument("--seed", type=int, default=12345)
    p.add_argument("--laws", default="")
    p.add_argument("--steps", type=int, default=1500, help="steps of the large run")
    p.add_argument("--single", action="store_true", help="also newton-single (NumPy loop, slow)")
    a = p.parse_args()
    cmds = {"nominal": cmd_nominal, "sensing": cmd_sensing, "3d": cmd_3d, "sparse": cmd_sparse, "large": cmd_large}
    cmds[a.cmd](a)


if __name__ == "__main__":
    main()
