"""Vehicle models: unicycle kinematics and limits, double-integrator tracking, compiled == NumPy."""

import json
import math

import numpy as np
import pytest

import newtonform as nf
from newtonform.cli import main
from newtonform.exceptions import InputError
from newtonform.vehicles import VEHICLES, DoubleIntegrator, SingleIntegrator, Unicycle
from newtonform.vehicles.double_integrator import hold_step, tracking_command
from newtonform.vehicles.unicycle import integrate_unicycle, limit_commands, wrap_angle

TRIANGLE = nf.get_formation("paper-triangle")


# -- unicycle kinematics ----------------------------------------------------------------------------


def rk4_unicycle(c, theta, v, w, dt, n_sub=2000):
    """Independent reference: the unicycle ODE integrated by classical RK4 in fine substeps."""

    def f(s):
        return np.array([v * math.cos(s[2]), v * math.sin(s[2]), w])

    s = np.array([c[0], c[1], theta], dtype=float)
    h = dt / n_sub
    for _ in range(n_sub):
        k1 = f(s)
        k2 = f(s + 0.5 * h * k1)
        k3 = f(s + 0.5 * h * k2)
        k4 = f(s + h * k3)
        s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s[:2], s[2]


@pytest.mark.parametrize(
    "theta, v, w, dt",
    [(0.3, 0.5, 2.0, 1.0), (-2.9, 0.2, -3.5, 0.7), (1.0, 0.3, 0.0, 1.0), (2.0, -0.4, 1e-6, 2.0)],
)
def test_unicycle_arc_matches_a_fine_integration(theta, v, w, dt):
    c0 = np.array([1.0, -2.0])
    c, th = integrate_unicycle(c0, np.array(theta), np.array(v), np.array(w), dt)
    c_ref, th_ref = rk4_unicycle(c0, theta, v, w, dt)
    np.testing.assert_allclose(c, c_ref, atol=1e-12)
    assert abs(wrap_angle(th - th_ref)) < 1e-12
    assert -math.pi <= float(th) < math.pi


def test_look_ahead_point_lands_near_its_waypoint():
    """Without limits the point follows its move to second order: (|v| + l |omega|) |omega| dt^2 / 2."""
    rng = np.random.default_rng(0)
    uni = Unicycle(look_ahead=0.05, initial_heading=0.4)
    x0 = rng.uniform(0, 10, (4, 6, 2))
    state = uni.init_state(x0, np.zeros(4, dtype=np.uint64))
    np.testing.assert_allclose(
        state.points - state.bodies, 0.05 * np.array([math.cos(0.4), math.sin(0.4)]) + 0 * x0
    )
    moves = rng.normal(size=(4, 6, 2)) * 0.01
    new = uni.move(state, moves)
    forward = np.abs(math.cos(0.4) * moves[..., 0] + math.sin(0.4) * moves[..., 1])
    turn = np.abs(-math.sin(0.4) * moves[..., 0] + math.cos(0.4) * moves[..., 1]) / 0.05
    bound = (forward + 0.05 * turn) * turn / 2 * 1.05 + 1e-15
    miss = np.linalg.norm(new.points - (state.points + moves), axis=-1)
    assert np.all(miss <= bound)
    assert np.allclose(new.max_lag, miss.max(axis=1))
    assert new.n_saturated.sum() == 0


def test_limits_scale_speed_and_turn_together():
    rng = np.random.default_rng(1)
    v = rng.normal(size=500) * 0.3
    w = rng.normal(size=500) * 4.0
    lim = dict(max_speed=0.2, max_turn_rate=3.0, wheel_base=0.1, max_wheel_speed=0.25)
    v2, w2, sat = limit_commands(v, w, **lim)
    assert np.all(np.abs(v2) <= 0.2 + 1e-15) and np.all(np.abs(w2) <= 3.0 + 1e-15)
    wheels = np.maximum(np.abs(v2 + 0.05 * w2), np.abs(v2 - 0.05 * w2))
    assert np.all(wheels <= 0.25 + 1e-15)
    np.testing.assert_allclose(v2 * w, w2 * v, atol=1e-15)  # same ratio: the point's direction is kept
    factor = np.minimum.reduce(
        [0.2 / np.abs(v), 3.0 / np.abs(w), 0.25 / np.maximum(np.abs(v + 0.05 * w), np.abs(v - 0.05 * w))]
    )
    np.testing.assert_array_equal(sat, factor < 1)
    np.testing.assert_array_equal(v2[~sat], v[~sat])
    assert 0 < sat.sum() < 500


def test_saturation_is_respected_in_a_run():
    lim = dict(max_speed=0.006, max_turn_rate=0.08, wheel_base=0.1, max_wheel_speed=0.008)
    f = TRIANGLE
    x0 = nf.random_initial_positions(f, n_trials=3, rng=4)
    b = nf.simulate_batch(f, x0, n_steps=200, vehicle="unicycle", seed=3, **lim)
    turn = np.abs(wrap_angle(np.diff(b.headings, axis=1)))
    assert turn.max() <= 0.08 + 1e-12
    chord = np.linalg.norm(np.diff(b.positions, axis=1), axis=-1)
    assert chord.max() <= 0.006 + 1e-12  # a chord is never longer than its arc |v| dt
    # each wheel's rim travel per step: v dt +- (b / 2) omega dt, at most max_wheel_speed dt
    assert b.path_length.max() <= 200 * 0.006 + 1e-9
    assert b.n_saturated.min() > 0
    assert b.params["max_wheel_speed"] == 0.008


# -- double integrator ------------------------------------------------------------------------------


def test_double_integrator_reaches_a_fixed_waypoint_critically_damped():
    wn, dt, n = 0.05, 1.0, 400
    di = DoubleIntegrator(omega_n=wn, time_step=dt)
    p0 = np.array([[[2.0, -1.0]]])
    state = di.init_state(np.zeros((1, 1, 2)), np.zeros(1, dtype=np.uint64))
    state = state.replace(bodies=p0.copy())  # body away from its waypoint (the origin), at rest
    errs = [p0[0, 0].copy()]
    for _ in range(n):
        state = di.move(state, np.zeros((1, 1, 2)))
        errs.append(state.bodies[0, 0].copy())
    errs = np.array(errs)
    # the discrete recurrence, written independently: z(k+1) = A z(k), z = (p - r, v)
    kp, kd = wn * wn, 2 * wn
    A = np.array([[1 - kp * dt * dt / 2, dt - kd * dt * dt / 2], [-kp * dt, 1 - kd * dt]])
    for k in (1, 7, 50, 400):
        z = np.linalg.matrix_power(A, k) @ np.array([1.0, 0.0])
        np.testing.assert_allclose(errs[k], z[0] * p0[0, 0], rtol=1e-10, atol=1e-13)
    # the continuous critically damped solution e(t) = e0 (1 + wn t) exp(-wn t), to O(wn dt)
    t = np.arange(n + 1) * dt
    cont = (1 + wn * t) * np.exp(-wn * t)
    np.testing.assert_allclose(errs[:, 0] / 2.0, cont, atol=0.03)
    assert np.all(errs[:, 0] > -1e-3 * 2.0)  # critically damped: (almost) no overshoot
    assert np.linalg.norm(errs[-1]) < 1e-5


def test_acceleration_is_clipped_and_counted():
    u, sat = tracking_command(
        np.zeros((3, 2)),
        np.zeros((3, 2)),
        np.array([[1.0, 0], [0, 0.01], [3, 4]]),
        np.zeros((3, 2)),
        omega_n=1.0,
        max_accel=0.5,
    )
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), [0.5, 0.01, 0.5])
    np.testing.assert_allclose(u[2], [0.3, 0.4])
    assert sat.tolist() == [True, False, True]
    p, v = hold_step(np.zeros(2), np.ones(2), np.array([2.0, 0.0]), 0.5)
    np.testing.assert_allclose(p, [0.75, 0.5])
    np.testing.assert_allclose(v, [2.0, 1.0])
    b = nf.simulate_batch(
        TRIANGLE,
        nf.random_initial_positions(TRIANGLE, n_trials=2, rng=0),
        n_steps=100,
        vehicle="double-integrator",
        max_accel=0.0005,
    )
    dv = np.linalg.norm(np.diff(b.velocities, axis=1), axis=-1)
    assert dv.max() <= 0.0005 + 1e-15 and b.n_saturated.min() > 0
    assert np.all(b.max_waypoint_lag > 0)


# -- compiled engine == NumPy reference ---------------------------------------------------------


class PyUnicycle(Unicycle):
    def kernel(self):
        return None  # runs the NumPy loop


class PyDouble(DoubleIntegrator):
    def kernel(self):
        return None


CASES = {
    "unicycle": (Unicycle, PyUnicycle, dict(max_turn_rate=0.2, max_wheel_speed=0.03)),
    "double-integrator": (DoubleIntegrator, PyDouble, dict(max_accel=0.004, omega_n=0.3)),
}


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize("n_robots, n_trials", [(6, 5), (40, 1), (40, 6)])
def test_compiled_matches_numpy(name, n_robots, n_trials):
    """Both engines (trials in the lanes for n <= 32, robots in the lanes otherwise)."""
    fast, slow, opts = CASES[name]
    rng = np.random.default_rng(n_robots)
    f = TRIANGLE if n_robots == 6 else nf.Formation.from_points(rng.uniform(0, 15, (n_robots, 2)))
    x0 = nf.random_initial_positions(f, n_trials=n_trials, rng=1)
    # asynchronous updates in the lanes engine only: each case is one more compiled specialization
    kw = dict(n_steps=12, seed=2, step_rule="adaptive", step_size=0.05, tail=3)
    if n_robots <= 32:
        kw["update_prob"] = 0.7
    a = nf.simulate_batch(f, x0, vehicle=fast(**opts), **kw)
    b = nf.simulate_batch(f, x0, vehicle=slow(**opts), **kw)
    for k in (
        "positions",
        "max_error",
        "path_length",
        "min_distance",
        "step_sizes",
        "tail_positions",
        "max_waypoint_lag",
        "headings",
        "velocities",
    ):
        x, y = getattr(a, k), getattr(b, k)
        assert (x is None) == (y is None), k
        if x is not None:
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12, err_msg=k)
    np.testing.assert_array_equal(a.n_saturated, b.n_saturated)
    assert a.n_saturated.sum() > 0


# -- closed loop, recording, options -----------------------------------------------------------


def test_unicycle_triangle_forms_the_shape():
    x0 = nf.random_initial_positions(TRIANGLE, rng=0)
    ref = nf.simulate(TRIANGLE, x0, n_steps=1400, step_rule="adaptive")
    traj = nf.simulate(TRIANGLE, x0, n_steps=1400, step_rule="adaptive", vehicle="unicycle", seed=5)
    assert ref.converged and traj.converged, traj.message
    assert traj.headings.shape == (1401, 6)
    s = traj.summary()
    # the centres sit 0.05 behind the points: their errors differ by at most 2 l
    assert s["final_body_max_error"] <= traj.final_max_error + 2 * 0.05 + 1e-12
    pts = traj.positions[-1] + 0.05 * np.stack([np.cos(traj.headings[-1]), np.sin(traj.headings[-1])], -1)
    np.testing.assert_allclose(nf.metrics.error_stats(pts, TRIANGLE)["max"], traj.final_max_error, atol=1e-12)


def test_random_headings_come_from_the_seed():
    x0 = nf.random_initial_positions(TRIANGLE, n_trials=2, rng=0)
    a = nf.simulate_batch(TRIANGLE, x0, n_steps=2, vehicle="unicycle", seed=9)
    b = nf.simulate_batch(TRIANGLE, x0, n_steps=2, vehicle="unicycle", seed=9)
    c = nf.simulate_batch(TRIANGLE, x0, n_steps=2, vehicle="unicycle", seed=10)
    np.testing.assert_array_equal(a.headings, b.headings)
    assert not np.allclose(a.headings[:, 0], c.headings[:, 0])
    assert not np.allclose(a.headings[0, 0], a.headings[1, 0])
    fixed = nf.simulate_batch(TRIANGLE, x0, n_steps=2, vehicle="unicycle", initial_heading=1.0)
    assert np.all(fixed.headings[:, 0] == 1.0)


def test_single_integrator_records_no_vehicle_state_and_zero_lag():
    traj = nf.simulate(TRIANGLE, nf.random_initial_positions(TRIANGLE, rng=0), n_steps=5)
    assert traj.headings is None and traj.velocities is None
    assert traj.n_saturated == 0 and traj.max_waypoint_lag == 0.0
    assert traj.summary()["final_body_max_error"] == pytest.approx(traj.final_max_error, abs=1e-12)


def test_trajectory_saves_headings_and_velocities(tmp_path):
    x0 = nf.random_initial_positions(TRIANGLE, rng=0)
    for veh, field in (("unicycle", "headings"), ("double-integrator", "velocities")):
        traj = nf.simulate(TRIANGLE, x0, n_steps=10, vehicle=veh, seed=1, record_every=4)
        assert getattr(traj, field).shape[0] == len(traj.steps) == 4
        back = nf.Trajectory.load(traj.save(tmp_path / veh))
        np.testing.assert_array_equal(getattr(back, field), getattr(traj, field))
        assert back.max_waypoint_lag == traj.max_waypoint_lag and back.n_saturated == traj.n_saturated


def test_unicycle_is_planar_and_double_integrator_is_not():
    f3 = nf.Formation.from_points(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]]))
    x0 = nf.random_initial_positions(f3, rng=0)
    with pytest.raises(InputError, match="unicycle.*2-D"):
        nf.simulate(f3, x0, n_steps=3, vehicle="unicycle")
    traj = nf.simulate(f3, x0, n_steps=3, vehicle="double-integrator")
    assert traj.velocities.shape == (4, 4, 3)


def test_bad_vehicle_options_name_the_option():
    with pytest.raises(InputError, match="'look_ahead' option of vehicle 'unicycle'"):
        Unicycle(look_ahead=0.0)
    with pytest.raises(InputError, match="max_accel"):
        nf.simulate(
            TRIANGLE,
            nf.random_initial_positions(TRIANGLE, rng=0),
            n_steps=1,
            vehicle="double-integrator",
            max_accel=-1,
        )
    with pytest.raises(InputError, match="takes no option 'look_ahead'"):
        DoubleIntegrator(look_ahead=0.1)
    assert sorted(VEHICLES) == ["double-integrator", "single-integrator", "unicycle"]
    assert SingleIntegrator().kernel() == 0


def test_options_reach_the_cli(tmp_path, capsys):
    out = tmp_path / "run"
    args = [
        "simulate",
        "--formation",
        "paper-triangle",
        "--steps",
        "40",
        "--vehicle",
        "unicycle",
        "--look-ahead",
        "0.1",
        "--max-turn-rate",
        "0.05",
        "--output-dir",
        str(out),
    ]
    assert main(args) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["vehicle"] == "unicycle" and s["look_ahead"] == 0.1 and s["max_turn_rate"] == 0.05
    assert s["n_saturated"] > 0 and s["omega_n"] is None
    traj = nf.Trajectory.load(out / "trajectory.npz")
    assert traj.headings.shape == (41, 6)
    capsys.readouterr()
    bad = [
        "simulate",
        "--formation",
        "paper-triangle",
        "--steps",
        "4",
        "--vehicle",
        "double-integrator",
        "--look-ahead",
        "0.1",
        "--output-dir",
        str(tmp_path / "bad"),
    ]
    assert main(bad) == 2
    err = capsys.readouterr().err.strip()
    assert "takes no option --look-ahead" in err and "\n" not in err


def test_vehicle_is_a_sweep_axis(tmp_path):
    pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    from newtonform.sweep.run import SweepSpec, load_results, run_sweep

    spec = SweepSpec(
        methods=("newton-pairwise",),
        formations=("paper-triangle",),
        trials=4,
        n_steps=30,
        chunk_size=4,
        oscillation_window=10,
        grid={"vehicle": ["single-integrator", "unicycle", "double-integrator"], "look_ahead": [0.05, 0.1]},
    )
    df = load_results(run_sweep(spec, tmp_path / "res", workers=0, progress=False))
    assert sorted(df.groupby("vehicle", observed=True).size().items()) == [
        ("double-integrator", 4),
        ("single-integrator", 4),
        ("unicycle", 8),
    ]
    uni = df[df["vehicle"] == "unicycle"]
    assert sorted(uni["look_ahead"].unique()) == [0.05, 0.1]
    assert df[df["vehicle"] != "unicycle"]["look_ahead"].isna().all()
    for col in ("n_saturated", "max_waypoint_lag", "final_body_max_error"):
        assert col in df.columns
    assert (df[df["vehicle"] == "single-integrator"]["max_waypoint_lag"] == 0).all()
    assert (df[df["vehicle"] != "single-integrator"]["max_waypoint_lag"] > 0).all()


def test_animation_draws_unicycle_headings():
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from newtonform.animation.frames import FormationFrames

    traj = nf.simulate(
        TRIANGLE, nf.random_initial_positions(TRIANGLE, rng=0), n_steps=8, vehicle="unicycle", seed=1
    )
    fr = FormationFrames(traj, colorbar=False)
    fr.update(8)
    np.testing.assert_allclose(np.arctan2(fr.arrows.V, fr.arrows.U), traj.headings[8], atol=1e-12)
    plt.close(fr.ax.figure)
