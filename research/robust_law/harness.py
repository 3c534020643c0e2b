"""Experiments for the robust Newton-family laws; prints Markdown tables.

Run from the repository root with the project's virtual environment, e.g.

    nice -n 19 .venv/bin/python research/robust_law/harness.py nominal --trials 2000
    nice -n 19 .venv/bin/python research/robust_law/harness.py robust --trials 500
    nice -n 19 .venv/bin/python research/robust_law/harness.py 3d --trials 500
    nice -n 19 .venv/bin/python research/robust_law/harness.py large
    nice -n 19 .venv/bin/python research/robust_law/harness.py limit-check
    nice -n 19 .venv/bin/python research/robust_law/harness.py gains

Starts: ``newtonform.random_initial_positions(formation, n_trials=T, rng=seed)``
(uniform in [0, 10]^dim), seed 12345 unless ``--seed``. lambda = 0.01, tolerance 0.05.
"Steps" = the first step from which the max pair error stays below the tolerance
(``newtonform.metrics.convergence_steps``), median over the successful starts.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import newtonform as nf  # noqa: E402
from newtonform.shapes import octahedron, paper_parallelogram, paper_triangle  # noqa: E402
from newtonform.metrics import convergence_steps  # noqa: E402

import failures  # noqa: E402
import laws as L  # noqa: E402
import limit  # noqa: E402
import sim  # noqa: E402

LAM = 0.01
TOL = 0.05
RECOMMENDED = {"gain": 0.1, "own": "snapshot"}


# ----------------------------------------------------------------------------------------
def wilson(k: int, n: int, z: float = 1.96):
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return mid - half, mid + half


def gain_bound(formation, kind: str) -> float:
    """``0.9 * 2 / lambda_max(H)``, H the Hessian of V at the template.

    squared  (V = 1/4 sum (||p_i-p_j||^2 - d^2)^2): H = 2 R^T R, R the rigidity matrix
             (row (i, j): c_i - c_j in block i, c_j - c_i in block j);
    distance (V = 1/2 sum (||p_i-p_j|| - d)^2): H = Rn^T Rn, rows normalized by d_ij.
    """
    c = np.asarray(formation.template, float)
    n, d = c.shape
    edges = [(i, j) for i in range(n) for j in range(i + 1, n) if formation.adjacency[i, j]]
    r = np.zeros((len(edges), n * d))
    for e, (i, j) in enumerate(edges):
        v = c[i] - c[j]
        if kind == "distance":
            v = v / np.linalg.norm(v)
        r[e, i * d : (i + 1) * d] = v
        r[e, j * d : (j + 1) * d] = -v
    h = r.T @ r * (2.0 if kind == "squared" else 1.0)
    return 0.9 * 2.0 / float(np.linalg.eigvalsh(h)[-1])


def summarize(name, err, tail, lim, template, extra=""):
    t_n = err.shape[0]
    k = convergence_steps(err, TOL)
    ok = k >= 0
    k6 = convergence_steps(err, 1e-6)
    lo, hi = wilson(int(ok.sum()), t_n)
    cls = failures.classify(err, tail, template, LAM, TOL)
    fails = failures.summarize(cls)
    mir = int((cls["mirrored"] & ~ok).sum())
    if ok.any():
        med = np.median(k[ok])
        ratio = np.median(k[ok] / lim[ok])
        ratio2 = med / np.median(lim[ok])
    else:
        med = ratio = ratio2 = float("nan")
    s6 = f"{np.median(k6[k6 >= 0]):.0f} ({100 * (k6 >= 0).mean():.1f} %)" if (k6 >= 0).any() else "never"
    return (
        f"| {name}{extra} | {100 * ok.mean():.2f} % [{100 * lo:.1f}, {100 * hi:.1f}] | {med:.1f} | "
        f"{ratio:.3f} / {ratio2:.3f} | {s6} | {fails}{'; mirrored ' + str(mir) if mir else ''} |"
    )


HEADER = (
    "| law | success [95 % Wilson] | median steps | steps / limit (median of ratios / ratio of medians) "
    "| steps to 1e-6 (share reaching) | failures (classifier) |\n|---|---|---|---|---|---|"
)


def run_existing(f, x0, method, n_steps, **opts):
    b = nf.simulate_batch(f, x0, n_steps=n_steps, method=method, record_every=None, tail=200, **opts)
    return b.max_error, b.tail_positions


def run_ours(f, x0, law, n_steps, **kw):
    r = sim.run(
        law, x0, f.template, np.asarray(f.distances), f.adjacency, n_steps=n_steps, step_size=LAM,
        stop_below=1e-9, **kw
    )
    return r["max_error"], r["tail"]


# ----------------------------------------------------------------------------------------
def cmd_nominal(a):
    only = set(a.laws.split(",")) if a.laws else None
    for f in (paper_triangle(), paper_parallelogram()):
        x0 = nf.random_initial_positions(f, n_trials=a.trials, rng=a.seed)
        t = time.time()
        lim = limit.physical_limit(x0, f.template, LAM)
        print(f"\n### {f.name}, {a.trials} starts (seed {a.seed}); physical limit median {np.median(lim):.1f} "
              f"(p5 {np.percentile(lim, 5):.1f}, p95 {np.percentile(lim, 95):.1f}), computed in {time.time() - t:.1f} s\n")
        print(HEADER)
        gs, gd = gain_bound(f, "squared"), gain_bound(f, "distance")
        _, rot, sh = limit.minimax_placement(x0, f.template)
        fixed = np.einsum("tab,nb->tna", rot, f.template) + sh[:, None]
        runs = [
            ("newton-pairwise (eq. 19, fixed lambda)", lambda: run_existing(f, x0, "newton-pairwise", 6000)),
            ("newton-pairwise (eq. 19, adaptive)", lambda: run_existing(f, x0, "newton-pairwise", 6000, step_rule="adaptive")),
            ("gradient-squared (default gain)", lambda: run_existing(f, x0, "gradient-squared", 4000)),
            (f"gradient-squared (gain {gs:.5f} = 0.9*2/lmax)", lambda: run_existing(f, x0, "gradient-squared", 4000, gain=gs)),
            ("gradient-distance (default gain)", lambda: run_existing(f, x0, "gradient-distance", 4000)),
            (f"gradient-distance (gain {gd:.4f} = 0.9*2/lmax)", lambda: run_existing(f, x0, "gradient-distance", 4000, gain=gd)),
            ("consensus (common frame)", lambda: run_existing(f, x0, "consensus", 4000)),
            ("pairwise-squared", lambda: run_ours(f, x0, L.pairwise_squared, 4000)),
            ("lm-squared", lambda: run_ours(f, x0, L.lm_squared, 3000)),
            ("procrustes-newton g=1", lambda: run_ours(f, x0, L.procrustes_newton, 1500)),
            ("procrustes-newton g=0.1 (newton-robust)", lambda: run_ours(f, x0, L.procrustes_newton, 1500, **RECOMMENDED)),
            ("minimax fixed targets (centralized reference)", lambda: run_ours(f, x0, L.fixed_targets(fixed), 1500)),
        ]
        for name, fn in runs:
            if only and not any(o in name for o in only):
                continue
            t = time.time()
            err, tail = fn()
            print(summarize(name, err, tail, lim, f.template, f" ({time.time() - t:.0f} s)"), flush=True)


def _robust_laws(f):
    gs = gain_bound(f, "squared")
    return [
        ("newton-robust (procrustes g=0.1, snapshot)", L.procrustes_newton, dict(RECOMMENDED)),
        ("procrustes g=1, current self", L.procrustes_newton, {"gain": 1.0}),
        ("procrustes g=0.05, snapshot", L.procrustes_newton, {"gain": 0.05, "own": "snapshot"}),
        ("lm-squared", L.lm_squared, {}),
        (f"gradient-squared gain {gs:.4f}", L.gradient_squared, {"gain": gs}),
    ]


def cmd_robust(a):
    conds = [("noise", 0.02), ("noise", 0.05), ("noise", 0.1), ("delay", 10), ("delay", 50), ("delay", 200),
             ("loss", 0.5), ("loss", 0.9)]
    if a.conds:
        keep = a.conds.split(",")
        conds = [c for c in conds if f"{c[0]}={c[1]}" in keep]
    only = set(a.laws.split(",")) if a.laws else None
    shapes = [paper_triangle(), paper_parallelogram()]
    if a.shape:
        shapes = [s for s in shapes if a.shape in s.name]
    for f in shapes:
        x0 = nf.random_initial_positions(f, n_trials=a.trials, rng=a.seed)
        lim = limit.physical_limit(x0, f.template, LAM)
        print(f"\n### {f.name}, {a.trials} starts, {a.steps} steps; limit median {np.median(lim):.1f}\n")
        print("| condition | law | final max err < 0.05 [95 % Wilson] | late max err (median / p95) | "
              "median steps | steps / limit | failures |\n|---|---|---|---|---|---|---|")
        for cond, val in conds:
            for name, law, kw in _robust_laws(f):
                if only and not any(o in name for o in only):
                    continue
                t = time.time()
                r = sim.run(law, x0, f.template, np.asarray(f.distances), f.adjacency, n_steps=a.steps,
                            step_size=LAM, seed=a.seed, **{cond: val}, **kw)
                err = r["max_error"]
                ok = err[:, -1] < TOL
                lo, hi = wilson(int(ok.sum()), len(ok))
                late = err[:, -200:].mean(1)
                k = convergence_steps(err, TOL)
                kk = k >= 0
                med = np.median(k[kk]) if kk.any() else float("nan")
                rat = np.median(k[kk] / lim[kk]) if kk.any() else float("nan")
                cls = failures.classify(err, r["tail"], f.template, LAM, TOL)
                print(f"| {cond}={val} | {name} ({time.time() - t:.0f} s) | {100 * ok.mean():.1f} % [{100 * lo:.1f}, {100 * hi:.1f}] | "
                      f"{np.median(late):.4f} / {np.percentile(late, 95):.4f} | {med:.0f} | {rat:.3f} | {failures.summarize(cls)} |",
                      flush=True)


def cmd_3d(a):
    f = octahedron(side=a.side)
    x0 = nf.random_initial_positions(f, n_trials=a.trials, rng=a.seed)
    t = time.time()
    lim = limit.physical_limit(x0, f.template, LAM)
    print(f"\n### octahedron side {a.side}, {a.trials} starts in [0,10]^3; limit median {np.median(lim):.1f} "
          f"({time.time() - t:.1f} s)\n")
    print(HEADER)
    gs = gain_bound(f, "squared")
    runs = [
        ("newton-pairwise (eq. 19)", lambda: run_existing(f, x0, "newton-pairwise", 6000)),
        ("gradient-squared (default gain)", lambda: run_existing(f, x0, "gradient-squared", 4000)),
        (f"gradient-squared (gain {gs:.5f})", lambda: run_existing(f, x0, "gradient-squared", 4000, gain=gs)),
        ("gradient-distance (default gain)", lambda: run_existing(f, x0, "gradient-distance", 4000)),
        ("lm-squared", lambda: run_ours(f, x0, L.lm_squared, 3000)),
        ("procrustes-newton g=1", lambda: run_ours(f, x0, L.procrustes_newton, 1500)),
        ("newton-robust (g=0.1)", lambda: run_ours(f, x0, L.procrustes_newton, 1500, **RECOMMENDED)),
    ]
    for name, fn in runs:
        t = time.time()
        err, tail = fn()
        print(summarize(name, err, tail, lim, f.template, f" ({time.time() - t:.0f} s)"), flush=True)
    print("\nUnder sensing (newton-robust):\n")
    print("| condition | final max err < 0.05 | late max err median | median steps / limit |\n|---|---|---|---|")
    for cond, val in [("noise", 0.05), ("noise", 0.1), ("delay", 200), ("loss", 0.9)]:
        r = sim.run(L.procrustes_newton, x0, f.template, np.asarray(f.distances), f.adjacency, n_steps=2000,
                    step_size=LAM, seed=a.seed, **{cond: val}, **RECOMMENDED)
        err = r["max_error"]
        k = convergence_steps(err, TOL)
        kk = k >= 0
        print(f"| {cond}={val} | {100 * (err[:, -1] < TOL).mean():.1f} % | {np.median(err[:, -200:].mean(1)):.4f} | "
              f"{np.median(k[kk] / lim[kk]):.3f} |", flush=True)


def large_template(n_side=(25, 40), spacing=0.2):
    g = np.stack(np.meshgrid(np.arange(n_side[1]), np.arange(n_side[0])), -1).reshape(-1, 2) * spacing
    return g.astype(float)


def cmd_large(a):
    c = large_template()
    f = nf.Formation.from_points(c, name="grid-25x40")
    n = c.shape[0]
    d = np.asarray(f.distances)
    adj = f.adjacency
    x0 = nf.random_initial_positions(f, n_trials=a.trials, rng=a.seed)
    t = time.time()
    lim = limit.physical_limit(x0, c, LAM)
    print(f"\n### N = {n} (25 x 40 grid, spacing 0.2), {a.trials} start(s); limit {lim} ({time.time() - t:.1f} s)\n")
    print("| law | condition | final max err | steps to 0.05 | steps / limit | steps to 1e-6 | wall |\n|---|---|---|---|---|---|---|")
    for name, law, kw, cond in [
        ("newton-robust", L.procrustes_newton, RECOMMENDED, {}),
        ("procrustes g=1", L.procrustes_newton, {"gain": 1.0}, {}),
        ("newton-robust", L.procrustes_newton, RECOMMENDED, {"noise": 0.05}),
        ("newton-robust", L.procrustes_newton, RECOMMENDED, {"delay": 100}),
        ("newton-robust", L.procrustes_newton, RECOMMENDED, {"loss": 0.9}),
    ]:
        t = time.time()
        r = sim.run(law, x0, c, d, adj, n_steps=a.steps, step_size=LAM, seed=a.seed, tail=10, **cond, **kw)
        err = r["max_error"]
        k = convergence_steps(err, TOL)
        k6 = convergence_steps(err, 1e-6)
        print(f"| {name} {kw} | {cond or 'nominal'} | {err[:, -1]} | {k} | {np.round(k / lim, 3)} | {k6} | "
              f"{time.time() - t:.0f} s |", flush=True)
    for method in ("gradient-squared", "newton-pairwise"):
        t = time.time()
        opts = {"gain": gain_bound(f, "squared")} if method == "gradient-squared" else {}
        err, _ = run_existing(f, x0, method, a.steps, **opts)
        k = convergence_steps(err, TOL)
        print(f"| {method} {opts} | nominal | {err[:, -1]} | {k} | {np.round(k / lim, 3)} | "
              f"{convergence_steps(err, 1e-6)} | {time.time() - t:.0f} s |", flush=True)


def cmd_limit_check(a):
    for f in (paper_triangle(), paper_parallelogram()):
        x0 = nf.random_initial_positions(f, n_trials=a.trials, rng=a.seed)
        t = time.time()
        lim = limit.physical_limit(x0, f.template, LAM)
        dt = time.time() - t
        c, rho = limit._centred(f.template)
        m = a.grid
        th = (np.arange(m) + 0.5) * 2 * np.pi / m
        xs = x0[: a.check]
        dense = np.full(len(xs), np.inf)
        best_th = np.zeros(len(xs))
        for rf in (False, True):
            for s in range(0, m, 4000):
                tt = th[s : s + 4000]
                tr = np.repeat(np.arange(len(xs)), len(tt))
                v = limit._f2d(xs, c, tr, np.tile(tt, len(xs)), np.full(tr.size, rf)).reshape(len(xs), -1)
                dense = np.minimum(dense, v.min(1))
        diff = lim[: a.check] * LAM - dense
        print(f"{f.name}: {a.trials} starts in {dt:.1f} s, median limit {np.median(lim):.2f} steps; "
              f"vs dense grid of {m} angles x 2 reflections on {a.check} starts: bnb - grid in "
              f"[{diff.min():.2e}, {diff.max():.2e}] length units (grid's own error <= rho*pi/M = {rho * np.pi / m:.1e})")
        # brute force: minimax of random placements never beats the bound
        rng = np.random.default_rng(1)
        th_r = rng.uniform(0, 2 * np.pi, (len(xs), 2000))
        rf_r = rng.random((len(xs), 2000)) < 0.5
        tr = np.repeat(np.arange(len(xs)), 2000)
        v = limit._f2d(xs, c, tr, th_r.ravel(), rf_r.ravel()).reshape(len(xs), -1).min(1)
        print(f"  random placements (2000 per start): min over them - bnb >= {(v - lim[: a.check] * LAM).min():.2e}")
    f = octahedron(side=a.side)
    x0 = nf.random_initial_positions(f, n_trials=a.trials, rng=a.seed)
    t = time.time()
    lim = limit.physical_limit(x0, f.template, LAM)
    dt = time.time() - t
    xs = x0[: a.check]
    t = time.time()
    big = limit.physical_limit(xs, f.template, LAM, n_samples=20000, n_keep=40, n_iter=120, seed=7)
    diff = lim[: a.check] - big
    print(f"octahedron side {a.side}: {a.trials} starts in {dt:.1f} s, median limit {np.median(lim):.2f} steps; "
          f"default search - big search (20000 samples, 40 refined, other seed) on {a.check} starts: "
          f"[{diff.min():.3e}, {diff.max():.3e}] steps, median {np.median(diff):.2e} ({time.time() - t:.0f} s)")


def cmd_gains(a):
    for f in (paper_triangle(), paper_parallelogram(), octahedron(side=a.side)):
        print(f"{f.name}: gradient-squared default {nf.laws.GradientSquared.default_gain(f):.5f}, "
              f"bound gain {gain_bound(f, 'squared'):.5f}; gradient-distance default "
              f"{nf.laws.GradientDistance.default_gain(f):.4f}, bound gain {gain_bound(f, 'distance'):.4f}")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("cmd", choices=["nominal", "robust", "3d", "large", "limit-check", "gains"])
    p.add_argument("--trials", type=int, default=None)
    p.add_argument("--seed", type=int, default=12345)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--laws", default="")
    p.add_argument("--conds", default="")
    p.add_argument("--shape", default="")
    p.add_argument("--side", type=float, default=6.0)
    p.add_argument("--check", type=int, default=50)
    p.add_argument("--grid", type=int, default=40000)
    a = p.parse_args()
    if a.trials is None:
        a.trials = {"large": 1, "limit-check": 2000}.get(a.cmd, 500)
    {"nominal": cmd_nominal, "robust": cmd_robust, "3d": cmd_3d, "large": cmd_large,
     "limit-check": cmd_limit_check, "gains": cmd_gains}[a.cmd](a)


if __name__ == "__main__":
    main()
