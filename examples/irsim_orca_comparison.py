"""The paper's triangle in IR-SIM: newtonform's Newton law against IR-SIM's own ORCA.

Both drive the same six omnidirectional IR-SIM robots (discs of radius 0.2 m, step
time 0.1 s, top speed 0.1 m/s) from the same random starts (uniform in [0, 10]^2,
discs not overlapping):

- **newtonform**: the paper's method (``newton-pairwise``, error weighting, eq 19), the
  adaptive step, ``lambda = 0.01`` m per step (0.1 m/s); each robot knows only the
  desired distances and the others' positions;
- **ORCA**: IR-SIM's ``orca`` group behaviour (pyrvo, IR-SIM's defaults) heading at
  0.1 m/s for goals: the triangle placed by the best rigid fit (orthogonal Procrustes,
  robot ``i`` to vertex ``i``) onto the starts. ORCA needs these absolute goals; the
  formation law does not.

IR-SIM's ORCA stops a robot within 0.1 m of its goal (``get_desired_omni_vel``'s fixed
threshold), so its max pair error ends near 0.2 m at best. The comparison therefore uses
two tolerances on the max pair error: 0.2 m, which both can reach, and the project's 0.05 m.

Per start it records: the final max pair error, success (the error stays below the
tolerance until the end), the time to formation (the first step from which it does,
times 0.1 s), the path length of all robots and the closest approach of two centres (a
contact is below 0.4 m). Runs stop at 0.05 m (newtonform) or when no robot moves (ORCA),
at most ``--steps`` steps.

Run::

    python examples/irsim_orca_comparison.py --starts 100 --steps 1400

Needs the ``irsim`` extra (``pip install 'newtonform[irsim]'``).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import newtonform as nf
from newtonform.backends.irsim import run_irsim, run_orca
from newtonform.metrics import convergence_steps, fit_template

STEP_TIME = 0.1
STEP_SIZE = 0.01
SPEED = STEP_SIZE / STEP_TIME
RADIUS = 0.2
TOLERANCES = (0.2, 0.05)


def _row(traj) -> dict:
    err = traj.max_error
    out = {"final_error": float(err[-1]), "path_length": float(traj.path_length.sum())}
    out["min_distance"] = float(traj.min_distance)
    for tol in TOLERANCES:
        k = int(convergence_steps(err, tol))
        out[f"time_{tol:g}"] = np.nan if k < 0 else k * STEP_TIME
    return out


def compare(n_starts: int = 100, n_steps: int = 1400, *, seed: int = 0) -> dict[str, list[dict]]:
    """Both methods from the same ``n_starts`` random starts: ``{"newtonform": rows, "orca": rows}``.

    Each row: ``final_error``, ``time_0.2`` and ``time_0.05`` (seconds, NaN if never),
    ``path_length`` (all robots, m) and ``min_distance`` (m).
    """
    f = nf.get_formation("paper-triangle")
    starts = nf.random_initial_positions(f, n_trials=n_starts, rng=seed, robot_radius=RADIUS)
    rows: dict[str, list[dict]] = {"newtonform": [], "orca": []}
    for x0 in starts:
        a = run_irsim(
            f,
            initial_positions=x0,
            n_steps=n_steps,
            step_size=STEP_SIZE,
            step_rule="adaptive",
            step_time=STEP_TIME,
            robot_radius=RADIUS,
            max_speed=SPEED * 1.5,
            stop_when_converged=True,
        )
        rows["newtonform"].append(_row(a))
        goals = fit_template(x0, f.template)
        b = run_orca(
            f,
            x0,
            goals,
            n_steps=n_steps,
            step_time=STEP_TIME,
            robot_radius=RADIUS,
            max_speed=SPEED,
            tolerance=0.05,
            stop_when_converged=True,
            stop_when_still=True,
        )
        rows["orca"].append(_row(b))
    return rows


def summary(rows: list[dict]) -> dict[str, float]:
    """Success rates, median times and path lengths, closest approach and contacts of one method.

    Median times are over the successful runs; path lengths over all runs and over those
    successful at 0.2 m.
    """
    out: dict[str, float] = {"starts": len(rows)}
    for tol in TOLERANCES:
        t = np.array([r[f"time_{tol:g}"] for r in rows])
        ok = np.isfinite(t)
        out[f"success_{tol:g}"] = float(ok.mean())
        out[f"median_time_{tol:g}"] = float(np.median(t[ok])) if ok.any() else np.nan
    out["median_final_error"] = float(np.median([r["final_error"] for r in rows]))
    length = np.array([r["path_length"] for r in rows])
    out["median_path_length"] = float(np.median(length))
    ok = np.isfinite([r["time_0.2"] for r in rows])
    out["median_path_length_success_0.2"] = float(np.median(length[ok])) if ok.any() else np.nan
    d = np.array([r["min_distance"] for r in rows])
    out["min_distance"] = float(d.min())
    out["runs_with_contact"] = int((d < 2 * RADIUS).sum())
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--starts", type=int, default=100)
    p.add_argument("--steps", type=int, default=1400)  # the paper's horizon (docs/backends.md)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    rows = compare(args.starts, args.steps, seed=args.seed)
    table = {name: summary(r) for name, r in rows.items()}
    keys = list(next(iter(table.values())))
    print("| | " + " | ".join(table) + " |")
    print("|---|" + "---|" * len(table))
    for k in keys:
        print(f"| {k} | " + " | ".join(f"{t[k]:.4g}" for t in table.values()) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
