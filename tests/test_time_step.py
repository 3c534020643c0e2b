"""Physical units: simulate(..., time_step=dt, speed=v) and the times and speeds of the results."""

from __future__ import annotations

import numpy as np
import pytest

import newtonform as nf

F = nf.Formation.from_points(nf.get_formation("paper-triangle").template / 6.0, name="metre-triangle")
X0 = nf.random_initial_positions(F, rng=0, box=(0.0, 1.5))
DT, V = 0.033, 0.1


def test_speed_and_time_step_give_the_run_of_their_step_size():
    a = nf.simulate(F, X0, n_steps=300, time_step=DT, speed=V, tolerance=0.02)
    b = nf.simulate(F, X0, n_steps=300, step_size=V * DT, tolerance=0.02)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert a.time_step == DT and b.time_step is None
    np.testing.assert_allclose(a.times, np.arange(301) * DT)
    assert a.convergence_step is not None
    assert a.convergence_time == pytest.approx(a.convergence_step * DT)
    # the speeds are the moves per step over dt: at most V, and V while far from the shape
    np.testing.assert_allclose(a.speeds, np.linalg.norm(np.diff(a.positions, axis=0), axis=-1) / DT)
    assert a.speeds.max() <= V * (1 + 1e-12)
    assert a.speeds[0].max() == pytest.approx(V)


def test_speeds_over_thinned_records_divide_by_the_time_between_them():
    a = nf.simulate(F, X0, n_steps=30, time_step=DT, speed=V, record_every=10)
    assert list(a.steps) == [0, 10, 20, 30]
    moved = np.linalg.norm(a.positions[1] - a.positions[0], axis=-1)
    np.testing.assert_allclose(a.speeds[0], moved / (10 * DT))


def test_the_vehicle_runs_at_the_time_step():
    from newtonform.vehicles import Unicycle

    limits = dict(initial_heading=0.0, max_wheel_speed=0.05, wheel_base=0.11)  # m/s: binds at 0.1 m/s
    a = nf.simulate(F, X0, n_steps=60, vehicle="unicycle", speed=V, time_step=DT, **limits)
    uni = Unicycle(time_step=DT, **limits)
    b = nf.simulate(F, X0, n_steps=60, step_size=V * DT, vehicle=uni)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert a.params["time_step"] == DT
    # in steps (the vehicle's default time_step 1) the same limit is 0.05 per step: never binds
    c = nf.simulate(F, X0, n_steps=60, step_size=V * DT, vehicle="unicycle", **limits)
    assert c.time_step == 1.0 and c.n_saturated == 0 and a.n_saturated > 0
    assert not np.array_equal(a.positions, c.positions)
    with pytest.raises(nf.InputError, match="differs from the vehicle object's time_step"):
        nf.simulate(F, X0, n_steps=5, vehicle=Unicycle(time_step=0.05), time_step=DT)


def test_the_time_step_is_saved(tmp_path):
    a = nf.simulate(F, X0, n_steps=5, time_step=DT, speed=V)
    a.save(tmp_path / "t.npz")
    back = nf.Trajectory.load(tmp_path / "t.npz")
    assert back.time_step == DT
    np.testing.assert_allclose(back.times, a.times)
    b = nf.simulate_batch(F, np.stack([X0, X0]), n_steps=5, time_step=DT, speed=np.full(6, V))
    assert b.time_step == DT and b.trajectory(1).time_step == DT


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(speed=V), "'speed' parameter of simulate needs time_step"),
        (dict(speed=V, time_step=DT, step_size=0.01), "not both"),
        (dict(speed=-1.0, time_step=DT), "'speed' parameter"),
        (dict(time_step=0.0), "'time_step' parameter"),
    ],
)
def test_bad_units_are_named(kwargs, match):
    with pytest.raises(nf.InputError, match=match):
        nf.simulate(F, X0, n_steps=5, **kwargs)


def test_times_need_a_time_step():
    t = nf.simulate(F, X0, n_steps=5)
    with pytest.raises(nf.InputError, match="Trajectory.times needs a time step"):
        t.times  # noqa: B018
    with pytest.raises(nf.InputError, match="Trajectory.speeds needs a time step"):
        t.speeds  # noqa: B018
