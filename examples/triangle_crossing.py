"""The paper's six-robot triangle crossing an obstacle field, with the cbf safety filter.

The formation (``paper-triangle``: side 6, smallest desired distance 3) starts in its
shape at the start of the path in ``obstacle-field/path.yaml`` and follows it at
``formation_speed = 0.005`` per step (step size 0.01) through the obstacles of
``obstacle-field/world.yaml``. The robots are discs of radius 0.4; the ``cbf`` filter
keeps them 0.8 apart and 0.4 from every obstacle while the shape law and the tracking
term (docs/safety.md, "Moving formations") move the formation along.

Run::

    python examples/triangle_crossing.py [OUTPUT_DIR]

It prints the collisions, the clearances, the filter's activity and the tracking and
shape errors, and with ``OUTPUT_DIR`` draws the run (discs, obstacles, path) there.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import newtonform as nf

HERE = Path(__file__).resolve().parent / "obstacle-field"


def run(n_steps: int = 6500, *, safety: str = "cbf", law: str = "newton-pairwise"):
    """Simulate the crossing; returns the :class:`newtonform.Trajectory`."""
    f = nf.get_formation("paper-triangle")
    start = np.array([2.0, 5.0])
    x0 = f.template - f.template.mean(axis=0) + start
    return nf.simulate(
        f,
        x0,
        n_steps=n_steps,
        step_size=0.01,
        method=law,
        safety=safety,
        robot_radius=0.4,
        world=str(HERE / "world.yaml"),
        path=str(HERE / "path.yaml"),
        formation_speed=0.005,
        record_every=10,
    )


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    traj = run()
    s = traj.summary()
    for key in (
        "status",
        "n_collisions",
        "n_obstacle_collisions",
        "min_clearance",
        "min_obstacle_clearance",
        "n_filter_active",
        "n_filter_stops",
        "tracking_error_mean",
        "tracking_error_final",
        "motion_shape_error_mean",
        "final_max_error",
    ):
        print(f"{key}: {s[key]}")
    if argv:
        from newtonform.plotting.trajectory import save_run_figures

        out = Path(argv[0])
        out.mkdir(parents=True, exist_ok=True)
        save_run_figures(traj, out, {"paths": "crossing.png", "final": "crossing_final.png"})
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
