"""Speed of the compiled kernels against the NumPy-vectorized and the literal implementations.

Prints, in one run:

* the compile time of the kernels in a first process (empty disk cache) and a
  second one (cache filled by the first);
* pair updates per second (one ordered pair ``(i, j)`` of one trial per update)
  of one pairwise Newton step (eq. 19 weighting) for each case, by the kernel
  (all threads and one thread), by the NumPy-vectorized reference and by the
  literal per-pair loop, and the ratios between them;
* the other laws at one size, the template-distance option, and the machine's
  square-root-plus-division ceiling, which bounds the kernel (one of each per pair);
* the wall time of a full sweep (10,000 paper-triangle trials x 2,000 steps
  by default), compile included: through ``newtonform.sweep.run_sweep`` with 2
  workers when that module exists, and through ``simulate_batch`` in one process.

Usage::

    python benchmarks/bench_kernels.py                 # everything (several minutes)
    python benchmarks/bench_kernels.py --quick         # small cases, no sweep (about a minute)
    python benchmarks/bench_kernels.py --cases 1000,batch --no-sweep
    python benchmarks/bench_kernels.py --one-step 20000    # peak memory of one N = 20,000 step

Timings are the best of ``--repeat`` runs, each at least ``--min-time`` seconds.
The machine may be shared: compare the ratios, which are measured in one run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import textwrap
import time

import numba
import numpy as np

import newtonform as nf
from _timing import best_time
from newtonform import kernels
from newtonform.laws.literal import pairwise_directions_literal

CASES = ("6", "100", "1000", "10000", "batch")


# -- timing -------------------------------------------------------------------------


def with_threads(n: int, fn):
    old = numba.get_num_threads()
    numba.set_num_threads(n)
    try:
        return fn()
    finally:
        numba.set_num_threads(old)


# -- problems -----------------------------------------------------------------------
def problem(case: str, rng, storage: str = "matrix"):
    """(formation, positions (n_trials, n, 2), step sizes) of a benchmark case."""
    if case == "batch":
        f = nf.get_formation("paper-triangle")
        x = nf.random_initial_positions(f, n_trials=10_000, rng=rng)
    elif case == "6":
        f = nf.get_formation("paper-triangle")
        x = nf.random_initial_positions(f, n_trials=1, rng=rng)
    else:
        n = int(case)
        side = 3.0 * np.sqrt(n)  # about one robot per 9 square units
        pts = rng.uniform(0.0, side, (n, 2))
        f = nf.Formation.from_points(pts, name=f"random-{n}", distance_storage=storage)
        x = rng.uniform(0.0, side, (1, n, 2))
    lam = np.full(x.shape[:2], 0.01)
    return f, x, lam


def available_memory() -> float:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    return float("inf")


# -- the three implementations --------------------------------------------------------
def kernel_rate(ctrl, x, lam, pairs, args) -> tuple[float, float]:
    def run():
        return ctrl.step(x, lam)

    t_all = best_time(run, repeat=args.repeat, min_time=args.min_time)
    t_one = with_threads(1, lambda: best_time(run, repeat=args.repeat, min_time=args.min_time))
    return pairs / t_all, pairs / t_one


def numpy_rate(ctrl, x, lam, pairs, args) -> tuple[float | None, str]:
    need = 110.0 * pairs  # bytes, measured: about 104 per pair for the (n, n, dim) temporaries
    if need > 0.6 * available_memory():
        return None, f"skipped: needs ~{need / 1e9:.0f} GB, {available_memory() / 1e9:.0f} GB free"
    repeat = args.repeat if pairs < 10**7 else 1
    t = best_time(lambda: ctrl._step_numpy(x, lam), repeat=repeat, min_time=args.min_time)
    return pairs / t, ""


def literal_rate(f, x, args) -> tuple[float, str]:
    """Pair updates per second of ``pairwise_directions_literal``.

    Small cases run whole. For 1000 robots or more it runs on a sample of rows
    (robots ``0..R-1`` keep their neighbours, the other rows are emptied); the
    loop still visits every empty pair, so the time of an all-empty graph,
    measured too, is subtracted.
    """
    d, adj = np.asarray(f.distances), np.asarray(f.adjacency)
    n_trials, n = x.shape[:2]
    if n < 1000:
        trials = min(n_trials, 100)
        t0 = time.perf_counter()
        for t in range(trials):
            pairwise_directions_literal(x[t], d, adj, "error")
        dt = time.perf_counter() - t0
        return trials * n * (n - 1) / dt, f"{trials} trial(s), every pair"
    rows = args.literal_rows if n <= 1000 else max(1, args.literal_rows // 10)
    sample = adj.copy()
    sample[rows:] = False
    empty = np.zeros_like(adj)
    t0 = time.perf_counter()
    pairwise_directions_literal(x[0], d, sample, "error")
    t_sample = time.perf_counter() - t0
    t0 = time.perf_counter()
    pairwise_directions_literal(x[0], d, empty, "error")
    t_empty = time.perf_counter() - t0
    pairs = rows * (n - 1)
    note = (
        f"{rows} rows: {t_sample:.1f} s, minus {t_empty:.1f} s for the loop over the "
        f"{n * n - pairs} skipped pairs"
    )
    return pairs / max(t_sample - t_empty, 1e-9), note


# -- sections -----------------------------------------------------------------------
def machine() -> None:
    cpu = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next(line.split(":", 1)[1].strip() for line in fh if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    print(
        f"machine: {cpu}; {os.cpu_count()} logical CPUs; numba {numba.__version__}, "
        f"{numba.get_num_threads()} threads, layer {numba.threading_layer()}; numpy {np.__version__}"
    )
    try:
        print(f"load average at start: {', '.join(f'{v:.2f}' for v in os.getloadavg())}")
    except OSError:
        pass


COMPILE_SNIPPET = """
import json, time
t0 = time.perf_counter()
import newtonform.kernels as k
t1 = time.perf_counter()
w = k.warmup()
print(json.dumps({"import": t1 - t0, "warmup": w}))
"""


def compile_times() -> None:
    print("\n== compile time (kernels for dim 2 and 3, distances from a matrix and a template) ==")
    with tempfile.TemporaryDirectory(prefix="nf-numba-cache-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("first process (empty cache)", "second process (cache on disk)"):
            t0 = time.perf_counter()
            out = subprocess.run(
                [sys.executable, "-c", COMPILE_SNIPPET], env=env, check=True, capture_output=True, text=True
            )
            wall = time.perf_counter() - t0
            r = json.loads(out.stdout.strip().splitlines()[-1])
            print(
                f"  {label:32s} compile/load {r['warmup']:6.2f} s   import {r['import']:5.2f} s"
                f"   process wall {wall:5.2f} s"
            )


def pair_rates(args) -> None:
    print("\n== one newton-pairwise step (eq. 19), pair updates per second ==")
    head = (
        f"{'case':>12} {'pairs/step':>11} {'kernel':>10} {'kernel 1t':>10} {'numpy':>10} "
        f"{'literal':>10} {'k/numpy':>8} {'k/literal':>10}"
    )
    print(head)
    notes = []
    rng = np.random.default_rng(20240501)
    for case in args.cases:
        f, x, lam = problem(case, rng)
        ctrl = nf.make_law("newton-pairwise", f)
        n = f.n_robots
        pairs = x.shape[0] * n * (n - 1)
        k_all, k_one = kernel_rate(ctrl, x, lam, pairs, args)
        np_r, np_note = numpy_rate(ctrl, x, lam, pairs, args) if not args.no_numpy else (None, "off")
        lit_r, lit_note = literal_rate(f, x, args) if not args.no_literal else (None, "off")
        label = "10000 x N=6" if case == "batch" else f"N={n}"

        def fmt(v):
            return f"{v:10.3e}" if v is not None else f"{'-':>10}"

        def ratio(a, b):
            return f"{a / b:8.1f}" if b else f"{'-':>8}"

        print(
            f"{label:>12} {pairs:11d} {fmt(k_all)} {fmt(k_one)} {fmt(np_r)} {fmt(lit_r)} "
            f"{ratio(k_all, np_r)} {ratio(k_all, lit_r):>10}",
            flush=True,
        )
        if np_note:
            notes.append(f"{label}: numpy {np_note}")
        if lit_note:
            notes.append(f"{label}: literal {lit_note}")
    print(
        "  kernel = all numba threads, kernel 1t = one thread; literal = "
        "controllers.literal.pairwise_directions_literal"
    )
    for note in notes:
        print(f"  {note}")


def other_laws(args) -> None:
    n = args.laws_n
    print(f"\n== every compiled law at N={n}: pair updates per second ==")
    rng = np.random.default_rng(7)
    f, x, lam = problem(str(n), rng)
    pairs = n * (n - 1)
    print(f"{'law':>28} {'kernel':>10} {'numpy':>10} {'k/numpy':>8}")
    laws = [("newton-pairwise", {"weighting": w}) for w in ("error", "inverse", "sum")]
    laws += [(m, {}) for m in ("gradient-squared", "gradient-distance", "consensus")]
    for method, opts in laws:
        ctrl = nf.make_law(method, f, **opts)
        k = pairs / best_time(lambda c=ctrl: c.step(x, lam), repeat=args.repeat, min_time=args.min_time)
        p = pairs / best_time(lambda c=ctrl: c._step_numpy(x, lam), repeat=1, min_time=args.min_time)
        name = method + (f" ({opts['weighting']})" if opts else "")
        print(f"{name:>28} {k:10.3e} {p:10.3e} {k / p:8.1f}", flush=True)


def template_option(args) -> None:
    n = args.template_n
    print(f"\n== desired distances from the template instead of a matrix, N={n} ==")
    rng = np.random.default_rng(11)
    pts = rng.uniform(0.0, 3.0 * np.sqrt(n), (n, 2))
    x = rng.uniform(0.0, 3.0 * np.sqrt(n), (1, n, 2))
    lam = np.full((1, n), 0.01)
    pairs = n * (n - 1)
    for storage in ("matrix", "template"):
        f = nf.Formation.from_points(pts, distance_storage=storage)
        ctrl = nf.make_law("newton-pairwise", f)
        r = pairs / best_time(lambda c=ctrl: c.step(x, lam), repeat=args.repeat, min_time=args.min_time)
        print(f"  {storage:>8}: {r:10.3e} pair updates/s")


@numba.njit(parallel=True, fastmath={"reassoc", "contract"}, error_model="numpy")
def _sqrt_div(a, b, reps, out):
    """``reps`` passes of ``sum_j a_j / sqrt(b_j + r)``, split over the threads."""
    n_chunks = out.shape[0]
    step = a.shape[0] // n_chunks
    for c in numba.prange(n_chunks):
        s = 0.0
        for r in range(reps):
            for j in range(c * step, (c + 1) * step):
                s += a[j] / np.sqrt(b[j] + r)
        out[c] = s


def ceiling(args) -> None:
    print("\n== ceiling: one square root and one division per element (SIMD, all threads) ==")
    a = np.random.default_rng(0).uniform(1.0, 2.0, 8192)
    b = a + 1.0
    out = np.empty(numba.get_num_threads() * 4)
    reps = 2000
    _sqrt_div(a, b, 1, out)
    t = best_time(lambda: _sqrt_div(a, b, reps, out), repeat=args.repeat, min_time=args.min_time)
    rate = reps * len(a) / t
    t1 = with_threads(
        1, lambda: best_time(lambda: _sqrt_div(a, b, reps, out), repeat=args.repeat, min_time=args.min_time)
    )
    print(
        f"  {rate:10.3e} sqrt+div per second ({reps * len(a) / t1:10.3e} on one thread); "
        "the kernel needs one of each per pair"
    )


SWEEP_SNIPPET = """
import json, sys, tempfile, time
t0 = time.perf_counter()
from newtonform.sweep.run import SweepSpec, run_sweep, load_results
spec = SweepSpec(methods=["newton-pairwise"], formations=["paper-triangle"], step_rule="adaptive",
                 trials={trials}, n_steps={steps}, chunk_size={chunk})
with tempfile.TemporaryDirectory() as d:
    run_sweep(spec, d, workers=2, progress=False)
    rows = len(load_results(d))
print(json.dumps({{"wall": time.perf_counter() - t0, "rows": rows}}))
"""

BATCH_SNIPPET = """
import json, time
t0 = time.perf_counter()
import newtonform as nf
f = nf.get_formation("paper-triangle")
x0 = nf.random_initial_positions(f, n_trials={trials}, rng=0)
t1 = time.perf_counter()
b = nf.simulate_batch(f, x0, n_steps={steps}, step_rule="adaptive", record_every=None, tail=100)
t2 = time.perf_counter()
print(json.dumps({{"wall": t2 - t0, "simulate": t2 - t1, "converged": float(b.converged.mean())}}))
"""


def sweep(args) -> None:
    trials, steps = args.sweep_trials, args.sweep_steps
    pairs = trials * steps * 30
    print(
        f"\n== full sweep: {trials} paper-triangle trials x {steps} steps, adaptive, "
        f"compile included (fresh disk cache) =="
    )
    try:
        import newtonform.sweep.run as sw

        has_sweep = hasattr(sw, "run_sweep")
    except ImportError:
        has_sweep = False
    runs = []
    if has_sweep:
        runs.append(
            ("run_sweep, 2 workers", SWEEP_SNIPPET.format(trials=trials, steps=steps, chunk=args.sweep_chunk))
        )
    else:
        print("  newtonform.sweep.run_sweep not found: simulate_batch only")
    runs.append(("simulate_batch, 1 process", BATCH_SNIPPET.format(trials=trials, steps=steps)))
    for label, code in runs:
        with tempfile.TemporaryDirectory(prefix="nf-numba-cache-") as cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            t0 = time.perf_counter()
            out = subprocess.run(
                [sys.executable, "-c", textwrap.dedent(code)],
                env=env,
                check=True,
                capture_output=True,
                text=True,
            )
            wall = time.perf_counter() - t0
        r = json.loads(out.stdout.strip().splitlines()[-1])
        extra = ", ".join(f"{k} {v:.3g}" for k, v in r.items() if k != "wall")
        print(
            f"  {label:28s} process wall {wall:6.2f} s ({pairs / wall:9.3e} pair updates/s overall; {extra})",
            flush=True,
        )


def one_step(n: int) -> None:
    """One newton-pairwise step of ``n`` robots, distances from the template; peak memory."""
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    f = nf.Formation.from_points(rng.uniform(0.0, 3.0 * np.sqrt(n), (n, 2)), distance_storage="template")
    x = rng.uniform(0.0, 3.0 * np.sqrt(n), (1, n, 2))
    t1 = time.perf_counter()
    out = nf.make_law("newton-pairwise", f).step(x, np.full((1, n), 0.01))
    t2 = time.perf_counter()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"N={n}: formation {t1 - t0:.2f} s, one step {t2 - t1:.2f} s "
        f"({n * (n - 1) / (t2 - t1):.3e} pair updates/s incl. compile/load), "
        f"moves finite: {bool(np.isfinite(out.displacement).all())}, peak RSS {rss:.0f} MB"
    )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", default=",".join(CASES), help=f"comma-separated subset of {','.join(CASES)}")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--min-time", type=float, default=0.3)
    p.add_argument(
        "--literal-rows",
        type=int,
        default=20,
        help="rows sampled for the literal loop at N=1000 (a tenth above)",
    )
    p.add_argument("--laws-n", type=int, default=1000)
    p.add_argument("--template-n", type=int, default=10_000)
    p.add_argument("--sweep-trials", type=int, default=10_000)
    p.add_argument("--sweep-steps", type=int, default=2000)
    p.add_argument("--sweep-chunk", type=int, default=1000, help="trials per sweep task")
    p.add_argument("--no-sweep", action="store_true")
    p.add_argument("--no-compile", action="store_true")
    p.add_argument("--no-numpy", action="store_true")
    p.add_argument("--no-literal", action="store_true")
    p.add_argument(
        "--quick", action="store_true", help="cases 6,100,1000,batch; laws and template at 1000; no sweep"
    )
    p.add_argument(
        "--one-step", type=int, metavar="N", help="only run one step of N robots and print the peak memory"
    )
    args = p.parse_args(argv)
    if args.one_step:
        one_step(args.one_step)
        return 0
    if args.quick:
        args.cases, args.no_sweep = "6,100,1000,batch", True
        args.template_n, args.repeat, args.min_time = 1000, 2, 0.2
    args.cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    bad = [c for c in args.cases if c not in CASES]
    if bad:
        p.error(f"unknown case(s) {', '.join(bad)}; choose from {', '.join(CASES)}")
    machine()
    if not args.no_compile:
        compile_times()
    kernels.warmup()
    pair_rates(args)
    other_laws(args)
    template_option(args)
    ceiling(args)
    if not args.no_sweep:
        sweep(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
