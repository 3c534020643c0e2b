"""The paper's triangle on the Robotarium's unicycles, through the streaming API.

Six unicycle robots (the GRITSbots of the Robotarium, ``rps`` 2.1.0: time step 0.033 s,
top speed 0.2 m/s, wheel radius 0.016 m, axle 0.11 m) form the paper's triangle scaled
to the arena (side 0.9 m instead of 6). Each step, with
``FormationController(..., time_step=0.033, limits=CommandLimits.robotarium())``:

1. the robots' poses ``(x, y, theta)`` go to
   :meth:`~newtonform.stream.FormationController.commands`, which runs the law on their
   *look-ahead points* ``p + l [cos theta, sin theta]`` (``l = 0.05`` m);
2. the velocity ``u = (waypoint - point) / dt`` is mapped to unicycle commands
   ``(v, omega)`` (:func:`newtonform.vehicles.transforms.si_to_unicycle`);
3. the commands are limited as the Robotarium does: each wheel's speed clipped on its
   own to ``0.2 / 0.016`` rad/s (``wheel_limit="clip-each"``, rps's ``_threshold``),
   which bounds ``v`` by 0.2 m/s and ``omega`` by 3.64 rad/s;
4. "the real robots" integrate the unicycle model over the time step (here: an exact
   arc step, a stand-in for the robots).

A robot's look-ahead point is an exact single integrator, so, while no command
saturates, the points follow the waypoints except for the arc's curvature error
(``O((omega dt)^2 l)`` per step). The step size ``lambda = 0.005`` m per step
(0.15 m/s) keeps the commands below the limits except while robots turn hard.

Run::

    python examples/robotarium_unicycles.py

It prints the formation error of the look-ahead points and of the robots' centres
(at most ``2 l`` apart), the steps taken and how many commands saturated.
"""

from __future__ import annotations

import sys

import numpy as np

import newtonform as nf
from newtonform.robotarium.constants import (  # noqa: F401 (the tests read them here)
    BASE_LENGTH,
    MAX_LINEAR_VELOCITY,
    MAX_WHEEL_VELOCITY,
    TIME_STEP,
    WHEEL_RADIUS,
)
from newtonform.stepping import true_stats
from newtonform.stream import FormationController
from newtonform.vehicles.limits import CommandLimits
from newtonform.vehicles.transforms import look_ahead_point

#: The Robotarium's limits: each wheel clipped on its own.
LIMITS = CommandLimits.robotarium()
#: The arena, ``[x_min, y_min, width, height]``.
BOUNDARIES = (-1.6, -1.0, 3.2, 2.0)
LOOK_AHEAD = 0.05


def saturate(v: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clip each wheel speed of ``(v, omega)`` (shape ``(n_robots,)``) to the Robotarium's limit.

    Returns the limited ``v``, ``omega`` and a bool ``(n_robots,)``: which robots saturated.
    """
    return LIMITS.apply(v, omega)


def unicycle_step(poses: np.ndarray, v: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """Poses ``(n_robots, 3)`` after ``dt`` at constant ``(v, omega)``: exact arcs."""
    x, y, th = poses.T
    turn = omega * dt
    small = np.abs(turn) < 1e-9
    safe = np.where(small, 1.0, omega)
    dx = np.where(small, v * dt * np.cos(th + turn / 2), v / safe * (np.sin(th + turn) - np.sin(th)))
    dy = np.where(small, v * dt * np.sin(th + turn / 2), -v / safe * (np.cos(th + turn) - np.cos(th)))
    return np.stack([x + dx, y + dy, th + turn], axis=1)


def arena_formation() -> nf.Formation:
    """The paper's triangle scaled to side 0.9 m (its robot order kept)."""
    tri = nf.get_formation("paper-triangle")
    return nf.Formation.from_points(tri.template * (0.9 / 6.0), name="arena-triangle")


def initial_poses(n_robots: int, rng) -> np.ndarray:
    """Random poses ``(n_robots, 3)`` in the arena's middle, robots at least 0.2 m apart."""
    rng = np.random.default_rng(rng)
    x0, y0, w, h = BOUNDARIES
    while True:
        p = rng.uniform([x0 + 0.4, y0 + 0.3], [x0 + w - 0.4, y0 + h - 0.3], size=(n_robots, 2))
        d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(n_robots)
        if d.min() >= 0.2:
            return np.column_stack([p, rng.uniform(-np.pi, np.pi, n_robots)])


def run(n_steps: int = 3000, *, rng=0, step_size: float = 0.005, tolerance: float = 0.01) -> dict:
    """Drive the unicycles until the points' formation error is below ``tolerance``.

    Returns a dict: ``steps``, ``converged``, ``point_error`` and ``centre_error`` (max pair
    errors at the end), ``saturated`` (robot-steps whose commands were clipped), the final
    ``poses`` ``(n_robots, 3)`` and the controller's ``trajectory`` of the look-ahead points.
    """
    f = arena_formation()
    ctrl = FormationController(
        f, step_size=step_size, step_rule="adaptive", tolerance=tolerance, time_step=TIME_STEP, limits=LIMITS
    )
    poses = initial_poses(f.n_robots, rng)
    saturated = 0
    steps = 0
    for _ in range(n_steps):
        v, omega, clipped = ctrl.commands(poses)
        if ctrl.converged:
            break
        saturated += int(clipped.sum())
        poses = unicycle_step(poses, v, omega, TIME_STEP)
        steps += 1
    else:
        ctrl.observe(look_ahead_point(poses[:, :2], poses[:, 2], LOOK_AHEAD))
    centres = poses[None, :, :2]
    return dict(
        steps=steps,
        converged=ctrl.converged,
        point_error=ctrl.max_error,
        centre_error=float(true_stats(centres, f)[0][0]),
        saturated=saturated,
        poses=poses,
        trajectory=ctrl.trajectory(),
    )


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = run()
    print(
        f"steps {out['steps']} ({out['steps'] * TIME_STEP:.1f} s), converged {out['converged']}, "
        f"look-ahead points' max pair error {out['point_error']:.4f} m, "
        f"centres' {out['centre_error']:.4f} m (at most 2 l = {2 * LOOK_AHEAD} m more), "
        f"saturated commands {out['saturated']}"
    )
    return 0 if out["converged"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
