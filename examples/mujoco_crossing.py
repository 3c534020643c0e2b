"""The paper's triangle crossing the obstacle field as MuJoCo robots, with the cbf safety filter.

The scenario of ``triangle_crossing.py`` (side 6, path ``obstacle-field/path.yaml`` at
``formation_speed = 0.005`` per step, the obstacles of ``obstacle-field/world.yaml``,
radius 0.4) run through :func:`newtonform.backends.mujoco.run_mujoco`: rigid bodies with
contacts on, holonomic or unicycles (look-ahead 0.4). The filter keeps the robots' discs
apart (for unicycles the disc of radius ``0.4 + 0.4`` around each look-ahead point, which
holds the body), so MuJoCo should report no contact. Needs the ``mujoco`` extra.

Run::

    python examples/mujoco_crossing.py [--base unicycle] [--steps 6500] [--gif OUT.gif]

It prints MuJoCo's contact counts, the deepest contact, the safety filter's activity, the
clearances and where the formation ended; ``--gif`` writes offscreen MuJoCo frames (every
obstacle over the floor, with a step counter) where EGL or OSMesa works.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import newtonform as nf

HERE = Path(__file__).resolve().parent / "obstacle-field"


def run(n_steps: int = 6500, *, base: str = "holonomic"):
    """Drive the crossing; returns the :class:`newtonform.backends.mujoco.MujocoTrajectory`."""
    from newtonform.backends.mujoco import run_mujoco

    f = nf.get_formation("paper-triangle")
    x0 = f.template - f.template.mean(axis=0) + np.array([2.0, 5.0])
    return run_mujoco(
        f,
        x0,
        n_steps=n_steps,
        base=base,
        look_ahead=0.4,
        robot_radius=0.4,
        safety="cbf",
        world=str(HERE / "world.yaml"),
        path=str(HERE / "path.yaml"),
        formation_speed=0.005,
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", choices=("holonomic", "unicycle"), default="holonomic")
    ap.add_argument("--steps", type=int, default=6500)
    ap.add_argument("--gif", help="write offscreen MuJoCo frames to this GIF")
    args = ap.parse_args(argv)
    traj = run(args.steps, base=args.base)
    print(f"robot-robot contacts: {traj.n_robot_contacts}, with obstacles: {traj.n_obstacle_contacts}")
    print(f"deepest contact: {traj.max_penetration:.3g}")
    print(
        f"safety filter: changed the move at {traj.n_filter_active} steps, stopped at {traj.n_filter_stops}"
    )
    print(f"min clearance: {traj.min_clearance:.3g}, from obstacles: {traj.min_obstacle_clearance:.3g}")
    print(f"final centre of the formation: {traj.final_positions.mean(axis=0).round(2).tolist()}")
    print(f"final max pair error of the driven points: {traj.driven().final_max_error:.3g}")
    if args.gif:
        from newtonform.animation import save_images
        from newtonform.backends.mujoco_render import offscreen_available, render_frames

        ok, why = offscreen_available()
        if not ok:
            print(why)
            return 1
        print(save_images(render_frames(traj, max_frames=150), args.gif, fps=15))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
