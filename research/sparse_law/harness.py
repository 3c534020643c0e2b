"""Side-by-side table of the sparse-graph candidates (SURVEY.md, section 3).

    cd research/sparse_law
    ../../.venv/bin/python harness.py knn --quick --trials 100 > results/knn-quick.md
    ../../.venv/bin/python harness.py radius --trials 100 > results/radius.md
    ../../.venv/bin/python harness.py handedness --trials 100
    ../../.venv/bin/python harness.py twist      # 24 starts, random 20-robot shape, k = 4
    ../../.venv/bin/python harness.py gains      # the same starts, mu and g

Every cell: the same starts (``nf.random_initial_positions(f, n_trials=T, rng=12345)``,
uniform in [0, 10]^2), lambda = 0.01, 3000 steps, tolerance 0.05 on the max error over ALL
pairs (the whole shape, not only the sensed edges). "steps / limit" is the median over the
successful starts of (first step from which the all-pairs error stays below 0.05) / (the
start's physical limit, :func:`newtonform.alignment.physical_limit`, which does not depend on
the graph).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import newtonform as nf
import newtonform.rigidity as rig
from newtonform.alignment import physical_limit
from newtonform.metrics import convergence_steps

sys.path.insert(0, str(Path(__file__).parent))
from frames import frames_run  # noqa: E402

LAM, STEPS, TOL = 0.01, 3000, 0.05


def random_shape(n: int, seed: int) -> np.ndarray:
    """``n`` points uniform in a square of side ``sqrt(n)`` (one per unit area), >= 0.5 apart."""
    rng = np.random.default_rng(seed)
    side = np.sqrt(n)
    pts: list[np.ndarray] = []
    while len(pts) < n:
        p = rng.uniform(0, side, 2)
        if all(np.hypot(*(p - q)) >= 0.5 for q in pts):
            pts.append(p)
    return np.array(pts)


def all_pairs_error(positions: np.ndarray, template: np.ndarray) -> np.ndarray:
    """``(T, S, n, d) -> (T, S)``: max over all pairs of ``| ||x_i - x_j|| - d_ij |``."""
    dist = np.sqrt(((template[:, None] - template[None]) ** 2).sum(-1))
    out = np.empty(positions.shape[:2])
    for s in range(0, positions.shape[1], 250):
        x = positions[:, s : s + 250]
        dd = np.sqrt(((x[..., :, None, :] - x[..., None, :, :]) ** 2).sum(-1))
        out[:, s : s + 250] = np.abs(dd - dist).max(axis=(-1, -2))
    return out


def cells(quick: bool):
    tri, par = nf.get_formation("paper-triangle"), nf.get_formation("paper-parallelogram")
    out = [(tri, 3), (par, 3), (par, 4)]
    r20 = nf.Formation.from_points(random_shape(20, 1), name="random-20")
    out += [(r20, 4), (r20, 6)]
    if not quick:
        r100 = nf.Formation.from_points(random_shape(100, 2), name="random-100")
        out += [(r100, 4), (r100, 6)]
    return out


def row(name, steps, lim, extra=""):
    ok = steps >= 0
    ratio = np.median(steps[ok] / lim[ok]) if ok.any() else float("nan")
    return f"| {name} | {100 * ok.mean():.1f} % | {ratio:.3f} | {extra} |"


def connected(x: np.ndarray, radius: float) -> np.ndarray:
    """``(T, n, d) -> (T,)``: whether the graph of the robots within ``radius`` is connected."""
    t_n, n, _ = x.shape
    adj = np.sqrt(((x[:, :, None] - x[:, None]) ** 2).sum(-1)) <= radius
    reach = np.zeros((t_n, n), bool)
    reach[:, 0] = True
    for _ in range(n):
        reach = (adj & reach[:, None, :]).any(-1) | reach
    return reach.all(-1)


def cmd_knn(a):
    for base, k in cells(a.quick):
        edges = rig.knn_graph(base.template, k)
        rep = rig.analyze_rigidity(base.template, edges)
        f = nf.Formation.from_points(base.template, edges=edges, name=f"{base.name}-knn{k}")
        t_n = a.trials if base.n_robots <= 20 else max(a.trials // 4, 10)
        x0 = nf.random_initial_positions(f, n_trials=t_n, rng=12345)
        lim = physical_limit(x0, f.template, LAM)
        print(
            f"\n### {f.name}: {len(edges)} edges, infinitesimally rigid {rep.infinitesimally_rigid}, "
            f"{t_n} starts, median limit {np.median(lim):.0f} steps\n"
        )
        print("| law | formed | steps / limit | notes |\n|---|---|---|---|", flush=True)
        t = time.time()
        r = frames_run(
            x0, f.template, edges, n_steps=STEPS, mu=a.mu, gain=a.gain, mixing=a.mixing, stop_below=TOL / 5
        )
        print(
            row(
                f"frames ({a.mixing}, mu {a.mu:g}, g {a.gain:g})",
                convergence_steps(r["all_pairs"], TOL),
                lim,
                f"one frame message per robot and step; {time.time() - t:.0f} s",
            ),
            flush=True,
        )
        for method in ("newton-robust", "gradient-squared"):
            t = time.time()
            b = nf.simulate_batch(f, x0, n_steps=STEPS, step_size=LAM, method=method, step_rule="fixed")
            err = all_pairs_error(b.positions, f.template)
            print(row(method, convergence_steps(err, TOL), lim, f"{time.time() - t:.0f} s"), flush=True)


def cmd_radius(a):
    """Complete formation graph, sensing radius r: success over all starts and over the connected ones."""
    for name in ("paper-triangle", "paper-parallelogram"):
        f = nf.get_formation(name)
        x0 = nf.random_initial_positions(f, n_trials=a.trials, rng=12345)
        lim = physical_limit(x0, f.template, LAM)
        for r in (8.0, 5.0):
            conn = connected(x0, r)
            tmpl_edges = [
                (i, j)
                for i in range(f.n_robots)
                for j in range(i + 1, f.n_robots)
                if np.hypot(*(f.template[i] - f.template[j])) <= r
            ]
            rep = rig.analyze_rigidity(f.template, tmpl_edges)
            print(
                f"\n### {name}, sensing radius {r:g}: {conn.sum()} of {a.trials} starts connected; "
                f"the template's range graph ({len(tmpl_edges)} edges) infinitesimally rigid "
                f"{rep.infinitesimally_rigid}\n"
            )
            print(
                "| law | formed (all starts) | formed (connected starts) | steps / limit |\n|---|---|---|---|"
            )
            res = {}
            r_run = frames_run(
                x0,
                f.template,
                n_steps=STEPS,
                mu=a.mu,
                gain=a.gain,
                mixing=a.mixing,
                stop_below=TOL / 5,
                sensing_radius=r,
            )
            res[f"frames ({a.mixing}, mu {a.mu:g}, g {a.gain:g})"] = convergence_steps(
                r_run["all_pairs"], TOL
            )
            for method in ("newton-robust", "gradient-squared"):
                b = nf.simulate_batch(
                    f, x0, n_steps=STEPS, step_size=LAM, method=method, step_rule="fixed", sensing_radius=r
                )
                res[method] = convergence_steps(all_pairs_error(b.positions, f.template), TOL)
            for law, st in res.items():
                ok = st >= 0
                ratio = np.median(st[ok] / lim[ok]) if ok.any() else float("nan")
                print(
                    f"| {law} | {100 * ok.mean():.1f} % | {100 * ok[conn].mean():.1f} % | {ratio:.3f} |",
                    flush=True,
                )


def cmd_handedness(a):
    """Why handedness needs a consensus of its own: the free fits split into mirrored groups."""
    base = nf.get_formation("paper-triangle")
    edges = rig.knn_graph(base.template, 3)
    x0 = nf.random_initial_positions(base, n_trials=a.trials, rng=12345)
    for hand in ("free", "flood", "rotation"):
        r = frames_run(x0, base.template, edges, n_steps=STEPS, mu=a.mu, handedness=hand, mixing="procrustes")
        st = convergence_steps(r["all_pairs"], TOL)
        det = np.sign(np.linalg.det(r["rot"]))
        split = det.min(-1) != det.max(-1)
        print(
            f"{hand}: formed {(st >= 0).sum()} of {a.trials}; failed starts whose final frames mix "
            f"handedness: {(split & (st < 0)).sum()}"
        )


def _random20():
    c = random_shape(20, 1)
    edges = rig.knn_graph(c, 4)
    x0 = nf.random_initial_positions(nf.Formation.from_points(c, edges=edges), n_trials=24, rng=12345)
    return c, edges, x0


def cmd_twist(a):
    """Projecting at every step leaves twisted frames; the linear mixing does not (24 starts)."""
    c, edges, x0 = _random20()
    for mixing in ("procrustes", "linear"):
        r = frames_run(x0, c, edges, n_steps=STEPS, mu=4.0, gain=0.1, mixing=mixing)
        st = convergence_steps(r["all_pairs"], TOL)
        ang = np.unwrap(np.arctan2(r["rot"][..., 0, 1], r["rot"][..., 0, 0]), axis=-1)
        bad = st < 0
        print(
            f"{mixing}: formed {(~bad).sum()} of {len(st)}; failed: final all-pairs errors "
            f"{np.unique(r['all_pairs'][bad, -1].round(2))}, frame angle spread "
            f"{np.ptp(ang[bad], axis=-1).round(1) if bad.any() else '-'} rad"
        )


def cmd_gains(a):
    """Median steps / limit against mu and g, random 20-robot shape, k = 4, 24 starts."""
    c, edges, x0 = _random20()
    lim = physical_limit(x0, c, LAM)
    for mu, g in ((4, 0.1), (4, 0.3), (4, 1.0), (16, 0.3), (1, 0.3)):
        r = frames_run(x0, c, edges, n_steps=STEPS, mu=mu, gain=g, stop_below=TOL / 5)
        st = convergence_steps(r["all_pairs"], TOL)
        ok = st >= 0
        print(
            f"mu {mu:g}, g {g:g}: formed {ok.sum()} of {len(st)}, median steps / limit "
            f"{np.median(st[ok] / lim[ok]):.3f}",
            flush=True,
        )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument(
        "mode", nargs="?", default="knn", choices=("knn", "radius", "handedness", "twist", "gains")
    )
    ap.add_argument("--trials", type=int, default=200)
    ap.add_argument("--quick", action="store_true", help="skip the 100-robot shape")
    ap.add_argument("--mu", type=float, default=4.0)
    ap.add_argument("--gain", type=float, default=1.0, help="the Newton step's gain g inside lambda / g")
    ap.add_argument("--mixing", default="linear", choices=("linear", "procrustes"))
    a = ap.parse_args()
    modes = {
        "knn": cmd_knn,
        "radius": cmd_radius,
        "handedness": cmd_handedness,
        "twist": cmd_twist,
        "gains": cmd_gains,
    }
    modes[a.mode](a)


if __name__ == "__main__":
    main()
