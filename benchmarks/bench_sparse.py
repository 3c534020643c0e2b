"""Speed of one step of a sparse formation (neighbour lists) against the complete graph.

For each size ``N`` (a square grid template of ``N`` robots, unit spacing, starts
within 0.1 of it) it times one compiled step (``newtonform.kernels.kernel_step``,
one trial: the law, each robot's pair statistics and the exact all-pairs minimum
distance) of the same law on

* the complete graph (the dense rows, distances from the template, and for
  ``N <= 10,000`` also from the distance matrix),
* the k-nearest-neighbour graph ``knn-K`` (``--k``, default 6) and a Henneberg
  (minimally rigid, ``2N - 3`` edges) graph, on neighbour lists,
* the same knn graph through the dense rows (``dense rows``: its adjacency as an
  ``(N, N)`` matrix), which shows where neighbour lists start to pay
  (``SPARSE_MAX_DENSITY``),

and prints the seconds per step and the ratio of the complete graph's time to
each. Laws: ``newton-pairwise`` (error weighting) and ``gradient-distance``.

Usage::

    python benchmarks/bench_sparse.py                    # N = 1000 and 10,000
    python benchmarks/bench_sparse.py --sizes 1000 --repeat 5
    python benchmarks/bench_sparse.py --density 1000     # dense rows vs lists as K grows

Timings are the best of ``--repeat`` runs of at least ``--min-time`` seconds each.
The machine may be shared: compare the ratios, which are measured in one run.
"""

from __future__ import annotations

import argparse
import math

import numba
import numpy as np

import newtonform as nf
from _timing import best_time
from newtonform.kernels import LawSpec, kernel_step
from newtonform.kernels._formation import FormationArrays, _neighbour_lists, formation_arrays
from newtonform.kernels.step import _dense_arrays

LAWS = {
    "newton-pairwise": LawSpec.newton("error"),
    "gradient-distance": LawSpec.gradient("gradient-distance", 0.1),
}


def grid_points(n: int) -> np.ndarray:
    """``n`` robots on a square-ish grid, unit spacing, row-major."""
    cols = math.ceil(math.sqrt(n))
    r, c = np.divmod(np.arange(n), cols)
    return np.column_stack([c, r]).astype(float)


def cases(n: int, k: int):
    """``(label, formation or FormationArrays)`` of the graphs timed at size ``n``."""
    pts = grid_points(n)
    base = nf.Formation.from_points(pts, name=f"grid-{n}", distance_storage="template")
    out = [("complete (template)", base)]
    if n <= 10_000:
        out.append(("complete (matrix)", nf.Formation.from_points(pts, name=f"grid-{n}")))
    knn = nf.with_graph(base, f"knn-{k}")
    out.append((f"knn-{k} ({len(knn.edge_array())} edges)", knn))
    hen = nf.with_graph(base, "henneberg", seed=0)
    out.append((f"henneberg ({len(hen.edge_array())} edges)", hen))
    if n <= 10_000:
        out.append((f"knn-{k}, dense rows", _dense_arrays(formation_arrays(knn))))
    return out


def run_sizes(sizes, k: int, repeat: int, min_time: float) -> None:
    print(f"numba threads: {numba.get_num_threads()}; one step, 1 trial; seconds per step (best of {repeat})")
    for n in sizes:
        x0 = grid_points(n)[None] + np.random.default_rng(0).normal(0.0, 0.1, (1, n, 2))
        graphs = cases(n, k)
        for law, spec in LAWS.items():
            times = {}
            for label, f in graphs:
                times[label] = best_time(
                    lambda f=f, s=spec, x=x0: kernel_step(s, x, 0.01, f), repeat=repeat, min_time=min_time
                )
            ref = times["complete (template)"]
            print(f"\nN = {n}, {law}")
            for label, t in times.items():
                print(f"  {label:<34} {t:10.3e} s   complete(template)/this = {ref / t:9.1f}x")


def run_density(n: int, repeat: int, min_time: float) -> None:
    """Dense rows against neighbour lists on the same knn graphs, as the graph fills."""
    print(f"\nN = {n}, newton-pairwise: dense rows / neighbour lists on the same graph")
    pts = grid_points(n)
    x0 = pts[None] + np.random.default_rng(0).normal(0.0, 0.1, (1, n, 2))
    base = nf.Formation.from_points(pts, distance_storage="template")
    spec = LAWS["newton-pairwise"]
    for k in (6, 25, 50, 100, 200, 400):
        if k >= n:
            break
        f = nf.with_graph(base, f"knn-{k}")
        indptr, indices, edist = _neighbour_lists(f)
        lists = FormationArrays(
            distances=None,
            template=None,
            adjacency=None,
            n_robots=n,
            dim=2,
            max_distance=float(edist.max()),
            indptr=indptr,
            indices=indices,
            edge_distances=edist,
        )
        dense = _dense_arrays(lists)
        t_dense = best_time(lambda d=dense: kernel_step(spec, x0, 0.01, d), repeat=repeat, min_time=min_time)
        t_lists = best_time(lambda s=lists: kernel_step(spec, x0, 0.01, s), repeat=repeat, min_time=min_time)
        density = len(indices) / (n * (n - 1))
        print(f"  knn-{k:<4} density {density:6.3f}: dense rows / lists = {t_dense / t_lists:6.2f}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", default="1000,10000", help="comma-separated robot counts")
    p.add_argument("--k", type=int, default=6, help="neighbours of the knn graph (default 6)")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--min-time", type=float, default=0.2)
    p.add_argument("--density", type=int, default=0, metavar="N", help="also the density crossover at N")
    args = p.parse_args(argv)
    run_sizes([int(s) for s in args.sizes.split(",") if s], args.k, args.repeat, args.min_time)
    if args.density:
        run_density(args.density, args.repeat, args.min_time)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
