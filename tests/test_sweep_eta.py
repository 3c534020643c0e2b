"""The sweep's remaining-time estimate (newtonform.sweep.eta), against synthetic schedules."""

import pytest

from newtonform.sweep.eta import SweepClock, chunk_work, remaining_seconds


def test_each_kind_runs_at_its_own_speed():
    # compiled: 100 work in 1 s; numpy: 10 work in 5 s; left: 300 compiled, 20 numpy
    eta = remaining_seconds(
        {"compiled": (100.0, 1.0), "numpy": (10.0, 5.0)}, {"compiled": 300.0, "numpy": 20.0}
    )
    assert eta == pytest.approx(300 / 100 + 20 / 2)
    # two chunks at once halve it
    eta2 = remaining_seconds(
        {"compiled": (100.0, 1.0), "numpy": (10.0, 5.0)}, {"compiled": 300.0, "numpy": 20.0}, parallel=2
    )
    assert eta2 == pytest.approx(eta / 2)
    assert remaining_seconds({}, {"numpy": 5.0}) is None  # nothing known yet


def test_work_counts_pair_updates():
    assert chunk_work(5, 1400, 6) == 5 * 1400 * 36
    assert chunk_work(5, 0, 6) == 5 * 36  # a sweep of 0 steps still costs something


def _schedule(costs):
    """Sequential chunks: (name, kind, work, seconds); their finish times from 0."""
    t, out = 0.0, []
    for name, kind, work, seconds in costs:
        t += seconds
        out.append((name, kind, work, seconds, t))
    return out


def test_the_estimate_moves_while_a_slow_cell_runs_after_fast_ones():
    # four fast compiled chunks (1 s each), then three NumPy chunks of the same work that
    # take 40 s each: the case where a trials-per-second estimate stops at a few seconds
    costs = [(f"c{i}", "compiled", 10.0, 1.0) for i in range(4)] + [
        (f"n{i}", "numpy", 10.0, 40.0) for i in range(3)
    ]
    sched = _schedule(costs)
    clock = SweepClock({name: (kind, work) for name, kind, work, _, _ in sched}, 1, 0.0)
    for name, _, _, seconds, t in sched[:4]:
        clock.finished(name, seconds, t)
    t4 = sched[3][4]
    true_left = sum(s for *_, s, _ in sched[4:])  # 120 s of NumPy chunks to go at t4
    trials_rate_guess = 3 * (t4 / 4)  # 3 s: what a rate of the finished chunks says
    first = clock.remaining(t4)
    assert first == pytest.approx(trials_rate_guess)  # nothing is known of the NumPy speed yet
    # while the first NumPy chunk runs, the estimate grows with the time it has run:
    # after s seconds without a finish, the NumPy chunks take at least s each
    later = [clock.remaining(t4 + s) for s in (5.0, 20.0, 39.0)]
    assert later[0] < later[1] < later[2]
    assert later[2] == pytest.approx(3 * 39.0)  # a lower bound of the true 120 s, and close
    assert later[2] <= true_left
    # once it finishes, the NumPy speed is measured: the estimate is the true time left
    name, _, _, seconds, t = sched[4]
    clock.finished(name, seconds, t)
    assert clock.remaining(t) == pytest.approx(sum(s for *_, s, _ in sched[5:]))


def test_a_chunk_without_its_run_time_counts_the_time_since_the_last_finish():
    clock = SweepClock({"a": ("compiled", 10.0), "b": ("compiled", 10.0)}, 2, 0.0)
    clock.finished("a", None, 4.0)  # two at once: 4 s since the start stand for 8 s of one chunk
    assert clock.remaining(4.0) == pytest.approx(10.0 / (10.0 / 8.0) / 2)


def test_the_task_time_reaches_the_sweep_but_not_the_results(tmp_path):
    import pyarrow.parquet as pq

    from newtonform.sweep.run import CHUNK_SECONDS, SweepSpec, _chunk_task, run_sweep

    spec = SweepSpec(
        methods="gradient-squared", formations="paper-triangle", trials=2, chunk_size=2, n_steps=5
    )
    table = _chunk_task(spec, spec.chunks()[0], None)
    assert table.attrs[CHUNK_SECONDS] > 0
    path = run_sweep(spec, tmp_path / "res", workers=0, progress=False)
    (chunk,) = path.glob("*.parquet")
    meta = pq.read_schema(chunk).metadata or {}
    assert not any(CHUNK_SECONDS.encode() in v for v in meta.values())
