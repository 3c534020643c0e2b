"""Run exported Robotarium experiments in the Robotarium's own simulator and tabulate them.

For each formation and law: ``export_experiment`` writes the experiment into a temporary
folder, the vendored ``rps`` 2.1.0 runs ``main.py --headless`` (with its initialization
phase, as the Robotarium runs it; newtonform and numba blocked from import), and the
table gives the experiment's iterations (after initialization), the final max pair error
of the law's points computed from the final poses, the centres' error, and rps's
``r.debug()`` verdict.

Run::

    PYTHONPATH=src python benchmarks/robotarium_experiments.py [--rps PATH] [--seeds 0 1 ...]
        [--max-iterations N] [--skip-initialization]

``--skip-initialization`` starts at the initial poses (rps's debugging option; faster),
``--seeds`` runs each formation and law from several seeds' initial poses.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from newtonform.robotarium.export import export_experiment

DEFAULT_RPS = "/work/shared/vendor/robotarium_python_simulator"


def pair_error(points: np.ndarray, template: np.ndarray) -> float:
    """Max pair error of points ``(2, N)`` against the template ``(N, 2)``."""
    want = np.sqrt(((template[:, None] - template[None]) ** 2).sum(-1))
    got = np.sqrt(((points[:, :, None] - points[:, None, :]) ** 2).sum(0))
    return float(np.abs(got - want).max())


def run_one(
    formation: str, law: str, rps: str, seed: int, max_iterations: int = 3000, skip: bool = False
) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        exp = export_experiment(formation, tmp, law=law, seed=seed, max_iterations=max_iterations)
        final = Path(tmp) / "final.txt"
        flags = ["--skip-initialization"] if skip else []
        code = (
            "import sys, runpy\n"
            "for m in ('newtonform', 'numba'):\n"
            "    sys.modules[m] = None\n"
            f"sys.argv = ['main.py', '--headless', '--final-poses', {str(final)!r}, *{flags!r}]\n"
            "runpy.run_path('main.py', run_name='__main__')\n"
        )
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        env.update(PYTHONPATH=rps, MPLBACKEND="Agg")
        r = subprocess.run([sys.executable, "-c", code], cwd=tmp, env=env, capture_output=True, text=True)
        if r.returncode:
            raise RuntimeError(r.stderr)
        poses = np.loadtxt(final)
        c = np.asarray(exp.formation.template, dtype=float)
        pts = poses[:2] + 0.05 * np.vstack([np.cos(poses[2]), np.sin(poses[2])])
        verdict = [line for line in r.stdout.splitlines() if "simulation" in line and "took" not in line]
        total = re.search(r"approximately ([0-9.]+) real seconds", r.stdout)
        return dict(
            iterations=int(re.search(r"iterations (\d+)", r.stdout).group(1)),
            point_error=pair_error(pts, c),
            centre_error=pair_error(poses[:2], c),
            total_seconds=float(total.group(1)),
            debug=verdict[0] if verdict else r.stdout.strip().splitlines()[-1],
        )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rps", default=DEFAULT_RPS, help="folder holding the rps package")
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--max-iterations", type=int, default=3000)
    p.add_argument("--skip-initialization", action="store_true")
    args = p.parse_args(argv)
    print(
        "| formation | law | seed | iterations | points' error (m) | centres' error (m) "
        "| rps's simulated time (s) | r.debug() |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for formation in ("paper-triangle", "paper-parallelogram"):
        for law in ("newton-robust", "gradient-squared"):
            for seed in args.seeds:
                o = run_one(formation, law, args.rps, seed, args.max_iterations, args.skip_initialization)
                print(
                    f"| {formation} | {law} | {seed} | {o['iterations']} | {o['point_error']:.4f} | "
                    f"{o['centre_error']:.4f} | {o['total_seconds']:.2f} | {o['debug']} |",
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
