"""The text of an exported experiment's main script (filled in by ``export.py``).

The script imports only the Python standard library, NumPy, the Robotarium's ``rps``
and the exported ``formation_law.py`` beside it. Fields in braces are filled with
``str.format``; literal braces are doubled.
"""

from __future__ import annotations

__all__ = ["MAIN_TEMPLATE", "BARRIERS_CODE", "MAPPINGS_CODE"]

#: How each barrier choice is built (``barrier`` of the experiment) and applied.
BARRIERS_CODE = {
    "si-with-boundary": (
        "create_si_barrier_certificate_with_boundary",
        "barrier = create_si_barrier_certificate_with_boundary(\n"
        "    safety_radius=SAFETY_RADIUS,\n"
        "    barrier_gain=BARRIER_GAIN,\n"
        "    magnitude_limit=MAGNITUDE_LIMIT,\n"
        "    boundary_points=BOUNDARY_POINTS,\n"
        ")",
    ),
    "si": (
        "create_si_barrier_certificate",
        "barrier = create_si_barrier_certificate(\n"
        "    safety_radius=SAFETY_RADIUS, barrier_gain=BARRIER_GAIN, magnitude_limit=MAGNITUDE_LIMIT\n"
        ")",
    ),
    "uni-with-boundary": (
        "create_uni_barrier_certificate_with_boundary",
        "barrier = create_uni_barrier_certificate_with_boundary()",
    ),
    "none": (None, "barrier = None"),
}

#: How each mapping choice is built: ``to_unicycle(dxi, poses)`` and ``law_points(poses)``.
MAPPINGS_CODE = {
    "projection": (
        "create_si_to_uni_mapping",
        "to_unicycle, law_points = create_si_to_uni_mapping(projection_distance=PROJECTION_DISTANCE)",
    ),
    "dynamics": (
        "create_si_to_uni_dynamics",
        "to_unicycle = create_si_to_uni_dynamics(linear_velocity_gain=1, angular_velocity_limit=np.pi / 2)\n"
        "\n"
        "\n"
        "def law_points(poses):\n"
        '    """The law moves the robots\' centres (2 x N)."""\n'
        "    return poses[:2, :]",
    ),
}

MAIN_TEMPLATE = '''"""Formation {formation_name!r} with the law {law!r} on the Robotarium.

Exported by newtonform {version} (``newtonform robotarium export``). Files: this script
and ``formation_law.py`` (the law in plain NumPy). Upload both to the Robotarium; run it
locally with the Robotarium's Python simulator (``rps``) on the path::

    python main.py              # with the figure, in real time
    python main.py --headless   # no figure, as fast as it computes

Each iteration: the poses are measured, the law's points (barrier {barrier!r},
mapping {mapping!r}) take one step of the law (a move of at most SPEED * TIME_STEP
metres), the move becomes a velocity (move / TIME_STEP), the barrier certificate
makes it safe, the mapping turns it into unicycle commands, and each wheel is clipped
to the Robotarium's limit (as the Robotarium does). The experiment ends once the
formation error of the law's points stays below TOLERANCE for HOLD_ITERATIONS
iterations, or after MAX_ITERATIONS.
"""

import argparse
import random

import numpy as np

import rps.robotarium as robotarium
{imports}

from formation_law import clip_each_wheel, max_pair_error, {law_function}

# ---------------------------------------------------------------- the experiment
N = {n_robots}
SEED = {seed}
MAX_ITERATIONS = {max_iterations}
HOLD_ITERATIONS = {hold_iterations}
#: metres: the formation counts as formed below this max pair error of the law's points.
TOLERANCE = {tolerance!r}
#: m/s: the law's top speed (a move of at most SPEED * TIME_STEP metres per iteration).
SPEED = {speed!r}
#: The law's gain ({gain_meaning}).
LAW_GAIN = {gain!r}
#: metres: the formation, scaled by {scale!r} from newtonform's {formation_name!r}.
TEMPLATE = np.array({template})
DISTANCES = np.array({distances})
ADJACENCY = np.array({adjacency}, dtype=bool)
#: Initial poses [x; y; theta] (3 x N), drawn by newtonform with seed SEED.
INITIAL_CONDITIONS = np.array({initial_conditions})

# ---------------------------------------------------------------- safety and mapping
PROJECTION_DISTANCE = {projection_distance!r}
SAFETY_RADIUS = {safety_radius!r}
BARRIER_GAIN = {barrier_gain!r}
MAGNITUDE_LIMIT = {magnitude_limit!r}
BOUNDARY_POINTS = np.array({boundary_points})
#: Wheels are clipped a hair below the limit so rounding never exceeds it.
WHEEL_MARGIN = {wheel_margin!r}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--headless", action="store_true", help="no figure, not in real time")
    parser.add_argument(
        "--skip-initialization",
        action="store_true",
        help="start at the initial poses instead of driving there (local debugging only)",
    )
    parser.add_argument("--final-poses", metavar="FILE", help="save the final poses (3 x N) as text")
    args = parser.parse_args(argv)

    random.seed(SEED)
    np.random.seed(SEED)
    r = robotarium.Robotarium(
        number_of_robots=N,
        show_figure=not args.headless,
        initial_conditions=INITIAL_CONDITIONS.copy(),
        sim_in_real_time=not args.headless,
        skip_initialization=args.skip_initialization,
    )
    step_sizes = np.full(N, SPEED * r.TIME_STEP)

    {barrier_code_indented}
    {mapping_code_indented}

    below = 0
    iterations = 0
    error = float("inf")
    x = r.get_poses()
    while iterations < MAX_ITERATIONS:
        points = law_points(x)
        error = max_pair_error(points.T, DISTANCES, ADJACENCY)
        below = below + 1 if error < TOLERANCE else 0
        if below >= HOLD_ITERATIONS:
            break
        moves = {law_function}(points.T, step_sizes, {law_array}, ADJACENCY, LAW_GAIN)
        dxi = moves.T / r.TIME_STEP
{apply_si_barrier}        dxu = to_unicycle(dxi, x)
{apply_uni_barrier}        dxu = clip_each_wheel(
            dxu,
            wheel_radius=r.WHEEL_RADIUS,
            base_length=r.BASE_LENGTH,
            max_wheel_velocity=WHEEL_MARGIN * r.MAX_WHEEL_VELOCITY,
        )
        r.set_velocities(np.arange(N), dxu)
        r.step()
        iterations += 1
        x = r.get_poses()

    print(f"iterations {{iterations}}, final max pair error {{error:.4f}} m (tolerance {{TOLERANCE}} m)")
    if args.final_poses:
        np.savetxt(args.final_poses, x)
    r.debug()


if __name__ == "__main__":
    main()
'''
