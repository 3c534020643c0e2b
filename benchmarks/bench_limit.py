"""The physical limit: the package's minimax alignment against the research prototype, and its cost.

Prints, in one run (each time the best of ``--repeat``, compilation excluded):

* ``newtonform.alignment.physical_limit`` on ``--trials`` starts of the paper's triangle
  and parallelogram against ``research/robust_law/limit.py`` (the prototype it was built
  from) on the same starts, as a ratio, with the largest difference of their values;
* the same for the octahedron (side 6, 3-D) on ``--trials-3d`` starts;
* on a batch of the triangle (1000 trials x 2000 steps, compiled newton-pairwise): the
  time of ``batch_metrics`` (every results column) with and without the limit cached,
  and of ``physical_limit`` alone (default accuracy, and the column's), as ratios of
  the time of ``simulate_batch``.

Usage::

    python benchmarks/bench_limit.py
    python benchmarks/bench_limit.py --trials 500 --trials-3d 20 --repeat 2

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


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=2000)
    ap.add_argument("--trials-3d", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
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


if __name__ == "__main__":
    raise SystemExit(main())
