"""Reading what an animation needs from a ``newtonform simulate`` output directory.

``newtonform simulate`` writes ``trajectory.npz`` (:meth:`Trajectory.save`: positions,
steps, max error, the formation with its edges, the pipeline's parameters) next to
``trajectory.csv`` and ``summary.json``. :func:`load_run` reads ``trajectory.npz``; for
directories written before it existed (or by hand) it falls back to ``trajectory.csv``
plus ``summary.json``, whose ``formation`` must then be a built-in name.

Obstacles: a ``world.yaml`` in the directory (the schema of
:meth:`newtonform.world.World.from_file`) is read too, unless the trajectory carries its
own ``world``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..exceptions import InputError

__all__ = ["load_run", "load_world", "RUN_TRAJECTORY", "RUN_WORLD"]

#: The file of a run directory that :func:`load_run` reads first.
RUN_TRAJECTORY = "trajectory.npz"
#: Optional obstacles of a run directory.
RUN_WORLD = "world.yaml"


def load_run(run_dir):
    """The :class:`~newtonform.trajectory.Trajectory` of a ``newtonform simulate`` directory.

    Raises
    ------
    InputError
        When the directory does not exist, or holds neither ``trajectory.npz`` nor
        ``trajectory.csv`` with ``summary.json`` naming a built-in formation.
    """
    from ..trajectory import Trajectory

    d = Path(run_dir)
    if not d.exists():
        raise InputError(f"run directory {str(d)!r} does not exist")
    if not d.is_dir():
        raise InputError(f"{str(d)!r} is not a directory; give a 'newtonform simulate' output directory")
    if (d / RUN_TRAJECTORY).is_file():
        return Trajectory.load(d / RUN_TRAJECTORY)
    if (d / "trajectory.csv").is_file() and (d / "summary.json").is_file():
        return _from_csv(d)
    raise InputError(
        f"{str(d)!r} holds no trajectory ({RUN_TRAJECTORY}, or trajectory.csv with summary.json): "
        "is it a 'newtonform simulate' output directory?"
    )


def load_world(run_dir):
    """The :class:`~newtonform.world.World` of ``run_dir/world.yaml``, or None without one."""
    path = Path(run_dir) / RUN_WORLD
    if not path.is_file():
        return None
    from ..world import World

    return World.from_file(path)


def _from_csv(d: Path):
    from .._tolerances import DEFAULT_TOLERANCE
    from ..exceptions import FormationError
    from ..io import read_trajectory_csv
    from ..shapes import get_formation
    from ..trajectory import Trajectory

    try:
        summary = json.loads((d / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read {str(d / 'summary.json')!r}: {exc}") from None
    name = summary.get("formation") if isinstance(summary, dict) else None
    try:
        formation = get_formation(str(name))
    except FormationError:
        raise InputError(
            f"{str(d)!r} has no {RUN_TRAJECTORY} and its formation {name!r} is not a built-in one; "
            "rerun 'newtonform simulate', which writes trajectory.npz"
        ) from None
    steps, positions = read_trajectory_csv(d / "trajectory.csv")
    if positions.shape[1:] != (formation.n_robots, formation.dim):
        raise InputError(
            f"{str(d / 'trajectory.csv')!r} has {positions.shape[1]} robots in {positions.shape[2]}-D; "
            f"formation {name!r} has {formation.n_robots} in {formation.dim}-D"
        )
    # the largest pair error at the recorded steps (NaN at steps not recorded)
    ii, jj = np.nonzero(np.triu(formation.adjacency))
    dist = np.linalg.norm(positions[:, ii] - positions[:, jj], axis=-1)
    err = np.abs(dist - np.asarray(formation.distances)[ii, jj]).max(axis=1)
    max_error = np.full(int(steps[-1]) + 1, np.nan)
    max_error[steps] = err
    n_rec, n = positions.shape[:2]
    params = {k: summary[k] for k in ("method", "step_rule", "sensing", "safety", "vehicle") if k in summary}
    return Trajectory(
        formation=formation,
        method=str(summary.get("method", "")),
        config={},
        steps=steps,
        positions=positions,
        step_sizes=np.full((n_rec, n), np.nan),
        max_error=max_error,
        tolerance=float(summary.get("tolerance", DEFAULT_TOLERANCE)),
        params=params,
        min_distance=float(summary.get("min_distance") or np.nan),
        path_length=np.zeros(n),
        meta={"source": "trajectory.csv"},
    )
