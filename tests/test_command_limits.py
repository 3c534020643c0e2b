"""Wheel and speed limits: rps's per-wheel clipping and newtonform's direction-keeping
scaling, and FormationController.commands for unicycle robots.

``clip-each`` is compared with the Robotarium simulator's own thresholding
(``ARobotarium._threshold`` of the vendored ``rps`` 2.1.0, skipped when absent).
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

import newtonform as nf
from _rps import RPS  # noqa: E402
from newtonform.stream import FormationController
from newtonform.vehicles.limits import CommandLimits, unicycle_commands
from newtonform.vehicles.transforms import look_ahead_point, si_to_unicycle
from newtonform.vehicles.unicycle import limit_commands

needs_rps = pytest.mark.skipif(
    not (RPS / "rps" / "robotarium_abc.py").is_file(),
    reason=f"the Robotarium simulator rps is not vendored at {RPS}",
)


def _robotarium():
    sys.path.insert(0, str(RPS))
    try:
        from rps.robotarium import Robotarium
    finally:
        sys.path.remove(str(RPS))
    return Robotarium(
        number_of_robots=1,
        show_figure=False,
        sim_in_real_time=False,
        skip_initialization=True,
        initial_conditions=np.zeros((3, 1)),
    )


@needs_rps
def test_clip_each_is_rps_thresholding_on_random_commands():
    r = _robotarium()
    rng = np.random.default_rng(7)
    v, w = rng.uniform(-0.6, 0.6, 5000), rng.uniform(-15, 15, 5000)
    want = r._threshold(np.vstack([v, w]))
    v2, w2, sat = CommandLimits.robotarium().apply(v, w)
    np.testing.assert_allclose(v2, want[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(w2, want[1], rtol=0, atol=1e-12)
    wheels = r._uni_to_diff(np.vstack([v, w]))
    np.testing.assert_array_equal(sat, np.any(np.abs(wheels) > r.MAX_WHEEL_VELOCITY, axis=0))
    assert 0 < sat.sum() < sat.size
    # scale-both meets the same wheel limit but is a different rule
    v3, w3, sat3 = CommandLimits.robotarium(wheel_limit="scale-both").apply(v, w)
    assert np.abs(r._uni_to_diff(np.vstack([v3, w3]))).max() <= r.MAX_WHEEL_VELOCITY * (1 + 1e-12)
    np.testing.assert_array_equal(sat3, sat)
    assert np.abs(v3 - want[0]).max() > 0.01
    assert CommandLimits.robotarium().wheel_base == r.BASE_LENGTH


def test_scale_both_keeps_the_direction_and_clip_each_does_not():
    rng = np.random.default_rng(1)
    v, w = rng.normal(size=400) * 0.3, rng.normal(size=400) * 4.0
    kw = dict(max_speed=math.inf, max_turn_rate=math.inf, wheel_base=0.11, max_wheel_speed=0.2)
    vs, ws, sat = limit_commands(v, w, wheel_limit="scale-both", **kw)
    vc, wc, satc = limit_commands(v, w, wheel_limit="clip-each", **kw)
    np.testing.assert_array_equal(sat, satc)
    np.testing.assert_allclose(vs * w, ws * v, atol=1e-15)  # the ratio v / omega is kept
    assert np.abs(vc * w - wc * v)[satc].max() > 1e-3  # clipping one wheel changes it
    for a, b in ((vs, ws), (vc, wc)):
        assert np.maximum(np.abs(a + 0.055 * b), np.abs(a - 0.055 * b)).max() <= 0.2 + 1e-15
        np.testing.assert_array_equal(a[~sat], v[~sat])


def test_clip_each_also_clips_speed_and_turn_rate_limits():
    v, w = np.array([0.5, -0.5, 0.01, 0.0]), np.array([0.0, 0.0, 9.0, -9.0])
    vc, wc, sat = limit_commands(
        v, w, max_speed=0.1, max_turn_rate=2.0, wheel_base=0.11, max_wheel_speed=1.0, wheel_limit="clip-each"
    )
    np.testing.assert_allclose(vc, [0.1, -0.1, 0.01, 0.0])
    np.testing.assert_allclose(wc, [0.0, 0.0, 2.0, -2.0])
    assert sat.all()


def test_an_unknown_wheel_limit_is_named():
    with pytest.raises(nf.InputError, match="'wheel_limit' parameter of limit_commands"):
        limit_commands(
            0.1, 0.1, max_speed=1, max_turn_rate=1, wheel_base=0.1, max_wheel_speed=1, wheel_limit="clip"
        )
    with pytest.raises(nf.InputError, match="'wheel_limit' parameter of CommandLimits"):
        CommandLimits(wheel_limit="scale")
    with pytest.raises(nf.InputError, match="'max_wheel_speed' parameter of CommandLimits"):
        CommandLimits(max_wheel_speed=-1.0)


def test_formation_controller_commands_are_the_law_on_the_look_ahead_points():
    f = nf.Formation.from_points(nf.get_formation("paper-triangle").template / 6.0, name="small")
    rng = np.random.default_rng(4)
    poses = np.column_stack([rng.uniform(-1, 1, (6, 2)), rng.uniform(-np.pi, np.pi, 6)])
    limits = CommandLimits.robotarium()
    ctrl = FormationController(f, step_size=0.005, time_step=0.033, limits=limits)
    ref = FormationController(f, step_size=0.005)
    v, w, sat = ctrl.commands(poses)
    points = look_ahead_point(poses[:, :2], poses[:, 2], 0.05)
    waypoints = ref.step(points)
    v0, w0 = si_to_unicycle((waypoints - points) / 0.033, poses[:, 2], 0.05)
    assert np.abs(v0).max() > 0
    np.testing.assert_array_equal((v, w, sat), limits.apply(v0, w0))
    np.testing.assert_array_equal((v, w, sat), unicycle_commands(poses, waypoints, 0.033, limits))
    assert ctrl.k == 1 and ctrl.time_step == 0.033
    # no limits: the commands move each point exactly by the law's move in one time step
    free = FormationController(f, step_size=0.005, time_step=0.033)
    v1, w1, sat1 = free.commands(poses)
    np.testing.assert_allclose((v1, w1), (v0, w0))
    assert not sat1.any()


def test_formation_controller_commands_needs_a_time_step_and_poses():
    f = nf.get_formation("paper-triangle")
    with pytest.raises(nf.InputError, match="needs time_step"):
        FormationController(f).commands(np.zeros((6, 3)))
    with pytest.raises(nf.InputError, match="poses"):
        FormationController(f, time_step=0.1).commands(np.zeros((6, 2)))
    with pytest.raises(nf.InputError, match="'time_step' parameter of FormationController"):
        FormationController(f, time_step=0.0)
    with pytest.raises(nf.InputError, match="limits must be a CommandLimits"):
        FormationController(f, limits={"max_speed": 1.0})
