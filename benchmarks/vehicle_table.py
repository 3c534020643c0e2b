"""The vehicle table of docs/vehicles.md from the results of a sweep over vehicles.

One Markdown row per formation, vehicle, step rule and vehicle limit that varies: trials,
success rate (the recorded errors: look-ahead points for unicycles, bodies for double
integrators), median convergence step of the successful trials, the fraction whose bodies
(unicycle centres) end within the tolerance, the median final body error of the
successful trials, the mean number of saturated commands and the median largest
waypoint lag.

Usage::

    python benchmarks/vehicle_table.py RESULTS_DIR [RESULTS_DIR ...]
"""

from __future__ import annotations

import sys

import pandas as pd

from newtonform.sweep.run import load_results

KEYS = ("formation", "vehicle", "step_rule", "max_speed", "max_wheel_speed", "max_accel")


def table(df: pd.DataFrame) -> pd.DataFrame:
    """The rows of the table, one per group of :data:`KEYS` (those that vary, and formation, vehicle)."""
    keys = [c for c in KEYS if c in ("formation", "vehicle") or df[c].dropna().nunique() > 1]
    tol = float(df["tolerance"].iloc[0])
    rows = []
    for k, g in df.groupby(keys, dropna=False, observed=True):
        conv = g[g["converged"]]
        rows.append(
            dict(zip(keys, k if isinstance(k, tuple) else (k,), strict=True))
            | {
                "trials": len(g),
                "success": round(float(g["converged"].mean()), 3),
                "median steps": None if conv.empty else int(conv["convergence_step"].median()),
                "bodies within tol at end": round(float((g["final_body_max_error"] < tol).mean()), 3),
                "median final body error (successful)": None
                if conv.empty
                else float(f"{conv['final_body_max_error'].median():.3g}"),
                "mean saturated": float(f"{g['n_saturated'].mean():.4g}"),
                "median max lag": float(f"{g['max_waypoint_lag'].median():.3g}"),
            }
        )
    return pd.DataFrame(rows)


def markdown(out: pd.DataFrame) -> str:
    """``out`` as a Markdown table."""
    cols = list(out.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(str(v) for v in r) + " |" for r in out.itertuples(index=False)]
    return "\n".join(lines)


def main(argv=None) -> int:
    dirs = sys.argv[1:] if argv is None else argv
    df = pd.concat([load_results(d) for d in dirs], ignore_index=True)
    print(markdown(table(df)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
