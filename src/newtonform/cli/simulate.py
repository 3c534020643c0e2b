"""``newtonform simulate``: one run, written as CSV, JSON and figures."""

from __future__ import annotations

import numpy as np

from .. import __version__
from .._tolerances import DEFAULT_TOLERANCE
from ..io import read_positions_csv, write_json, write_trajectory_csv
from ..laws import LAWS, WEIGHTINGS
from ..simulation import random_initial_positions, simulate
from ._common import formation_arg, nonneg_int, positive_float, prepare_output_dir


def add_parser(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate one formation run",
        description="Simulate one run and write trajectory.csv, summary.json and figures to DIR.",
    )
    p.add_argument(
        "--formation",
        required=True,
        metavar="NAME_OR_FILE",
        help="a built-in name (see 'newtonform formations') or a YAML formation file",
    )
    p.add_argument(
        "--method",
        default="newton-pairwise",
        choices=sorted(LAWS),
        help="formation law (default: newton-pairwise)",
    )
    p.add_argument(
        "--weighting",
        default=None,
        choices=list(WEIGHTINGS),
        help="newton-pairwise weighting: error (eq. 19, default), inverse (eq. 17), sum (eq. 12)",
    )
    p.add_argument(
        "--step-size",
        type=positive_float,
        default=0.01,
        metavar="LAMBDA",
        help="step size lambda (default: 0.01)",
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--adaptive-step",
        dest="adaptive",
        action="store_true",
        help="halve lambda_i once robot i is within 2 lambda_i of all its targets",
    )
    g.add_argument("--fixed-step", dest="adaptive", action="store_false", help="keep lambda fixed (default)")
    p.set_defaults(adaptive=False)
    p.add_argument(
        "--steps", type=nonneg_int, default=1400, metavar="N", help="number of steps (default: 1400)"
    )
    p.add_argument(
        "--tolerance",
        type=positive_float,
        default=DEFAULT_TOLERANCE,
        help=f"convergence tolerance on the max pair error (default: {DEFAULT_TOLERANCE})",
    )
    s = p.add_mutually_exclusive_group()
    s.add_argument(
        "--init",
        metavar="FILE.csv",
        help="initial positions: header x1,x2[,x3...], one row per robot in index order",
    )
    s.add_argument(
        "--seed",
        type=nonneg_int,
        default=None,
        metavar="S",
        help="random start uniform in the box from numpy.random.default_rng(S) (default: 0)",
    )
    p.add_argument(
        "--box",
        type=positive_float,
        default=10.0,
        metavar="L",
        help="random starts are uniform in [0, L]^dim (default: 10)",
    )
    p.add_argument("--output-dir", required=True, metavar="DIR")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.set_defaults(run=run)


def run(args) -> int:
    formation = formation_arg(args.formation)
    if args.weighting is not None and args.method != "newton-pairwise":
        from ..exceptions import InputError

        raise InputError(f"--weighting applies to newton-pairwise only, not {args.method}")
    if args.init:
        x0 = read_positions_csv(args.init, n_robots=formation.n_robots, dim=formation.dim)
        seed = None
    else:
        seed = 0 if args.seed is None else args.seed
        x0 = random_initial_positions(formation, rng=seed, box=(0.0, args.box))
    out = prepare_output_dir(args.output_dir)
    traj = simulate(
        formation,
        x0,
        n_steps=args.steps,
        step_size=args.step_size,
        adaptive=args.adaptive,
        method=args.method,
        weighting=args.weighting,
        tolerance=args.tolerance,
        progress=True,
    )
    write_trajectory_csv(traj.steps, traj.positions, out / "trajectory.csv")
    weighting = traj.config.get("weighting")
    summary = {
        "formation": formation.name,
        "n_robots": formation.n_robots,
        "dim": formation.dim,
        "method": traj.method,
        "weighting": weighting,
        "step_size": args.step_size,
        "adaptive": args.adaptive,
        "n_steps": args.steps,
        "seed": seed,
        "init": args.init,
        "tolerance": args.tolerance,
        "status": traj.status,
        "converged": traj.converged,
        "convergence_step": traj.convergence_step,
        "final_max_error": traj.final_max_error,
        "final_mean_error": traj.final_mean_error,
        "min_distance": traj.min_distance,
        "path_length_mean": float(np.mean(traj.path_length)),
        "n_degenerate": traj.n_degenerate,
        "version": __version__,
    }
    write_json(summary, out / "summary.json")
    if not args.no_figures:
        _figures(traj, out)
    print(f"{traj.message}")
    print(f"wrote {out}")
    return 0


def _figures(traj, out) -> None:
    from ..plotting.trajectory import save_run_figures

    save_run_figures(traj, out)
