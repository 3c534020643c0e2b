"""Do this tree's compiled engines give the same bits as git revision REV?

Runs one set of ``simulate_batch`` cases with this working tree and with the package of
revision ``REV`` (extracted with ``git archive``, its own numba cache), each in a fresh
process, and prints per case whether every recorded array (positions, step sizes, max
error, min distance, path length, degenerate counts, failures, headings and
velocities) is bit-identical, or the largest difference.

The cases: every compiled law (each weighting of ``newton-pairwise``) on the paper
triangle (6 robots, trials in the SIMD lanes), on 13 robots (lanes, with SIMD remainders)
and on 40 robots (robots in the lanes); every sensing condition alone and all together;
the unicycle and the double integrator; 3-D; and every column of the results rows of
two sweep cells (``run_trials``: the metrics, the physical limit, the failure classes).

Usage::

    python benchmarks/same_bits.py HEAD          # uncommitted changes against the last commit
    python benchmarks/same_bits.py 7ac342f
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np

from _timing import run_at_revision

#: Runs the cases with the package on the path and saves every array to ``argv[1]`` (.npz).
CASES_SCRIPT = textwrap.dedent("""
    import sys, warnings
    import numpy as np
    import newtonform as nf
    warnings.simplefilter("ignore")
    rng = np.random.default_rng(3)
    tri = nf.get_formation("paper-triangle")
    f13 = nf.Formation.from_points(rng.uniform(0.0, 6.0, (13, 2)), name="random-13")
    f40 = nf.Formation.from_points(rng.uniform(0.0, 12.0, (40, 2)), name="random-40")
    f3d = nf.Formation.from_points(rng.uniform(0.0, 4.0, (7, 3)), name="random-3d")
    laws = [("newton-pairwise", {"weighting": w}) for w in ("error", "inverse", "sum")]
    laws += [(m, {}) for m in ("gradient-squared", "gradient-distance", "consensus", "newton-robust")]
    conditions = [
        {"noise_std": 0.05}, {"range_noise_std": 0.05}, {"delay_steps": 7}, {"loss_prob": 0.5},
        {"update_prob": 0.5}, {"sensing_radius": 4.0},
        {"noise_std": 0.05, "delay_steps": 7, "loss_prob": 0.5, "update_prob": 0.5, "sensing_radius": 4.0},
    ]
    cases = []
    for f, n_trials, n_steps in ((tri, 37, 120), (f13, 21, 60), (f40, 3, 30)):
        for m, kw in laws:
            cases.append((f"{f.name} {m} {kw}", f, n_trials, n_steps, dict(method=m, **kw)))
        for kw in conditions:
            cases.append((f"{f.name} {kw}", f, n_trials, n_steps, kw))
    cases.append(("paper-triangle unicycle", tri, 37, 120, {"vehicle": "unicycle"}))
    cases.append(("paper-triangle double integrator", tri, 37, 120, {"vehicle": "double-integrator"}))
    cases.append(("3-D all conditions", f3d, 9, 60, conditions[-1]))
    out = {}
    for label, f, n_trials, n_steps, kw in cases:
        x0 = nf.random_initial_positions(f, n_trials=n_trials, rng=11)
        b = nf.simulate_batch(f, x0, n_steps=n_steps, record_every=3, seed=5, check_rigidity=False, **kw)
        for name in ("positions", "step_sizes", "max_error", "min_distance", "path_length",
                     "n_degenerate", "failed", "headings", "velocities"):
            v = getattr(b, name, None)
            if v is not None:
                out[label + " | " + name] = np.asarray(v)
    # the results rows of a sweep (every metric column; windows large enough to run compiled)
    from newtonform.sweep import SweepSpec, run_trials
    spec = SweepSpec(methods=["newton-pairwise", "gradient-distance"], formations=["paper-triangle"],
                     grid={"step_rule": ["adaptive"], "noise_std": [0.0, 0.05]}, trials=300, n_steps=400,
                     chunk_size=300)
    for i in range(len(spec.cells())):
        df = run_trials(spec, i, range(300))
        for col in df.columns:
            v = df[col].to_numpy()
            v = np.stack(v) if col == "final_positions" else v.astype(str) if v.dtype == object else v
            out[f"sweep rows of cell {i} | {col}"] = np.asarray(v)
    np.savez(sys.argv[1], **out)
""")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rev", help="the git revision to compare with")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        here, there = Path(tmp) / "here.npz", Path(tmp) / "there.npz"
        run_at_revision(None, CASES_SCRIPT, str(here))
        run_at_revision(args.rev, CASES_SCRIPT, str(there))
        a, b = np.load(here), np.load(there)
        cases: dict[str, list[str]] = {}
        for key in sorted(set(a.files) | set(b.files)):
            label, name = key.split(" | ")
            if key not in a.files or key not in b.files:
                cases.setdefault(label, []).append(f"{name} only in one")
            elif a[key].dtype.kind not in "biufc":  # text (the status and class columns)
                if not np.array_equal(a[key], b[key]):
                    cases.setdefault(label, []).append(f"{name} differs")
                else:
                    cases.setdefault(label, [])
            elif not np.array_equal(a[key], b[key], equal_nan=True):
                diff = np.nanmax(np.abs(a[key].astype(float) - b[key].astype(float)))
                cases.setdefault(label, []).append(f"{name} differs by {diff:.3g}")
            else:
                cases.setdefault(label, [])
    n_same = sum(not v for v in cases.values())
    for label, notes in cases.items():
        status = "same bits" if not notes else "DIFFERENT: " + "; ".join(notes)
        print(f"  {label}: {status}")
    print(f"\n{n_same} of {len(cases)} cases bit-identical to {args.rev}")
    return 0 if n_same == len(cases) else 1


if __name__ == "__main__":
    sys.exit(main())
