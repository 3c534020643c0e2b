"""The simulation engine, step-size rules, convergence and trajectories."""

import numpy as np
import pytest

import newtonform as nf
from newtonform.laws import make_law
from newtonform.step_size import AdaptiveHalving, FixedStep
from newtonform.trajectory import convergence_steps

TRI = nf.get_formation("paper-triangle")


def test_shapes_follow_the_convention():
    x0 = nf.random_initial_positions(TRI, rng=0)
    traj = nf.simulate(TRI, x0, n_steps=30)
    assert traj.positions.shape == (31, 6, 2)
    assert traj.step_sizes.shape == (31, 6)
    assert traj.max_error.shape == (31,)
    assert traj.pair_errors().shape == (31, 6, 6)
    assert traj.path_length.shape == (6,)
    np.testing.assert_array_equal(traj.positions[0], x0)


def test_random_initial_positions_box_and_seed():
    a = nf.random_initial_positions(TRI, rng=5)
    b = nf.random_initial_positions(TRI, rng=np.random.default_rng(5))
    np.testing.assert_array_equal(a, b)
    assert a.shape == (6, 2) and a.min() >= 0 and a.max() <= 10
    c = nf.random_initial_positions(TRI, n_trials=4, box=(-1, 1), rng=1)
    assert c.shape == (4, 6, 2) and c.min() >= -1 and c.max() <= 1
    with pytest.raises(nf.InputError, match="high > low"):
        nf.random_initial_positions(TRI, box=(1, 1))


def test_synchronous_update_uses_step_k_positions(rng):
    # One simulated step equals the controller applied to the step-0 positions for all robots.
    x0 = rng.uniform(0, 10, size=(6, 2))
    traj = nf.simulate(TRI, x0, n_steps=1)
    out = make_law("newton-pairwise", TRI).step(x0[None], np.full((1, 6), 0.01))
    np.testing.assert_array_equal(traj.positions[1], x0 + out.displacement[0])


def test_fixed_step_moves_every_robot_lambda_each_step(rng):
    traj = nf.simulate(TRI, rng.uniform(0, 10, size=(6, 2)), n_steps=40, step_size=0.05)
    steps = np.linalg.norm(np.diff(traj.positions, axis=0), axis=-1)
    np.testing.assert_allclose(steps, 0.05, rtol=1e-12)
    np.testing.assert_allclose(traj.path_length, 40 * 0.05, rtol=1e-12)


def test_adaptive_rule_hand_worked():
    rule = AdaptiveHalving()
    lam = np.array([[0.01, 0.01, 0.01]])
    # robot 0: all errors below 2 lambda -> halve; robot 1: one error above -> keep;
    # robot 2: exactly 2 lambda is not below -> keep
    new = rule.update(lam, np.array([[0.019, 0.021, 0.02]]))
    np.testing.assert_array_equal(new, [[0.005, 0.01, 0.01]])
    np.testing.assert_array_equal(FixedStep().update(lam, np.zeros((1, 3))), lam)


def test_adaptive_halving_in_simulation_follows_the_rule(rng):
    x0 = TRI.template + rng.normal(scale=0.02, size=(6, 2))
    traj = nf.simulate(TRI, x0, n_steps=60, step_rule="adaptive", step_size=0.01)
    lam = traj.step_sizes
    errs = traj.pair_errors()
    for k in range(60):
        below = np.where(TRI.adjacency, errs[k], 0).max(axis=1) < 2 * lam[k]
        np.testing.assert_array_equal(lam[k + 1], np.where(below, lam[k] / 2, lam[k]))
    assert lam[-1].max() < 0.01  # it did halve


def test_per_robot_step_sizes():
    x0 = nf.random_initial_positions(TRI, rng=2)
    lam = np.array([0.01, 0.02, 0.03, 0.01, 0.02, 0.03])
    traj = nf.simulate(TRI, x0, n_steps=5, step_size=lam)
    np.testing.assert_allclose(np.linalg.norm(traj.positions[1] - traj.positions[0], axis=1), lam)


def test_convergence_definition():
    e = np.array([[1.0, 0.04, 0.06, 0.03, 0.02], [1.0, 0.5, 0.2, 0.1, 0.06], [0.01] * 5])
    np.testing.assert_array_equal(convergence_steps(e, 0.05), [3, -1, 0])


def test_seeded_triangle_run_converges_and_oscillates_about_lambda():
    x0 = nf.random_initial_positions(TRI, rng=0)
    fixed = nf.simulate(TRI, x0, n_steps=1400)
    assert fixed.converged, fixed.message
    assert 300 < fixed.convergence_step < 1200
    from newtonform.metrics import trajectory_metrics

    osc = trajectory_metrics(fixed, window=200)["oscillation"]
    assert 0.002 < osc < 0.03  # "a deviation that almost equals the step size"
    adaptive = nf.simulate(TRI, x0, n_steps=1400, step_rule="adaptive")
    assert adaptive.converged
    assert trajectory_metrics(adaptive, window=200)["oscillation"] < 1e-4
    assert adaptive.final_max_error < 1e-3


def test_batch_trials_are_independent_of_batch(rng):
    x = rng.uniform(0, 10, size=(5, 6, 2))
    batch = nf.simulate_batch(TRI, x, n_steps=80, record_every=None)
    one = nf.simulate(TRI, x[2], n_steps=80)
    np.testing.assert_array_equal(batch.final_positions[2], one.final_positions)
    np.testing.assert_array_equal(batch.max_error[2], one.max_error)


def test_recording_options(rng):
    x = rng.uniform(0, 10, size=(3, 6, 2))
    full = nf.simulate_batch(TRI, x, n_steps=25)
    thin = nf.simulate_batch(TRI, x, n_steps=25, record_every=10, tail=4)
    final = nf.simulate_batch(TRI, x, n_steps=25, record_every=None)
    np.testing.assert_array_equal(thin.steps, [0, 10, 20, 25])
    np.testing.assert_array_equal(final.steps, [0, 25])
    np.testing.assert_array_equal(thin.positions, full.positions[:, [0, 10, 20, 25]])
    np.testing.assert_array_equal(final.final_positions, full.final_positions)
    np.testing.assert_array_equal(thin.tail_positions, full.positions[:, 21:26])
    np.testing.assert_array_equal(final.max_error, full.max_error)


def test_zero_steps():
    x0 = nf.random_initial_positions(TRI, rng=1)
    traj = nf.simulate(TRI, x0, n_steps=0)
    assert traj.positions.shape == (1, 6, 2) and traj.max_error.shape == (1,)


def test_status_messages():
    x0 = nf.random_initial_positions(TRI, rng=0)
    traj = nf.simulate(TRI, x0, n_steps=10)
    assert traj.status == "not_converged"
    assert "run more steps" in traj.message
    assert traj.convergence_step is None
    good = nf.simulate(TRI, TRI.template, n_steps=3)
    assert good.status == "converged" and good.convergence_step == 0


def test_save_load_roundtrip(tmp_path):
    x0 = nf.random_initial_positions(TRI, rng=4)
    traj = nf.simulate(TRI, x0, n_steps=20, step_rule="adaptive", meta={"seed": 4})
    path = traj.save(tmp_path / "run.npz")
    back = nf.Trajectory.load(path)
    np.testing.assert_array_equal(back.positions, traj.positions)
    np.testing.assert_array_equal(back.step_sizes, traj.step_sizes)
    np.testing.assert_array_equal(back.formation.distances, TRI.distances)
    assert back.summary() == traj.summary()
    with pytest.raises(nf.InputError, match="cannot read trajectory"):
        nf.Trajectory.load(tmp_path / "missing.npz")


def test_3d_formation_runs(rng):
    f = nf.get_formation("tetrahedron")
    x0 = f.template + rng.normal(scale=0.1, size=(4, 3))
    traj = nf.simulate(f, x0, n_steps=300, step_rule="adaptive", step_size=0.01)
    assert traj.converged, traj.message


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_steps": -1}, "'n_steps' parameter of simulate must be an int"),
        (
            {"n_steps": 10, "step_size": -0.1},
            r"'step_size' parameter of simulate must be a number in \(0, 1e\+30\]. Got -0.1",
        ),
        ({"n_steps": 10, "step_size": float("nan")}, "step_size"),
        ({"n_steps": 10, "step_size": [0.1, 0.2]}, "must be a float or have shape"),
        ({"n_steps": 10, "tolerance": 0}, "tolerance"),
        ({"n_steps": 10, "method": "magic"}, "unknown method"),
        ({"n_steps": 10, "record_every": 0}, "record_every"),
    ],
)
def test_bad_simulate_arguments(kwargs, match):
    x0 = nf.random_initial_positions(TRI, rng=0)
    with pytest.raises(nf.InputError, match=match):
        nf.simulate(TRI, x0, **kwargs)


def test_bad_initial_positions():
    with pytest.raises(nf.InputError, match=r"shape \(6, 2\). Got shape \(5, 2\)"):
        nf.simulate(TRI, np.zeros((5, 2)), n_steps=1)
    x = np.zeros((6, 2))
    x[3, 1] = np.nan
    with pytest.raises(nf.InputError, match=r"must be finite. Got nan at index \(3, 1\)"):
        nf.simulate(TRI, x, n_steps=1)


def test_batch_with_tolerance_redefines_convergence(rng):
    b = nf.simulate_batch(TRI, rng.uniform(0, 10, size=(3, 6, 2)), n_steps=50, record_every=None)
    loose = b.with_tolerance(100.0)
    assert loose.converged.all() and (loose.convergence_step == 0).all()
    assert not b.converged.any()


def test_a_batchs_convergence_steps_follow_its_tolerance_and_arrays():
    f = nf.get_formation("paper-triangle")
    x0 = nf.random_initial_positions(f, n_trials=6, rng=3)
    b = nf.simulate_batch(f, x0, n_steps=1500, step_rule="adaptive", record_every=None)

    def want(batch):
        return np.where(batch.failed, -1, convergence_steps(batch.max_error, batch.tolerance))

    first = b.convergence_step
    np.testing.assert_array_equal(first, want(b))
    before = first.copy()
    b.tolerance = 0.5
    np.testing.assert_array_equal(b.convergence_step, want(b))
    assert not np.array_equal(b.convergence_step, before)  # a looser tolerance: other steps
    b.failed[0] = True  # changed in place: seen
    assert b.convergence_step[0] == -1
    with b._steps_computed_once():  # computed once within, a copy each time
        inside = b.convergence_step
        inside[:] = 12345
        np.testing.assert_array_equal(b.convergence_step, want(b))
    b.failed |= True
    assert (b.convergence_step == -1).all() and not b.converged.any()
