"""The physical limit: the package's minimax alignment against the research prototype, and its cost.

Prints, in one run (each time the best of ``--repeat``, compilation excluded):

* ``newtonform.alignment.physical_limit`` on ``--trials`` starts of the paper's triangle
  and parallelogram against ``research/robust_law/limit.py`` (the prototype it was built
  from) on the same starts, as a ratio, with the largest difference of their values;
* the same for the octahedron (side 6, 3-D) on ``--trials-3d`` starts;
* on a batch of the triangle (1000 trials x 2000 steps, compiled newton-pairwise): the
  time of ``batch_metrics`` (every results column) with and without the limit cached,
  and of ``physical_limit`` alone (default accuracy, and the column's), as ratios of
  the time of ``simulate_batch``;
* with ``--scaling N1,N2,...``: ``physical_limit`` of one start of ``polygon-N`` (the
  CLI's start box ``[0, 10]^2``, the column's accuracy ``LIMIT_STEP_TOL`` steps) at each N,
  as ``time / (N log N)`` relative to the first N (flat: O(N log N)), and the same for the
  branch and bound bounded by the template's enclosing radius alone (the search before
  the start's radius bounded it, whose number of cells grows with N: ratios growing like
  N), up to ``--scaling-template-max`` robots, with the difference of the two limits.
  These times are CPU seconds of the process (every thread), not wall time.

Usage::

    python benchmarks/bench_limit.py
    python benchmarks/bench_limit.py --trials 500 --trials-3d 20 --repeat 2
    python benchmarks/bench_limit.py --scaling 1000,2000,5000,20000 --repeat 1

The machine may be shared: compare the ratios, measured in one run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import newtonform as nf
from newtonform import metrics, shapes
from newtonform.alignment import physical_limit

ROOT = Path(__file__).resolve().parents[1]


def best(fn, repeat: int, clock=time.perf_counter) -> float:
    times = []
    for _ in range(repeat):
        t = clock()
        fn()
        times.append(clock() - t)
    return min(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=2000)
    ap.add_argument("--trials-3d", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--scaling", type=str, default=None, help="comma-separated N: only the scaling part")
    ap.add_argument("--scaling-template-max", type=int, default=5000)
    args = ap.parse_args(argv)
    if args.scaling:
        return scaling([int(n) for n in args.scaling.split(",")], args.repeat, args.scaling_template_max)
    sys.path.insert(0, str(ROOT / "research" / "robust_law"))
    import limit as prototype  # research/robust_law/limit.py

    cases = [
        (nf.get_formation("paper-triangle"), args.trials),
        (nf.get_formation("paper-parallelogram"), args.trials),
        (shapes.octahedron(side=6.0), args.trials_3d),
    ]
    for f, n in cases:
        x = nf.random_initial_positions(f, n_trials=n, rng=12345)
        physical_limit(x[:2], f.template)  # compile
        prototype.physical_limit(x[:2], f.template)
        ours = physical_limit(x, f.template)
        theirs = prototype.physical_limit(x, f.template)
        t_ours = best(lambda: physical_limit(x, f.template), args.repeat)  # noqa: B023
        t_theirs = best(lambda: prototype.physical_limit(x, f.template), args.repeat)  # noqa: B023
        print(
            f"{f.name} ({f.dim}-D), {n} starts: median limit {np.median(ours):.2f} steps; "
            f"time prototype / package = {t_theirs / t_ours:.2f}; "
            f"package - prototype: max {np.max(ours - theirs):.3g}, min {np.min(ours - theirs):.3g} steps"
        )
    f = nf.get_formation("paper-triangle")
    x = nf.random_initial_positions(f, n_trials=min(args.trials, 1000), rng=1)
    kw = dict(n_steps=2000, record_every=None, tail=100)
    nf.simulate_batch(f, x[:2], **kw)
    batch = nf.simulate_batch(f, x, **kw)
    t_sim = best(lambda: nf.simulate_batch(f, x, **kw), args.repeat)
    metrics._LIMITS.clear()
    metrics.batch_metrics(batch)
    t_metrics = best(lambda: (metrics._LIMITS.clear(), metrics.batch_metrics(batch)), args.repeat)
    t_cached = best(lambda: metrics.batch_metrics(batch), args.repeat)
    x0, tol = batch.positions[:, 0], metrics.LIMIT_STEP_TOL * 0.01
    t_limit = best(lambda: physical_limit(x0, f.template), args.repeat)
    t_column = best(lambda: physical_limit(x0, f.template, tol=tol), args.repeat)
    print(
        f"paper-triangle, {len(x)} trials x 2000 steps: "
        f"batch_metrics / simulate_batch = {t_metrics / t_sim:.3f} "
        f"(limit cached: {t_cached / t_sim:.3f}); physical_limit / simulate_batch = {t_limit / t_sim:.3f} "
        f"(to 1e-6 length), {t_column / t_sim:.3f} (to LIMIT_STEP_TOL steps, as in the column)"
    )
    return 0


def _template_bound_limit(x: np.ndarray, c: np.ndarray, lam: float, tol: float) -> float:
    """The limit of one start by the branch and bound bounded by the template's radius alone."""
    from newtonform._enclosing import minimax_angles_2d
    from newtonform.alignment import _N0, _radii

    rho, ctr = _radii(c[None], c * 0.0, np.zeros(1, dtype=np.int64), np.eye(2)[None])
    cc = np.ascontiguousarray(c - ctr[0])
    order = np.random.default_rng(0).permutation(len(c))
    arg_t, arg_s = np.zeros(1), np.ones(1)
    minimax_angles_2d(np.ascontiguousarray(x[None]), cc, order, float(rho[0]), tol, _N0, arg_t, arg_s)
    co, si, sg = np.cos(arg_t[0]), np.sin(arg_t[0]), arg_s[0]
    rot = np.array([[[co, -si * sg], [si, co * sg]]])
    return float(_radii(x[None], c, np.zeros(1, dtype=np.int64), rot)[0][0]) / lam


def scaling(sizes: list[int], repeat: int, template_max: int) -> int:
    """The physical limit's time against N on ``polygon-N`` (see the module docstring)."""
    lam = 0.01
    tol = metrics.LIMIT_STEP_TOL * lam
    cpu = time.process_time  # CPU seconds of every thread: the machine may be shared
    small = nf.get_formation("polygon-8")
    physical_limit(nf.random_initial_positions(small, rng=0), small.template, lam, tol=tol)  # compile
    _template_bound_limit(nf.random_initial_positions(small, rng=0), small.template, lam, tol)
    base = base_old = None
    for n in sizes:
        f = nf.get_formation(f"polygon-{n}", distance_storage="template")
        x = nf.random_initial_positions(f, rng=0)
        value = float(physical_limit(x, f.template, lam, tol=tol))
        t = best(lambda: physical_limit(x, f.template, lam, tol=tol), repeat, cpu)  # noqa: B023
        per = t / (n * np.log(n))
        base = base or per
        line = f"polygon-{n}: limit {value:.2f} steps, {t:.3f} s CPU, time / (N log N) x {per / base:.2f}"
        if n <= template_max:
            old = _template_bound_limit(x, f.template, lam, tol)
            t_old = best(lambda: _template_bound_limit(x, f.template, lam, tol), repeat, cpu)  # noqa: B023
            per_old = t_old / (n * np.log(n))
            base_old = base_old or per_old
            line += (
                f"; template's radius alone: {t_old:.3f} s CPU, time / (N log N) x {per_old / base_old:.2f}, "
                f"limit difference {value - old:.2g} steps"
            )
        print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
