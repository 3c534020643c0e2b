"""The pipeline's real-world conditions: sensing noise, range noise, delay, lost messages,
limited range and asynchronous updates (compiled engine and NumPy loop)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import newtonform as nf
from newtonform import _rng
from newtonform.cli import main
from newtonform.kernels import observe
from newtonform.laws import GradientSquared, NewtonPairwise

ARRAYS = ("positions", "step_sizes", "max_error", "min_distance", "path_length", "n_degenerate", "failed")


class _NumpyPairwise(NewtonPairwise):
    """newton-pairwise through its NumPy reference: forces simulate_batch's NumPy loop."""

    def _step(self, positions, step_sizes, observed, visible):
        return self._step_numpy(positions, step_sizes, observed, visible)


def _same(a, b, *, exact=True, atol=0.0):
    for name in ARRAYS:
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        if exact:
            np.testing.assert_array_equal(x, y, err_msg=name)
        else:
            np.testing.assert_allclose(x, y, rtol=0, atol=atol, err_msg=name)


@pytest.fixture(scope="module")
def triangle():
    f = nf.get_formation("paper-triangle")
    return f, nf.random_initial_positions(f, n_trials=8, rng=11)


# -- neutral values ---------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["newton-pairwise", "gradient-squared", "gradient-distance", "consensus"])
@pytest.mark.parametrize("dim3", [False, True])
def test_neutral_conditions_through_the_sensing_pass_equal_the_ideal_run(method, dim3):
    f = nf.get_formation("octahedron" if dim3 else "paper-parallelogram")
    x0 = nf.random_initial_positions(f, n_trials=6, rng=3)
    kw = dict(n_steps=200, method=method, step_rule="adaptive", tail=10)
    ideal = nf.simulate_batch(f, x0, **kw)
    neutral = nf.simulate_batch(
        f,
        x0,
        noise_std=0.0,
        range_noise_std=0.0,
        delay_steps=0,
        loss_prob=0.0,
        sensing_radius=math.inf,
        update_prob=1.0,
        seed=2,
        **kw,
    )
    _same(ideal, neutral)
    # a sensing radius larger than any distance runs the compiled range check with
    # nothing to change: the same run, up to where the compiler fuses a multiply-add
    # (a last-bit difference that the chaotic dynamics may grow); the recorded
    # statistics are then the true ones, rounded as newtonform.metrics rounds
    far = nf.simulate_batch(f, x0, sensing_radius=1e9, seed=1, **kw)
    for name in ("positions", "step_sizes", "path_length", "tail_positions"):
        np.testing.assert_allclose(getattr(far, name), getattr(ideal, name), rtol=0, atol=1e-9, err_msg=name)
    np.testing.assert_allclose(far.max_error, ideal.max_error, rtol=0, atol=1e-9)
    true = np.abs(nf.metrics.pair_distances(far.positions) - f.distances)
    np.testing.assert_array_equal(far.max_error, np.where(f.adjacency, true, 0).max(axis=(2, 3)))


def test_neutral_conditions_in_the_numpy_loop(triangle):
    f, x0 = triangle
    kw = dict(n_steps=60, step_rule="adaptive")
    ideal = nf.simulate_batch(f, x0, method="newton-single", **kw)
    far = nf.simulate_batch(f, x0, method="newton-single", sensing_radius=1e9, seed=1, **kw)
    _same(ideal, far)


# -- delay ---------------------------------------------------------------------------------
def _hand_delay_run(law, x0, lam, n_steps, delay):
    """A tiny reference loop with an explicit history: robot i uses X_j(k - D) (X_j(0) while k < D)."""
    x = x0.copy()
    history = [x.copy()]
    n = x.shape[1]
    for k in range(n_steps):
        base = history[k - delay] if k >= delay else history[0]
        observed = np.repeat(base[:, None, :, :], n, axis=1)
        idx = np.arange(n)
        observed[:, idx, idx] = x  # own position exact
        out = law._step_numpy(x, lam, observed=observed)
        x = x + out.displacement
        history.append(x.copy())
    return x


@pytest.mark.parametrize("law_cls", [NewtonPairwise, GradientSquared])
def test_delay_matches_a_hand_written_history_loop(triangle, law_cls):
    f, x0 = triangle
    law = law_cls(f)
    lam = np.full(x0.shape[:2], 0.01)
    for delay in (1, 7):
        ref = _hand_delay_run(law, x0, lam, 40, delay)
        run = nf.simulate_batch(f, x0, n_steps=40, method=law.name, delay_steps=delay, record_every=None)
        np.testing.assert_allclose(run.final_positions, ref, rtol=0, atol=1e-12)


def test_loss_one_never_hears_anything_new(triangle):
    f, x0 = triangle
    kw = dict(n_steps=150, record_every=None)
    deaf = nf.simulate_batch(f, x0, loss_prob=1.0, seed=4, **kw)
    # robots that only ever know X_j(0): the same as a delay longer than the run
    frozen = nf.simulate_batch(f, x0, delay_steps=1000, **kw)
    _same(deaf, frozen)
    # and the compiled sensing pass keeps X_j(0) however long it runs
    keys = _rng.trial_keys(4, len(x0))
    obs, _ = observe(nf.Sensing(loss_prob=1.0).kernel(), x0 + 1.0, keys, f.adjacency, steps=5)
    off = ~np.eye(f.n_robots, dtype=bool)
    obs0, _ = observe(nf.Sensing(loss_prob=1.0).kernel(), x0 + 1.0, keys, f.adjacency, steps=1)
    np.testing.assert_array_equal(obs[:, off], obs0[:, off])


# -- the compiled engine against the NumPy loop ---------------------------------------------
@pytest.mark.parametrize(
    "conditions",
    [
        dict(noise_std=0.05),
        dict(range_noise_std=0.05),
        dict(delay_steps=5, loss_prob=0.4),
        dict(sensing_radius=6.0, update_prob=0.6),
        dict(noise_std=0.02, delay_steps=3, loss_prob=0.5, update_prob=0.7, sensing_radius=7.0),
    ],
)
def test_compiled_conditions_match_the_numpy_loop(triangle, conditions):
    f, x0 = triangle
    kw = dict(n_steps=25, step_rule="adaptive", seed=9, tail=5, **conditions)
    fused = nf.simulate_batch(f, x0, **kw)
    loop = nf.simulate_batch(f, x0, method=_NumpyPairwise(f), **kw)
    # the same random numbers; only libm's last bits and the summation order may differ
    _same(fused, loop, exact=False, atol=1e-9)


def test_compiled_sensing_pass_draws_the_numpy_reference_numbers(triangle):
    f, x0 = triangle
    keys = _rng.trial_keys(17, len(x0))
    for s in (nf.Sensing(noise_std=0.3, loss_prob=0.5), nf.Sensing(range_noise_std=0.2, delay_steps=2)):
        ref = s.start(x0, keys, f.adjacency)
        for k in range(3):
            want = ref.observe(k, x0)
        got = observe(s.kernel(), x0, keys, f.adjacency, steps=3)
        # the same deviates; x + noise * deviate may round differently (a fused multiply-add)
        np.testing.assert_allclose(got[0], want[0], rtol=0, atol=1e-6)
        np.testing.assert_array_equal(got[1], want[1])


def test_compiled_gaussian_deviates_equal_the_numpy_reference_bit_for_bit():
    from newtonform.kernels import _loops

    keys = _rng.trial_keys(3, 4096)
    z = np.empty((2, len(keys)), np.float32)
    _loops._trial_normals(keys, 0, 7, 2, 5, _rng.STREAM_NOISE, z)  # the lanes: one key per trial
    n1, n2 = _rng.normal_pair(_rng.bits(keys, 7, 2, 5, _rng.STREAM_NOISE))
    np.testing.assert_array_equal(z[0], n1)
    np.testing.assert_array_equal(z[1], n2)
    zr = np.empty((2, 3000), np.float32)
    _loops._row_normals(keys[0], 7, 2, _rng.STREAM_NOISE + 8, zr)  # the robots in the lanes
    n1, n2 = _rng.normal_pair(_rng.bits(keys[0], 7, 2, np.arange(3000), _rng.STREAM_NOISE + 8))
    np.testing.assert_array_equal(zr[0], n1)
    np.testing.assert_array_equal(zr[1], n2)
    # the extremes of both uniforms: u1 = 2^-24 (the largest radius) and 1, u2 = 0 and 1 - 2^-24,
    # and the quadrant boundaries of the angle
    u24 = np.array([0, 1, 2**22, 2**23, 3 * 2**22, 2**22 - 1, 2**24 - 1], dtype=np.uint64)
    words = (u24[:, None] << np.uint64(40)) | (u24[None, :] << np.uint64(8))
    for b in words.ravel():
        want = _rng.normal_pair(np.array([b], dtype=np.uint64))
        assert _loops.lane_normals(np.uint64(b)) == (want[0][0], want[1][0])


# -- statistics ------------------------------------------------------------------------------
def test_observation_noise_has_the_stated_mean_and_variance():
    f = nf.get_formation("polygon-10")
    x = nf.random_initial_positions(f, n_trials=200, rng=5)
    sigma = 0.3
    keys = _rng.trial_keys(21, len(x))
    obs, _ = observe(nf.Sensing(noise_std=sigma).kernel(), x, keys, f.adjacency, steps=1)
    off = ~np.eye(f.n_robots, dtype=bool)
    err = (obs - x[:, None, :, :])[:, off].reshape(-1)  # every (trial, i != j, coordinate)
    n = err.size  # 200 * 90 * 2 = 36,000
    # mean: |mean| < 4 sigma / sqrt(n) fails with probability 6e-5 for normal errors
    assert abs(err.mean()) < 4 * sigma / math.sqrt(n)
    # variance: (n - 1) s^2 / sigma^2 ~ chi^2(n - 1), ~ N(n, 2n) at this n; 4-sigma interval
    stat = (n - 1) * err.var(ddof=1) / sigma**2
    assert abs(stat - (n - 1)) < 4 * math.sqrt(2 * (n - 1))
    # the own position is exact, and i->j and j->i are independent draws
    idx = np.arange(f.n_robots)
    np.testing.assert_array_equal(obs[:, idx, idx], x)
    e01 = obs[:, 0, 1] - x[:, 1]
    e10 = obs[:, 1, 0] - x[:, 0]
    assert abs(np.corrcoef(e01[:, 0], e10[:, 0])[0, 1]) < 4 / math.sqrt(len(x))


def test_range_noise_keeps_the_bearing():
    f = nf.get_formation("paper-triangle")
    x = nf.random_initial_positions(f, n_trials=50, rng=6)
    keys = _rng.trial_keys(3, len(x))
    obs, _ = observe(nf.Sensing(range_noise_std=0.2).kernel(), x, keys, f.adjacency, steps=1)
    rel_true = x[:, None, :, :] - x[:, :, None, :]
    rel_obs = obs - x[:, :, None, :]
    cross = rel_true[..., 0] * rel_obs[..., 1] - rel_true[..., 1] * rel_obs[..., 0]
    np.testing.assert_allclose(cross, 0.0, atol=1e-9)
    dr = np.linalg.norm(rel_obs, axis=-1) - np.linalg.norm(rel_true, axis=-1)
    off = ~np.eye(6, dtype=bool)
    d = dr[:, off].ravel()
    assert abs(d.mean()) < 4 * 0.2 / math.sqrt(d.size) and abs(d.std() - 0.2) < 0.02


def test_asynchronous_robots_move_with_the_update_probability():
    f = nf.get_formation("paper-triangle")
    x0 = nf.random_initial_positions(f, n_trials=40, rng=8)
    q, n_steps = 0.3, 200
    run = nf.simulate_batch(f, x0, n_steps=n_steps, update_prob=q, seed=12, step_size=0.01)
    moved = np.linalg.norm(np.diff(run.positions, axis=1), axis=-1) > 0  # (trials, steps, robots)
    m = moved.size
    # the fraction moving per step is binomial(m, q): a 4.5-sigma interval
    assert abs(moved.mean() - q) < 4.5 * math.sqrt(q * (1 - q) / m)
    # update_prob = 1 moves everyone every step (newton-pairwise always moves lambda here)
    every = nf.simulate_batch(f, x0, n_steps=20, update_prob=1.0)
    assert (np.linalg.norm(np.diff(every.positions, axis=1), axis=-1) > 0).mean() > 0.99


def test_limited_range_ignores_robots_beyond_it(triangle):
    f, x0 = triangle
    # with a radius smaller than every initial distance, nobody sees anyone: nobody moves
    dmin = float(nf.metrics.pair_distances(x0)[:, ~np.eye(6, dtype=bool)].min())
    run = nf.simulate_batch(f, x0, n_steps=10, sensing_radius=0.5 * dmin)
    np.testing.assert_array_equal(run.final_positions, x0)


# -- noisy convergence -------------------------------------------------------------------------
def test_noisy_runs_converge_only_below_tolerance_for_the_whole_window():
    f = nf.get_formation("paper-triangle")
    x0 = nf.random_initial_positions(f, n_trials=20, rng=1)
    run = nf.simulate_batch(
        f, x0, n_steps=1500, method="gradient-squared", noise_std=0.05, seed=3, window=200
    )
    assert run.stochastic
    tail = run.max_error[:, -200:]
    np.testing.assert_array_equal(run.converged, (tail < run.tolerance).all(axis=1))
    m = nf.metrics.batch_metrics(run)
    np.testing.assert_allclose(m["steady_error_mean"], tail.mean(axis=1))
    assert (m["steady_error_p95"] >= m["steady_error_mean"] - 1e-15).all()


# -- reproducibility -------------------------------------------------------------------------
def test_a_trial_does_not_depend_on_its_batch(triangle):
    f, x0 = triangle
    kw = dict(n_steps=80, noise_std=0.05, delay_steps=4, loss_prob=0.3, update_prob=0.8, record_every=None)
    keys = _rng.trial_keys(77, len(x0))
    batch = nf.simulate_batch(f, x0, seed=keys, **kw)
    for t in (0, 5):
        alone = nf.simulate_batch(f, x0[t : t + 1], seed=keys[t : t + 1], **kw)
        np.testing.assert_array_equal(alone.final_positions[0], batch.final_positions[t])
    one = nf.simulate(f, x0[0], n_steps=80, noise_std=0.05, seed=77)
    first = nf.simulate_batch(f, x0[:1], n_steps=80, noise_std=0.05, seed=77)
    np.testing.assert_array_equal(one.final_positions, first.final_positions[0])


@pytest.mark.slow
def test_sweep_with_conditions_is_the_same_on_any_number_of_workers(tmp_path):
    import pandas as pd

    from newtonform.sweep import SweepSpec, load_results, run_sweep

    spec = SweepSpec(
        methods=["newton-pairwise", "gradient-squared"],
        formations=["paper-triangle"],
        trials=12,
        n_steps=120,
        chunk_size=5,
        seed=3,
        grid={"noise_std": [0.0, 0.05], "delay_steps": [3], "loss_prob": [0.5], "update_prob": [0.5]},
    )
    a = load_results(run_sweep(spec, tmp_path / "a", workers=0, progress=False))
    b = load_results(run_sweep(spec, tmp_path / "b", workers=2, progress=False))
    c = load_results(run_sweep(spec.replace(chunk_size=12), tmp_path / "c", workers=0, progress=False))
    for other in (b, c):
        pd.testing.assert_frame_equal(
            a.drop(columns=["final_positions"]), other.drop(columns=["final_positions"]), check_exact=True
        )
        assert all(
            np.array_equal(p, q) for p, q in zip(a.final_positions, other.final_positions, strict=True)
        )
    assert set(a.noise_std) == {0.0, 0.05} and (a.update_prob == 0.5).all()


# -- bad values --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("option", "value", "fragment"),
    [
        ("noise_std", -0.1, "'noise_std' option of sensing 'standard' must be a number in [0, 1e+30]"),
        ("range_noise_std", float("nan"), "'range_noise_std' option"),
        (
            "delay_steps",
            -1,
            "'delay_steps' option of sensing 'standard' must be an integer in [0, 2147483647]",
        ),
        ("delay_steps", 2.5, "'delay_steps' option"),
        ("loss_prob", 1.5, "'loss_prob' option of sensing 'standard' must be a number in [0, 1]"),
        ("update_prob", -0.2, "'update_prob' option of schedule 'bernoulli' must be a number in [0, 1]"),
        (
            "sensing_radius",
            0.0,
            "'sensing_radius' option of sensing 'standard' must be a number in (0, 1e+30] or inf",
        ),
        ("noise_std", "big", "'noise_std' option"),
    ],
)
def test_bad_condition_values_are_refused(triangle, option, value, fragment):
    f, x0 = triangle
    with pytest.raises(nf.InputError, match=None) as err:
        nf.simulate_batch(f, x0, n_steps=5, **{option: value})
    assert fragment in str(err.value)


def test_noise_and_range_noise_together_are_refused(triangle):
    f, x0 = triangle
    with pytest.raises(nf.InputError, match="alternatives"):
        nf.simulate_batch(f, x0, n_steps=5, noise_std=0.1, range_noise_std=0.1)


@pytest.mark.parametrize(
    ("flag", "value", "fragment"),
    [
        ("--noise-std", "-1", "--noise-std must be a number in [0, 1e+30]"),
        ("--delay-steps", "-3", "--delay-steps must be an integer in [0, 2147483647]"),
        ("--loss-prob", "2", "--loss-prob must be a number in [0, 1]"),
        ("--update-prob", "1.01", "--update-prob must be a number in [0, 1]"),
        ("--sensing-radius", "0", "--sensing-radius must be a number in (0, 1e+30] or inf"),
        ("--noise-std", "abc", "--noise-std must be a number in [0, 1e+30]. Got 'abc' instead."),
    ],
)
def test_bad_condition_flags_are_one_line_exit_2(tmp_path, capsys, flag, value, fragment):
    for cmd in (
        ["simulate", "--formation", "paper-triangle", "--steps", "5", "--output-dir", str(tmp_path / "o")],
        [
            "sweep",
            "--methods",
            "consensus",
            "--formations",
            "paper-triangle",
            "--results",
            str(tmp_path / "r"),
        ],
    ):
        assert main([*cmd, flag, value]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and fragment in err, err
        assert not (tmp_path / "o").exists() and not (tmp_path / "r").exists()


def test_conditions_reach_the_cli_summary(tmp_path):
    import json

    out = tmp_path / "run"
    assert (
        main(
            [
                "simulate",
                "--formation",
                "paper-triangle",
                "--steps",
                "50",
                "--noise-std",
                "0.05",
                "--delay-steps",
                "3",
                "--update-prob",
                "0.5",
                "--seed",
                "2",
                "--no-figures",
                "--output-dir",
                str(out),
            ]
        )
        == 0
    )
    s = json.loads((out / "summary.json").read_text())
    assert (s["noise_std"], s["delay_steps"], s["update_prob"], s["loss_prob"]) == (0.05, 3, 0.5, 0.0)
    assert "steady_error_mean" in s and "steady_error_p95" in s


@pytest.mark.parametrize(
    "method", ["newton-pairwise", "newton-single", "gradient-squared", "gradient-distance", "consensus"]
)
def test_every_law_runs_under_all_conditions_in_3d(method):
    f = nf.get_formation("octahedron")
    x0 = nf.random_initial_positions(f, n_trials=3, rng=2)
    run = nf.simulate_batch(
        f,
        x0,
        n_steps=30,
        method=method,
        noise_std=0.02,
        delay_steps=2,
        loss_prob=0.3,
        update_prob=0.7,
        sensing_radius=5.0,
        seed=1,
    )
    assert np.isfinite(run.final_positions).all() and not run.failed.any()


@pytest.mark.parametrize(
    "conditions",
    [
        dict(noise_std=0.05, loss_prob=0.4, update_prob=0.7),
        dict(delay_steps=3, sensing_radius=8.0),
        dict(range_noise_std=0.05),
    ],
)
def test_many_robot_engine_conditions_match_the_numpy_loop(conditions):
    # 40 robots: the engine with the other robots in the SIMD lanes and a separate sensing pass
    rng = np.random.default_rng(4)
    f = nf.Formation.from_points(rng.uniform(0, 12, (40, 2)))
    x0 = rng.uniform(0, 12, (2, 40, 2))
    kw = dict(n_steps=8, seed=5, **conditions)
    fused = nf.simulate_batch(f, x0, **kw)
    loop = nf.simulate_batch(f, x0, method=_NumpyPairwise(f), **kw)
    _same(fused, loop, exact=False, atol=1e-9)


def test_a_noisy_run_that_does_not_converge_says_why():
    f = nf.get_formation("paper-triangle")
    x0 = nf.random_initial_positions(f, rng=0)
    run = nf.simulate(f, x0, n_steps=1500, method="gradient-squared", noise_std=0.1, seed=3)
    assert not run.converged
    mean, p95 = run.steady_error
    assert p95 >= run.tolerance  # the noise floor keeps it above tolerance some of the time
    assert run.message.startswith("not converged: with noisy observations") and f"{p95:.3g}" in run.message
    # the maximum over the window is what failed the test: the message gives it and the tolerance
    w = run.max_error[-run.window :]
    assert f"maximum {w.max():.3g} >= {run.tolerance:g}" in run.message
    assert f"{int((w >= run.tolerance).sum())} of the {run.window} steps" in run.message
