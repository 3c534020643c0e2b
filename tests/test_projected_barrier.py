"""The cbf filter's ``projected`` option: the bodies of look-ahead vehicles kept apart.

A unicycle's law drives its look-ahead point, ``look_ahead`` ahead of its centre. A
filter that keeps the points ``2 robot_radius + margin`` apart lets the bodies come up
to ``2 look_ahead`` closer; ``projected=True`` keeps discs of radius ``robot_radius +
look_ahead`` around the points apart, as rps's unicycle barrier does on its projected
points, so the bodies stay ``2 robot_radius`` apart. The reference is the recorded
bodies' own distances, computed here from the trajectory.
"""

import numpy as np
import pytest

import newtonform as nf
from newtonform.safety import CbfFilter

RADIUS, LOOK_AHEAD = 0.25, 0.3


def _closest_bodies(traj) -> float:
    x = traj.positions  # the bodies' centres, (n_records, n_robots, 2)
    d = np.linalg.norm(x[:, :, None] - x[:, None], axis=-1)
    iu = np.triu_indices(x.shape[1], 1)
    return float(d[:, iu[0], iu[1]].min())


def _run(seed: int, projected: bool):
    f = nf.get_formation("paper-triangle")
    x0 = nf.random_initial_positions(f, rng=seed, box=(0, 4.0), robot_radius=RADIUS)
    return nf.simulate(
        f,
        x0,
        n_steps=400,
        method="gradient-squared",
        vehicle="unicycle",
        look_ahead=LOOK_AHEAD,
        safety="cbf",
        robot_radius=RADIUS,
        projected=projected,
        seed=seed,
    )


@pytest.mark.parametrize("seed", [3, 10])
def test_projected_rows_keep_the_bodies_apart_where_point_rows_do_not(seed):
    assert _closest_bodies(_run(seed, projected=False)) < 2 * RADIUS  # the points apart, the bodies not
    assert _closest_bodies(_run(seed, projected=True)) >= 2 * RADIUS * (1 - 1e-9)


def test_projected_is_the_filter_of_discs_grown_by_the_look_ahead():
    rng = np.random.default_rng(4)
    x = rng.uniform(0, 3, (5, 6, 2))
    moves = rng.normal(0, 0.01, (5, 6, 2))
    lam = np.full((5, 6), 0.01)
    grown = CbfFilter(robot_radius=RADIUS + LOOK_AHEAD)
    proj = CbfFilter(robot_radius=RADIUS, projected=True)
    a, sa = grown.filter_status(x, moves, lam)
    b, sb = proj.filter_status(x, moves, lam, look_ahead=LOOK_AHEAD)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(sa, sb)
    plain = CbfFilter(robot_radius=RADIUS, projected=False)
    c, _ = plain.filter_status(x, moves, lam, look_ahead=LOOK_AHEAD)
    assert not np.array_equal(a, c)  # the look-ahead counts only with projected
