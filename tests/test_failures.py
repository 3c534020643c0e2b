"""Why a run fails (failure_class), steps to 1e-6 and the alignment columns of the results."""

import numpy as np
import pytest

import newtonform as nf
from newtonform import metrics
from newtonform.alignment import physical_limit

TRI = nf.get_formation("paper-triangle")
PAR = nf.get_formation("paper-parallelogram")


def _window(kind, n=6, span=100, lam=0.01, rng=None):
    """Synthetic final windows ``(span + 1, n, 2)`` of the three stalled kinds."""
    rng = np.random.default_rng(0) if rng is None else rng
    base = rng.uniform(0, 10, size=(n, 2))
    k = np.arange(span + 1)[:, None, None]
    if kind == "chatter":  # a stopped configuration jittering by lambda
        return base + lam * ((k % 2) - 0.5) * np.array([1.0, 0.0])
    if kind == "swing":  # back and forth with amplitude 0.5, ends near where it started
        return base + 0.5 * np.sin(2 * np.pi * k / span * 2) * np.array([1.0, 0.0])
    if kind == "drift":  # moving one way at half speed
        return base + 0.5 * lam * k * np.array([0.0, 1.0])
    raise AssertionError(kind)


def test_stalled_runs_split_by_their_motion_and_other_statuses_map_one_to_one():
    wins = np.stack([_window("chatter"), _window("swing"), _window("drift")] + [_window("chatter")] * 4)
    status = ["stalled", "stalled", "stalled", "converged", "not_converged", "deadlock", "failed"]
    got = metrics.failure_classes(status, wins, 100, 0.01)
    assert got.tolist() == [
        "local-minimum",
        "oscillation",
        "drift",
        "none",
        "still-moving",
        "deadlock",
        "failed",
    ]
    assert set(got) <= set(metrics.FAILURE_CLASSES)
    # the thresholds scale with the window and lambda: the same chatter at lambda 100x smaller is motion
    assert metrics.failure_classes("stalled", _window("chatter", lam=0.01), 100, 0.0001) != "local-minimum"


def test_final_window_prefers_the_tail_and_falls_back_to_the_records():
    pos = np.arange(11 * 2 * 1, dtype=float).reshape(11, 2, 1)
    w, span = metrics.final_window(np.arange(11), pos, 10, 4)
    assert span == 4 and np.array_equal(w, pos[6:])
    w, span = metrics.final_window(np.array([0, 3, 6, 9, 10]), pos[[0, 3, 6, 9, 10]], 10, 5)
    assert span == 7 and np.array_equal(w, pos[[3, 6, 9, 10]])  # from the last record at or before step 5
    tail = pos[-3:]
    w, span = metrics.final_window(np.array([0, 10]), pos[[0, 10]], 10, 4, tail_positions=tail)
    assert span == 2 and np.array_equal(w, tail)


def test_the_classes_do_not_depend_on_how_the_run_was_recorded():
    """Full records (as simulate keeps them) and the tail only (as sweeps keep them) agree."""
    x0 = nf.random_initial_positions(TRI, n_trials=16, rng=12345)
    kw = dict(n_steps=1200, method="newton-pairwise")
    full = metrics.batch_metrics(nf.simulate_batch(TRI, x0, record_every=1, **kw))
    tail = metrics.batch_metrics(nf.simulate_batch(TRI, x0, record_every=None, tail=100, **kw))
    assert full["failure_class"].tolist() == tail["failure_class"].tolist()
    assert {"none"} < set(full["failure_class"])  # some fail: the paper's method converges only locally
    for k in ("physical_limit", "procrustes_residual", "procrustes_residual_reflected", "mirrored"):
        np.testing.assert_array_equal(full[k], tail[k])


def test_a_distance_law_on_the_parallelogram_stalls_in_a_local_minimum_at_error_one():
    """gradient-distance stalls with max error 1.000 on the parallelogram (research/robust_law/REPORT.md)."""
    x0 = nf.random_initial_positions(PAR, n_trials=12, rng=12345)
    b = nf.simulate_batch(PAR, x0, n_steps=1500, method="gradient-distance", record_every=None, tail=100)
    m = metrics.batch_metrics(b)
    stuck = m["failure_class"] == "local-minimum"
    assert stuck.any()
    assert set(m["failure_class"][~stuck]) == {"none"}
    np.testing.assert_allclose(m["final_max_error"][stuck], 1.0, atol=0.02)
    # the same runs, by the definition: nearly no net motion over the last window
    reach = np.linalg.norm(b.tail_positions - b.tail_positions[:, :1], axis=-1).max(axis=(1, 2))
    assert np.all(reach[stuck] < metrics.MOTION_FRACTION * 100 * 0.01)


def test_fine_convergence_step_and_steps_over_limit_against_independent_loops():
    x0 = nf.random_initial_positions(TRI, n_trials=4, rng=2)
    b = nf.simulate_batch(TRI, x0, n_steps=900, method="gradient-squared", record_every=None, tail=100)
    m = metrics.batch_metrics(b)
    for t in range(4):
        e = b.max_error[t]
        fine = next((k for k in range(len(e)) if (e[k:] < 1e-6).all()), -1)
        assert m["fine_convergence_step"][t] == fine
    assert (m["fine_convergence_step"] > m["convergence_step"]).all()
    limit = physical_limit(x0, TRI.template, 0.01)  # to 1e-4 steps; the column to LIMIT_STEP_TOL
    assert np.all(m["physical_limit"] >= limit - 1e-4) and np.all(m["physical_limit"] <= limit + 0.01)
    np.testing.assert_allclose(m["steps_over_limit"], m["convergence_step"] / m["physical_limit"])
    assert (m["steps_over_limit"] > 1.0).all()  # gradient-squared: about 1.15 (research/robust_law/REPORT.md)
    np.testing.assert_allclose(m["procrustes_residual_reflected"], m["shape_error"], rtol=1e-12)


def test_a_trajectory_reports_the_same_columns_as_its_batch():
    x0 = nf.random_initial_positions(TRI, n_trials=2, rng=5)
    b = nf.simulate_batch(TRI, x0, n_steps=700)
    bm = metrics.batch_metrics(b)
    for t in range(2):
        tm = metrics.trajectory_metrics(b.trajectory(t))
        s = b.trajectory(t).summary()
        for k in ("failure_class", "fine_convergence_step", "physical_limit", "mirrored", "steps_over_limit"):
            want = bm[k][t]
            assert tm[k] == s[k] or (np.isnan(want) and np.isnan(tm[k]))
            assert tm[k] == want or (np.isnan(want) and np.isnan(tm[k]))
        assert isinstance(tm["failure_class"], str) and isinstance(tm["mirrored"], bool)


def test_steps_over_limit_is_nan_without_convergence_and_the_limit_nan_beyond_3d():
    x = np.random.default_rng(0).uniform(0, 3, size=(2, 5, 4))
    m = metrics.alignment_columns(x, x, np.eye(5, 4), 0.01, np.array([10, -1]))
    assert np.isnan(m["physical_limit"]).all() and np.isnan(m["steps_over_limit"]).all()
    m = metrics.alignment_columns(
        TRI.template[None] * 2, TRI.template[None], TRI.template, 0.01, np.array([-1])
    )
    assert m["physical_limit"][0] > 0 and np.isnan(m["steps_over_limit"][0])
    short = metrics.batch_metrics(nf.simulate_batch(TRI, TRI.template[None] * 2, n_steps=3))
    assert short["failure_class"].tolist() == ["still-moving"]  # 3 steps: shorter than the window


def _results_table():
    from newtonform.sweep.results import rows_from_batch

    x0 = nf.random_initial_positions(TRI, n_trials=12, rng=12345)
    frames = []
    for method in ("newton-pairwise", "gradient-squared"):
        b = nf.simulate_batch(TRI, x0, n_steps=1200, method=method, record_every=None, tail=100)
        params = {"method": method, "formation": TRI.name, "step_size": 0.01, "box": 10.0}
        params |= {"n_steps": 1200, "tolerance": b.tolerance}
        frames.append(rows_from_batch(b, params, np.arange(12), [f"s/t{t}" for t in range(12)]))
    import pandas as pd

    return pd.concat(frames, ignore_index=True)


def test_the_summary_counts_failure_classes_and_the_report_tables_them(tmp_path):
    from newtonform.sweep.report import write_report
    from newtonform.sweep.summary import FAILURE_COUNT_COLUMNS, method_labels, summarize

    df = _results_table()
    s = summarize(df).set_index("method")
    for method, g in df.groupby(method_labels(df)):
        counts = g["failure_class"].value_counts()
        for col, cls in FAILURE_COUNT_COLUMNS.items():
            assert s.loc[method, col] == counts.get(cls, 0)
        assert s.loc[method, "mirrored_share"] == pytest.approx(g["mirrored"].astype(bool).mean())
        conv = g["converged"].astype(bool)
        assert s.loc[method, "steps_over_limit_median"] == pytest.approx(
            np.median(g.loc[conv, "convergence_step"] / g.loc[conv, "physical_limit"])
        )
        assert s.loc[method, "physical_limit_median"] == pytest.approx(np.median(g["physical_limit"]))
    paper = "newton-pairwise/error"
    assert s.loc[paper, "n"] > s.loc[paper, "successes"]  # some failures to count
    text = write_report(df, tmp_path, n_failed_examples=0).read_text()
    assert "## Why trials failed" in text and "## Against the physical limit" in text
    section = text.split("## Why trials failed")[1].split("## ")[0]
    row = next(ln for ln in section.splitlines() if ln.startswith(f"| paper-triangle | {paper} | 12 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    np_row = s.loc[paper]
    assert cells[3] == str(12 - np_row["successes"])
    assert cells[4:9] == [str(np_row[c]) for c in FAILURE_COUNT_COLUMNS]


def _classes_from_whole_arrays(status, wp, span, lam):
    """failure_classes written with whole-window NumPy arrays (its definition, term by term)."""
    moves = np.sqrt((np.diff(wp, axis=-3) ** 2).sum(axis=-1))
    path = moves.sum(axis=-2).max(axis=-1)
    away = np.sqrt(((wp - wp[..., :1, :, :]) ** 2).sum(axis=-1))
    reach, net = away.max(axis=(-2, -1)), away[..., -1, :].max(axis=-1)
    thr = metrics.MOTION_FRACTION * span * np.asarray(lam)
    stalled = np.where(
        reach < thr,
        "local-minimum",
        np.where(net < metrics.OSCILLATION_NET_FRACTION * path, "oscillation", "drift"),
    )
    named = {"converged": "none", "not_converged": "still-moving", "deadlock": "deadlock", "failed": "failed"}
    return [str(stalled[i]) if s == "stalled" else named[s] for i, s in enumerate(status)]


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_the_classes_equal_the_whole_array_formula_at_its_thresholds(dim):
    rng = np.random.default_rng(dim)
    n_trials, span, n = 400, 30, 5
    lam = rng.uniform(0.001, 0.02, n_trials)
    # motions scaled around the thresholds, so that many trials sit near a boundary
    scale = lam * span * metrics.MOTION_FRACTION * rng.choice([0.3, 0.9, 1.0, 1.1, 3.0], n_trials)
    steps = rng.normal(size=(n_trials, span, n, dim)) * scale[:, None, None, None] / np.sqrt(span)
    drift = rng.choice([0.0, 1.0], n_trials)[:, None, None, None] * scale[:, None, None, None] / span
    wp = rng.uniform(0, 10, (n_trials, 1, n, dim)) + np.concatenate(
        [np.zeros((n_trials, 1, n, dim)), np.cumsum(steps + drift, axis=1)], axis=1
    )
    status = rng.choice(["stalled"] * 4 + ["converged", "not_converged", "deadlock", "failed"], n_trials)
    got = metrics.failure_classes(status, wp, span, lam)
    assert got.tolist() == _classes_from_whole_arrays(status.tolist(), wp, span, lam)
    assert {"local-minimum", "oscillation", "drift"} <= set(got.tolist())


def test_norms_over_the_last_axis_are_numpys_bit_for_bit():
    rng = np.random.default_rng(3)
    for dim in range(0, 11):
        d = rng.normal(size=(50, 7, dim)) * 10.0 ** rng.integers(-8, 8, size=(50, 7, 1))
        np.testing.assert_array_equal(metrics._norms(d), np.sqrt((d**2).sum(axis=-1)))


def test_an_unknown_status_is_named():
    with pytest.raises(nf.InputError, match="'lost'"):
        metrics.failure_classes(["converged", "lost"], np.zeros((2, 3, 2, 2)), 2, 0.01)


@pytest.mark.parametrize("n_trials", [3, 4000])  # NumPy, and compiled for the large batch
@pytest.mark.parametrize("m, n", [(1, 2), (2, 1), (5, 1), (5, 4)])
def test_short_windows_one_robot_and_nan_positions_follow_the_formula(n_trials, m, n):
    rng = np.random.default_rng(m * 10 + n)
    wp = rng.normal(size=(n_trials, m, n, 2))
    wp[0, 0, 0, 0] = np.nan
    wp[1, m - 1, 0, 1] = np.nan
    status = np.array(["stalled"] * n_trials, dtype=object)
    lam = rng.uniform(1e-4, 1e-1, n_trials)
    got = metrics.failure_classes(status, wp, max(m - 1, 1), lam)
    assert got.tolist() == _classes_from_whole_arrays(status.tolist(), wp, max(m - 1, 1), lam)
