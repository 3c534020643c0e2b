"""Per-call time of :mod:`newtonform.robotarium`'s barrier certificates against rps's own.

Problem: N robots of the Robotarium (rps 2.1.0, vendored) on a jittered lattice (about
8 columns for 5 rows) around the arena's centre, its spacing 4 % above the safety
distance of the function's QP (at least 0.2 m: every start is safe), poses with random
headings, nominal velocities of 0.15 m/s towards the centroid (the robots push into the
crowd, so the barrier rows bind), rps's default settings of each function. Each function is called ``--calls``
times on the same input after one warm-up call (numba's compilation is not timed);
both the rps function (cvxopt at rps's own 1e-2 tolerance) and ours run in this one
process, and the table gives the ratio of their per-call times and the largest
difference of their outputs (ours is exact; rps's cvxopt stops at 1e-2).

Usage::

    python benchmarks/bench_robotarium.py                  # N = 6, 20, 50, 100
    python benchmarks/bench_robotarium.py --sizes 6,20 --calls 5
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

RPS = Path("/work/shared/vendor/robotarium_python_simulator")


def crowd(n: int, rng, spacing: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """Poses ``(3, n)`` and nominal single-integrator velocities ``(2, n)`` (module docstring)."""
    cols = int(np.ceil(np.sqrt(1.6 * n)))
    rows = int(np.ceil(n / cols))
    g = np.array([(a, b) for b in range(rows) for a in range(cols)][:n], dtype=float) * spacing
    g = g - g.mean(axis=0) + rng.uniform(-0.01, 0.01, size=g.shape) * spacing
    x = np.vstack([g.T, rng.uniform(-np.pi, np.pi, n)])
    to = -g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-9)
    return x, (0.15 * to).T.copy()


def per_call(f, args, calls: int) -> float:
    f(*args)
    t0 = time.perf_counter()
    for _ in range(calls):
        f(*args)
    return (time.perf_counter() - t0) / calls


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="6,20,50,100")
    ap.add_argument("--calls", type=int, default=20)
    a = ap.parse_args(argv)
    if not (RPS / "rps").is_dir():
        sys.exit(f"the vendored Robotarium simulator is absent ({RPS})")
    sys.path.insert(0, str(RPS))
    import rps.utilities.barrier_certificates as rbc
    import rps.utilities.transformations as rtr

    import newtonform.robotarium as nfr

    names = [
        "create_si_barrier_certificate",
        "create_si_barrier_certificate_with_boundary",
        "create_uni_barrier_certificate",
        "create_uni_barrier_certificate_with_boundary",
    ]
    rng = np.random.default_rng(0)
    print(
        f"{'function':46s} {'N':>4s} {'rps ms':>9s} {'ours ms':>9s} {'ratio':>8s} {'max diff':>9s}",
        flush=True,
    )
    #: The centre distance each function's QP keeps (rps's defaults).
    #: Unicycles: the projection points may be 2 projection_distance closer than the centres.
    safe = {names[0]: 0.15, names[1]: 0.15, names[2]: 0.15 + 4 * 0.05, names[3]: 0.12 + 4 * 0.03}
    for n in [int(s) for s in a.sizes.split(",")]:
        for name in names:
            x, dxi = crowd(n, rng, max(0.2, 1.04 * safe[name]))
            dxu = rtr.create_si_to_uni_dynamics()(dxi, x)
            args = (dxi, x[:2]) if name.startswith("create_si") else (dxu, x)
            f_rps, f_nf = getattr(rbc, name)(), getattr(nfr, name)()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t_rps = per_call(f_rps, args, max(1, a.calls // (1 + n // 20)))
                diff = float(np.max(np.abs(f_rps(*args) - f_nf(*args))))
            t_nf = per_call(f_nf, args, a.calls)
            print(
                f"{name:46s} {n:4d} {1e3 * t_rps:9.3f} {1e3 * t_nf:9.3f} {t_rps / t_nf:8.1f} {diff:9.2g}",
                flush=True,
            )


if __name__ == "__main__":
    main()
