import numpy as np
import pytest

import newtonform as nf
from newtonform import metrics

TRI = nf.get_formation("paper-triangle")


def _rotation(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def test_shape_error_is_zero_up_to_rigid_motion_and_reflection():
    t = TRI.template
    moved = t @ _rotation(0.7).T + [5.0, -2.0]
    reflected = (t * [-1, 1]) @ _rotation(-1.1).T
    assert metrics.shape_error(moved, t) < 1e-12
    assert metrics.shape_error(reflected, t) < 1e-12
    assert metrics.shape_error(t * 1.1, t) > 0.1  # scaling is not forgiven
    batch = np.stack([moved, reflected, t * 1.1])
    np.testing.assert_allclose(metrics.shape_error(batch, t)[:2], 0, atol=1e-12)


def test_fit_template_puts_template_on_positions():
    t = TRI.template
    moved = (t * [1, -1]) @ _rotation(2.0).T + 3.0
    np.testing.assert_allclose(metrics.fit_template(moved, t), moved, atol=1e-12)


def test_error_stats_hand_worked():
    f = nf.Formation.from_points([[0.0, 0.0], [1.0, 0.0]])
    s = metrics.error_stats(np.array([[0.0, 0.0], [3.0, 0.0]]), f)
    assert s["max"] == pytest.approx(2.0) and s["mean"] == pytest.approx(2.0)
    f3 = nf.Formation.from_points([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    s = metrics.error_stats(np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 1.0]]), f3)
    # errors: (0,1) 1, (0,2) 0, (1,2) |sqrt(5) - sqrt(2)|
    e = [1.0, 0.0, np.sqrt(5) - np.sqrt(2)]
    assert s["mean"] == pytest.approx(np.mean(e))
    assert s["rms"] == pytest.approx(np.sqrt(np.mean(np.square(e))))


def test_oscillation_amplitude_of_a_known_swing():
    f = nf.Formation.from_points([[0.0, 0.0], [1.0, 0.0]])
    k = np.arange(50)
    window = np.zeros((50, 2, 2))
    window[:, 1, 0] = 1.0 + 0.01 * np.sin(k * np.pi / 2)  # swings between 0.99 and 1.01
    assert metrics.oscillation_amplitude(window, f) == pytest.approx(0.01)


def test_path_lengths_and_closest_approach():
    h = np.zeros((3, 2, 2))
    h[:, 1, 0] = [3.0, 1.0, 2.0]
    np.testing.assert_allclose(metrics.path_lengths(h), [0.0, 3.0])
    assert metrics.closest_approach(h) == pytest.approx(1.0)


def test_batch_metrics_agree_with_trajectory_metrics(rng):
    x = rng.uniform(0, 10, size=(3, 6, 2))
    b = nf.simulate_batch(TRI, x, n_steps=200, tail=50)
    m = metrics.batch_metrics(b)
    assert set(m) == set(metrics.METRIC_COLUMNS)
    for t in range(3):
        tm = metrics.trajectory_metrics(b.trajectory(t), window=50)
        for k in metrics.METRIC_COLUMNS:
            if isinstance(tm[k], str):
                assert m[k][t] == tm[k], k
            else:
                assert m[k][t] == pytest.approx(tm[k], rel=1e-12, abs=1e-12, nan_ok=True), k
        full = b.trajectory(t).positions
        assert m["min_distance"][t] == pytest.approx(metrics.closest_approach(full))
        np.testing.assert_allclose(b.path_length[t], metrics.path_lengths(full), rtol=1e-12)


def test_batch_metrics_do_not_depend_on_the_batch_size(rng):
    # every metric of a trial is bit-identical alone and inside a batch
    x = rng.uniform(0, 10, size=(4, 6, 2))
    m4 = metrics.batch_metrics(nf.simulate_batch(TRI, x, n_steps=60, record_every=None, tail=20))
    m1 = metrics.batch_metrics(nf.simulate_batch(TRI, x[2:3], n_steps=60, record_every=None, tail=20))
    for k in metrics.METRIC_COLUMNS:
        assert m1[k][0] == m4[k][2] or (np.isnan(m1[k][0]) and np.isnan(m4[k][2])), k


@pytest.mark.parametrize("n", [6, 14])  # 15 controlled pairs (one at a time), 91 (all at once)
def test_oscillation_amplitude_of_a_batch_equals_the_all_pairs_formula(n):
    rng = np.random.default_rng(n)
    f = nf.Formation.from_points(rng.uniform(0.0, 5.0, (n, 2)))
    window = rng.uniform(0.0, 5.0, (7, 3, 20, n, 2))  # (..., W, n, dim)
    d = metrics.pair_distances(window)[..., np.triu(f.adjacency)]  # (..., W, pairs)
    want = ((d.max(axis=-2) - d.min(axis=-2)) / 2.0).max(axis=-1)
    got = metrics.oscillation_amplitude(window, f)
    assert got.shape == (7, 3)
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_the_compiled_window_statistics_are_the_numpy_ones_bit_for_bit(dim, monkeypatch):
    """Large windows run compiled (newtonform._window_stats), small ones in NumPy: the same bits."""
    rng = np.random.default_rng(dim)
    f = nf.Formation.from_points(rng.uniform(0.0, 5.0, (5, dim)))
    window = rng.normal(size=(4, 150, 41, 5, dim)) * 0.01 + rng.uniform(0.0, 5.0, (4, 150, 1, 5, dim))
    window[1, 7, 3, 2, 0] = np.nan  # propagates like numpy.maximum
    assert window.size // dim >= metrics._COMPILED_WINDOW
    status = rng.choice(["stalled", "converged", "failed"], (4, 150))
    lam = rng.uniform(1e-4, 1e-2, (4, 150))
    osc = metrics.oscillation_amplitude(window, f)
    classes = metrics.failure_classes(status, window, 40, lam)
    monkeypatch.setattr(metrics, "_COMPILED_WINDOW", 10**15)
    np.testing.assert_array_equal(osc, metrics.oscillation_amplitude(window, f))
    assert np.isnan(osc[1, 7]) and np.isfinite(np.delete(osc.ravel(), 157)).all()
    assert (classes == metrics.failure_classes(status, window, 40, lam)).all()
    d = metrics.pair_distances(window)[..., np.triu(f.adjacency)]
    want = ((d.max(axis=-2) - d.min(axis=-2)) / 2.0).max(axis=-1)
    np.testing.assert_array_equal(osc, want)
