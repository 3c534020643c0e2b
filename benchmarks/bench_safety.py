"""Per-solve time of the compiled barrier-QP filter against the dense reference (DAQP).

Problem (a squeezed swarm, as one discrete step): N robots uniform in a square of
half-side ``0.1225 sqrt(N)`` with every pair at least ``1.05 D_s`` apart (``D_s = 0.15``:
robot radius 0.07, margin 0.01), nominal moves of full length ``lam = 0.05`` towards the
centroid (direction ``centroid - x + N(0, 0.05^2)``), outer octagon speed rows,
``gamma = 0.5``. One QP over all robots (``2 N`` variables).

Columns: rows of the unpruned QP (pairs + 8 N speed rows), pair rows kept by exact
pruning and all rows kept (with the speed rows of the robots left in the QP),
rows with a positive multiplier, Hildreth sweeps (max), the compiled filter per solve
(pruned and unpruned, through :func:`newtonform.safety.cbf_filter_trial`), DAQP per
solve on the prebuilt dense unpruned QP, and the largest difference of the moves.

Usage::

    python benchmarks/bench_safety.py                  # N = 6, 20, 50, 100
    python benchmarks/bench_safety.py --sizes 6,20 --problems 10
    python benchmarks/bench_safety.py --scale 1000,10000   # cost per step at large N (cell grid)
    python benchmarks/bench_safety.py --step               # filter against the law step

``--scale``: one trial of N robots on a jittered square lattice of spacing ``1.05 D_s``
(the squeezed swarm above, at constant density), nominal moves of full length, towards
the centre with ``--squeeze`` (every robot pushes into the crowd: the QP is one coupled
problem and the solver's sweeps dominate), random directions otherwise; the time per step
of :func:`newtonform.safety.filter_moves` (one QP per trial, and one per robot) with the
candidate pairs from the cell grid (``pairs="grid"``) and, up to N = 2000, testing every
pair (``pairs="all"``), and the time per robot: flat when the cost grows linearly.

``--step``: the filter's cost per step against the unfiltered step (the compiled
``newton-pairwise`` law step), for a batch of 2000 six-robot trials (``paper-triangle``,
radius 0.5, random starts) and for one trial of N = 1000 robots (a 40 x 25 grid of
spacing 1, radius 0.3, starts jittered around a scaled copy).

Timings are the best of ``--repeat`` passes over ``--problems`` random problems, mean
per problem. The machine may be shared: compare ratios within one run.
"""

from __future__ import annotations

import argparse

import numpy as np

from _timing import best
from newtonform.safety import INFO_SIZE, OK, cbf_filter_trial, reference_qp, speed_polytope, workspace

R, MARGIN, GAMMA, LAM = 0.07, 0.01, 0.5, 0.05
DS = 2 * R + MARGIN


def problem(n, rng):
    half = 0.1225 * np.sqrt(n)
    pts = np.empty((0, 2))
    while len(pts) < n:
        x = rng.uniform(-half, half, 2)
        if len(pts) == 0 or np.min(np.linalg.norm(pts - x, axis=1)) >= 1.05 * DS:
            pts = np.vstack([pts, x])
    u = pts.mean(axis=0) - pts + rng.normal(0, 0.05, pts.shape)
    return pts, LAM * u / np.linalg.norm(u, axis=1, keepdims=True)


def pairs_kept(p, ratio):
    """Pair rows that survive pruning: gamma h <= 2 |d| (R_i + R_j), R = ratio lam."""
    d = np.linalg.norm(p[:, None] - p[None], axis=2)[np.triu_indices(len(p), 1)]
    return int(np.sum(GAMMA * (d * d - DS * DS) <= 2 * d * 2 * ratio * LAM))


def best_time(fn, repeat):
    return best(fn, repeat, warmup=False)


def lattice(n, rng, squeeze=False):
    """N robots on a jittered square lattice of spacing 1.05 D_s; random moves, or towards the centre."""
    side = int(np.ceil(np.sqrt(n)))
    g = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n] * 1.05 * DS
    g = g + rng.uniform(-0.01 * DS, 0.01 * DS, g.shape)
    u = (g.mean(axis=0) - g if squeeze else 0.0) + rng.normal(0, 0.05, g.shape)
    return g, LAM * u / np.linalg.norm(u, axis=1, keepdims=True)


def scale(sizes, repeat, seed, squeeze=False):
    from newtonform.safety import filter_moves

    print(
        "| N | per-trial QP, grid: per step | per robot | all pairs: per step | per-robot QPs, grid "
        "| per robot | rows kept | status |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for n in sizes:
        rng = np.random.default_rng([seed, n])
        p, u = lattice(n, rng, squeeze)
        lam = np.full((1, n), LAM)
        kw = dict(robot_radius=R, margin=MARGIN, gamma=GAMMA, return_info=True)

        def run(pairs, dec=False, p=p, u=u, lam=lam, kw=kw):
            return filter_moves(p[None], u[None], lam, pairs=pairs, decentralized=dec, **kw)

        _, st, info = filter_moves(p[None], u[None], lam, pairs="grid", **kw)  # compile
        t_grid = best_time(lambda: run("grid"), repeat)
        run("grid", True)
        t_dec = best_time(lambda: run("grid", True), repeat)
        t_all = float("nan")
        if n <= 2000:
            t_all = best_time(lambda: run("all"), repeat)
        print(
            f"| {n} | {t_grid * 1e3:.2f} ms | {t_grid / n * 1e6:.2f} µs | {t_all * 1e3:.2f} ms "
            f"| {t_dec * 1e3:.2f} ms | {t_dec / n * 1e6:.2f} µs | {int(info[0, 0])} | {int(st[0])} |"
        )


def step_cost(repeat, seed):
    import newtonform as nf
    from newtonform.laws import make_law
    from newtonform.safety import filter_moves

    cases = []
    f6 = nf.get_formation("paper-triangle")
    x6 = nf.random_initial_positions(f6, n_trials=2000, rng=seed, robot_radius=0.5)
    cases.append(("2000 trials x 6 robots", f6, x6, 0.5))
    f1k = nf.get_formation("grid-40x25")
    rng = np.random.default_rng(seed)
    x1k = (f1k.template * 1.3 + rng.uniform(-0.1, 0.1, f1k.template.shape))[None]
    cases.append(("1 trial x 1000 robots", f1k, x1k, 0.3))
    print("| batch | law step (compiled) | cbf filter | filter / law |")
    print("|---|---|---|---|")
    for label, f, x, r in cases:
        law = make_law("newton-pairwise", f)
        lam = np.full(x.shape[:2], 0.01)
        moves = law.step(x, lam).displacement
        filter_moves(x, moves, lam, robot_radius=r, margin=1e-3)
        t_law = best_time(lambda law=law, x=x, lam=lam: law.step(x, lam), repeat)
        t_f = best_time(
            lambda x=x, m=moves, lam=lam, r=r: filter_moves(x, m, lam, robot_radius=r, margin=1e-3), repeat
        )
        print(f"| {label} | {t_law * 1e3:.2f} ms | {t_f * 1e3:.2f} ms | {t_f / t_law:.2f} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="6,20,50,100")
    ap.add_argument("--problems", type=int, default=20)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scale", default=None, metavar="N,N,...", help="cost per step at large N")
    ap.add_argument("--squeeze", action="store_true", help="--scale: moves towards the centre (worst case)")
    ap.add_argument("--step", action="store_true", help="the filter against the law step")
    args = ap.parse_args(argv)
    if args.scale:
        scale([int(v) for v in args.scale.split(",")], args.repeat, args.seed, args.squeeze)
        return
    if args.step:
        step_cost(args.repeat, args.seed)
        return
    import daqp

    dirs, ratio = speed_polytope(2)
    e = (np.zeros((0, 3)), np.zeros((0, 2, 2)), np.zeros((0, 1, 2)), np.zeros(0, dtype=np.int64))
    print(
        "| N | vars | rows (unpruned) | pair rows kept | rows kept | active rows | sweeps | compiled, pruned "
        "| compiled, unpruned | DAQP (dense, unpruned) | max abs diff |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for n in map(int, args.sizes.split(",")):
        rng = np.random.default_rng([args.seed, n])
        probs = [problem(n, rng) for _ in range(args.problems)]
        lam = np.full(n, LAM)
        iw, fw = workspace(n, 2, 0, dirs.shape[0])
        out = np.empty((n, 2))
        info = np.zeros(INFO_SIZE, dtype=np.int64)
        kept = active = sweeps = full = 0
        results = {}

        def compiled(
            prune, keep=False, probs=probs, lam=lam, iw=iw, fw=fw, out=out, info=info, results=results
        ):
            nonlocal kept, active, sweeps, full
            for k, (p, u) in enumerate(probs):
                st = cbf_filter_trial(
                    p,
                    u,
                    lam,
                    R,
                    MARGIN,
                    GAMMA,
                    *e,
                    dirs,
                    1.0,
                    ratio,
                    prune,
                    False,
                    1e-12,
                    100_000,
                    out,
                    iw,
                    fw,
                    info,
                )
                if keep:
                    assert st == OK, st
                    results[k] = out.copy()
                    kept += info[0]
                    full = info[1]
                    active += info[3]
                    sweeps = max(sweeps, info[2])

        compiled(True, keep=True)  # compile and record
        t_pruned = best_time(lambda: compiled(True), args.repeat) / len(probs)
        t_full = best_time(lambda: compiled(False), args.repeat) / len(probs)
        dense = []
        for p, u in probs:
            A, b = reference_qp(
                p, u, lam, robot_radius=R, margin=MARGIN, gamma=GAMMA, world=None, dirs=dirs, face_scale=1.0
            )
            dense.append((u.ravel(), np.ascontiguousarray(A), b, np.full(b.shape, -1e30)))
        H = np.eye(2 * n)
        sols = []

        def run_daqp(dense=dense, H=H, sols=sols):
            sols.clear()
            for u0, A, b, lo in dense:
                x, _, flag, _ = daqp.solve(H, -u0, A, b, lo, primal_tol=1e-12, dual_tol=1e-12)
                assert flag == 1, flag
                sols.append(x)

        pk = np.mean([pairs_kept(p, ratio) for p, _ in probs])
        t_daqp = best_time(run_daqp, max(1, args.repeat // 2)) / len(probs)
        diff = max(float(np.max(np.abs(results[k].ravel() - sols[k]))) for k in range(len(probs)))
        print(
            f"| {n} | {2 * n} | {full} | {pk:.1f} | {kept / len(probs):.1f} | {active / len(probs):.1f} "
            f"| {sweeps} "
            f"| {t_pruned * 1e6:.1f} µs | {t_full * 1e6:.1f} µs | {t_daqp * 1e6:.1f} µs | {diff:.1e} |"
        )


if __name__ == "__main__":
    main()
