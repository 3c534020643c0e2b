"""The streaming API: a controller fed back its own waypoints is ``simulate``."""

import numpy as np
import pytest

import newtonform as nf
from newtonform.pipeline import Pipeline
from newtonform.stream import FormationController, drive

TRI = nf.get_formation("paper-triangle")
N_STEPS = 60

CASES = [
    dict(method="newton-pairwise", step_rule="adaptive"),
    dict(method="newton-pairwise", weighting="sum"),
    dict(method="gradient-squared"),
    dict(method="consensus"),
    dict(method="newton-single"),
    dict(method="newton-pairwise", noise_std=0.05),
    dict(method="gradient-distance", delay_steps=5, loss_prob=0.3),
    dict(method="newton-pairwise", update_prob=0.6, sensing_radius=6.0, step_rule="adaptive"),
]


def _closed_loop(x0, n_steps, **kw):
    """Feed the controller its own waypoints for ``n_steps`` steps; the recorded trajectory."""
    ctrl = FormationController(TRI, seed=7, **kw)
    x = x0
    for _ in range(n_steps):
        x = ctrl.step(x)
    ctrl.observe(x)
    return ctrl, ctrl.trajectory()


def _compare(traj, ref, rtol):
    for name in ("positions", "step_sizes", "max_error", "path_length"):
        a, b = getattr(traj, name), getattr(ref, name)
        assert a.shape == b.shape, name
        if rtol == 0:
            np.testing.assert_array_equal(a, b, err_msg=name)
        else:
            np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol, err_msg=name)
    assert traj.min_distance == pytest.approx(ref.min_distance, rel=rtol, abs=0)
    assert traj.n_degenerate == ref.n_degenerate
    assert traj.status == ref.status


@pytest.mark.parametrize("kw", CASES, ids=lambda kw: ",".join(f"{k}={v}" for k, v in kw.items()))
def test_controller_reproduces_the_numpy_loop_bit_for_bit(kw, monkeypatch):
    monkeypatch.setattr(Pipeline, "compiled", lambda self: None)  # simulate's NumPy loop
    x0 = nf.random_initial_positions(TRI, rng=3)
    ref = nf.simulate(TRI, x0, n_steps=N_STEPS, seed=7, **kw)
    _, traj = _closed_loop(x0, N_STEPS, **kw)
    _compare(traj, ref, 0)


@pytest.mark.parametrize(
    ("kw", "tol"),
    [(CASES[0], 1e-12), (CASES[2], 1e-12), (CASES[5], 1e-9), (CASES[7], 1e-12)],
    ids=["adaptive", "gradient", "noise", "async-radius"],
)
def test_controller_matches_the_compiled_engine(kw, tol):
    pytest.importorskip("numba")
    x0 = nf.random_initial_positions(TRI, rng=4)
    assert nf.build_pipeline(TRI, **kw).compiled() is not None  # simulate runs compiled here
    ref = nf.simulate(TRI, x0, n_steps=N_STEPS, seed=7, **kw)
    _, traj = _closed_loop(x0, N_STEPS, **kw)
    # the same numbers up to libm's last bits and summation order; with noise, up to the
    # engine's float32 Box-Muller (as tests/test_conditions.py compares the two loops)
    _compare(traj, ref, tol)


def test_the_stages_see_the_safety_scene(monkeypatch):
    # a robot radius makes simulate run its NumPy loop with the contact checks
    x0 = nf.random_initial_positions(TRI, rng=5, robot_radius=0.3)
    kw = dict(safety="cbf", robot_radius=0.3, step_rule="adaptive")
    ref = nf.simulate(TRI, x0, n_steps=30, seed=1, **kw)
    ctrl, traj = _closed_loop(x0, 30, **kw)
    _compare(traj, ref, 0)
    assert ctrl.formation.robot_radius == 0.3


def test_batch_form_is_per_trial_simulate():
    x0 = nf.random_initial_positions(TRI, n_trials=3, rng=6)
    kw = dict(noise_std=0.02, update_prob=0.8)
    ref = nf.simulate_batch(TRI, x0, n_steps=25, seed=11, **kw)
    ctrl = FormationController(TRI, seed=11, n_trials=3, **kw)
    x = x0
    for _ in range(25):
        x = ctrl.step(x)
    assert x.shape == (3, 6, 2)
    ctrl.observe(x)
    for t in range(3):
        tr = ctrl.trajectory(trial=t)
        np.testing.assert_allclose(tr.positions, ref.positions[t], rtol=0, atol=1e-9)  # noise: float32
        np.testing.assert_allclose(tr.max_error, ref.max_error[t], rtol=0, atol=1e-9)
    assert ctrl.max_error.shape == (3,) and ctrl.converged.shape == (3,)


def test_generator_and_callbacks_give_the_same_run():
    x0 = nf.random_initial_positions(TRI, rng=8)
    kw = dict(step_rule="adaptive", step_size=0.05)
    a = FormationController(TRI, **kw)
    gen = a.run(x0, n_steps=200)
    w = next(gen)
    for w2 in gen:  # next() feeds back the waypoints themselves
        w = w2
    b = FormationController(TRI, **kw)
    state = {"x": x0.copy()}

    def command(waypoints):
        state["x"] = waypoints

    n = drive(b, lambda: state["x"], command, n_steps=200, stop_when_converged=False)
    assert n == 200
    np.testing.assert_array_equal(a.trajectory().positions[:200], b.trajectory().positions[:200])
    np.testing.assert_array_equal(w, b.trajectory().positions[200])
    ref = nf.simulate(TRI, x0, n_steps=200, **kw)
    np.testing.assert_allclose(b.trajectory().positions, ref.positions, atol=1e-12)


def test_send_takes_measured_positions_and_drive_stops_at_convergence():
    x0 = nf.random_initial_positions(TRI, rng=9)
    ctrl = FormationController(TRI, step_size=0.05, step_rule="adaptive")
    gen = ctrl.run(x0)
    w = next(gen)
    rng = np.random.default_rng(0)
    offset = rng.normal(scale=1e-3, size=w.shape)
    w2 = gen.send(w + offset)  # the robots stopped a little off their waypoints
    np.testing.assert_array_equal(ctrl.trajectory().positions[1], w + offset)
    assert np.linalg.norm(w2 - (w + offset), axis=1).max() <= 0.05 + 1e-12
    state = {"x": x0.copy()}
    b = FormationController(TRI, step_size=0.05, step_rule="adaptive")
    n = drive(b, lambda: state["x"], lambda w: state.update(x=w), n_steps=5000)
    assert b.converged and n < 5000
    assert b.max_error <= b.tolerance
    assert b.trajectory().max_error[-1] == b.max_error
    assert b.trajectory().converged


def test_state_before_and_after_steps():
    ctrl = FormationController(TRI, step_size=[0.01] * 6, step_rule="adaptive")
    assert ctrl.k == 0 and np.isnan(ctrl.max_error) and not ctrl.converged
    np.testing.assert_array_equal(ctrl.step_sizes, np.full(6, 0.01))
    ctrl.step(TRI.template)  # already in formation: errors zero, step sizes halve
    assert ctrl.k == 1 and ctrl.max_error == pytest.approx(0.0, abs=1e-12) and ctrl.converged
    np.testing.assert_array_equal(ctrl.step_sizes, np.full(6, 0.005))


def test_bad_input_is_refused_with_the_problem_named():
    ctrl = FormationController(TRI)
    with pytest.raises(nf.InputError, match="measured_positions"):
        ctrl.step(np.zeros((5, 2)))
    with pytest.raises(nf.InputError, match="measured_positions"):
        ctrl.step(np.full((6, 2), np.nan))
    with pytest.raises(nf.InputError, match="measured_positions"):
        FormationController(TRI, n_trials=2).step(np.zeros((6, 2)))
    with pytest.raises(nf.InputError, match="step_size"):
        FormationController(TRI, step_size=-1.0)
    with pytest.raises(nf.InputError, match="unknown option"):
        FormationController(TRI, no_such_option=1)
    with pytest.raises(nf.InputError, match="no recorded steps"):
        FormationController(TRI).trajectory()
    limited = FormationController(TRI, n_steps=1)
    limited.step(TRI.template)
    with pytest.raises(nf.InputError, match="n_steps=1"):
        limited.step(TRI.template)


# -- the Robotarium-style example ------------------------------------------------------------
def _example(name):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_robotarium_example_forms_the_triangle_within_the_limits():
    ex = _example("robotarium_unicycles")
    out = ex.run(n_steps=2000, rng=1)
    assert out["converged"]
    f = ex.arena_formation()
    th = out["poses"][:, 2]
    points = out["poses"][:, :2] + ex.LOOK_AHEAD * np.column_stack([np.cos(th), np.sin(th)])
    d = np.linalg.norm(points[:, None] - points[None], axis=-1)
    want = np.linalg.norm(f.template[:, None] - f.template[None], axis=-1)
    assert np.abs(d - want).max() <= 0.01
    assert out["saturated"] > 0  # the random headings make the first turns saturate
    assert out["trajectory"].positions.shape[1:] == (6, 2)


def test_robotarium_saturation_and_unicycle_model():
    ex = _example("robotarium_unicycles")
    rng = np.random.default_rng(2)
    v, w = rng.uniform(-1, 1, 50), rng.uniform(-10, 10, 50)
    vs, ws, hit = ex.saturate(v, w)
    wheels = np.abs(np.stack([vs - ws * ex.BASE_LENGTH / 2, vs + ws * ex.BASE_LENGTH / 2])) / ex.WHEEL_RADIUS
    assert wheels.max() <= ex.MAX_WHEEL_VELOCITY * (1 + 1e-12)
    np.testing.assert_allclose(np.abs(vs[~hit]), np.abs(v[~hit]))
    assert np.abs(vs).max() <= ex.MAX_LINEAR_VELOCITY + 1e-12
    # the exact arc step against many small Euler steps of the unicycle
    poses = np.column_stack([rng.uniform(-1, 1, (5, 2)), rng.uniform(-np.pi, np.pi, 5)])
    v, w = rng.uniform(-0.2, 0.2, 5), np.array([0.0, 1e-12, 1.0, -3.0, 3.6])
    fine = poses.copy()
    h = ex.TIME_STEP / 20000
    for _ in range(20000):
        fine = fine + h * np.column_stack([v * np.cos(fine[:, 2]), v * np.sin(fine[:, 2]), w])
    np.testing.assert_allclose(ex.unicycle_step(poses, v, w, ex.TIME_STEP), fine, atol=1e-6)


def test_a_moving_formation_among_obstacles_needs_n_steps_and_matches_simulate():
    from pathlib import Path

    here = Path(__file__).resolve().parents[1] / "examples" / "obstacle-field"
    x0 = TRI.template - TRI.template.mean(axis=0) + np.array([2.0, 5.0])
    kw = dict(
        safety="cbf",
        robot_radius=0.4,
        world=str(here / "world.yaml"),
        path=str(here / "path.yaml"),
        formation_speed=0.005,
    )
    with pytest.raises(nf.InputError, match="needs n_steps"):
        FormationController(TRI, **kw).step(x0)
    ref = nf.simulate(TRI, x0, n_steps=20, **kw)
    ctrl = FormationController(TRI, n_steps=20, **kw)
    x = x0
    for _ in range(20):
        x = ctrl.step(x)
    ctrl.observe(x)
    np.testing.assert_array_equal(ctrl.trajectory().positions, ref.positions)


def test_stepper_halves_and_true_stats_by_hand():
    from newtonform.laws import make_law
    from newtonform.stepping import Stepper, true_stats

    x = TRI.template[None].copy()
    x[0, 0, 0] += 0.1  # robot 0 moves 0.1 along the edge to robot 1 (at distance 6)
    err, dmin = true_stats(x, TRI)
    d = np.linalg.norm(x[0][:, None] - x[0][None], axis=-1)
    want = np.linalg.norm(TRI.template[:, None] - TRI.template[None], axis=-1)
    assert err[0] == pytest.approx(np.abs(d - want).max()) and err[0] == pytest.approx(0.1)
    assert dmin[0] == pytest.approx(d[~np.eye(6, dtype=bool)].min())
    pipe = nf.build_pipeline(TRI, step_rule="adaptive")
    st = Stepper(pipe, TRI, x, np.full((1, 6), 0.01), np.zeros(1, dtype=np.uint64))
    sensed = st.sense(x)
    move = st.move(x, sensed)
    law = make_law("newton-pairwise", TRI).step(x, np.full((1, 6), 0.01))
    np.testing.assert_array_equal(move.displacement, law.displacement)
    assert st.k == 1 and not move.failed[0]
    # the adaptive rule: robots whose errors are all below 2 lambda halve lambda
    halved = law.max_error[0] < 0.02
    np.testing.assert_array_equal(st.step_sizes[0], np.where(halved, 0.005, 0.01))
