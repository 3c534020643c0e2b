"""Sweeps through the Python API: spec, seeds, determinism across schedulers, resume, refusal.

The multi-process tests (local clusters, a real ``dask scheduler`` and
``dask worker`` on 127.0.0.1) keep sweeps tiny: Dask startup dominates.
"""

import functools
import json
import operator
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import newtonform as nf
from newtonform.sweep.results import RESULT_COLUMNS
from newtonform.sweep.run import (
    ResultsDirectoryError,
    SpecError,
    SweepError,
    SweepSpec,
    initial_positions,
    load_results,
    run_sweep,
    run_trials,
    seed_key,
    sweep_status,
)
from newtonform.sweep.store import LOCK, MANIFEST, limit_numba_threads

#: 3 method cells (newton-pairwise x 2 weightings, gradient-squared) x 2 step sizes = 6 cells
#: of 10 trials in chunks of 4: 18 chunks.
SMALL = dict(
    methods=("newton-pairwise", "gradient-squared"),
    grid={"weighting": ("error", "inverse")},
    formations=("paper-triangle",),
    step_sizes=(0.01, 0.05),
    trials=10,
    n_steps=60,
    chunk_size=4,
    seed=7,
    oscillation_window=20,
)

#: The same sweep as command-line options.
SMALL_ARGS = [
    "sweep",
    "--methods",
    "newton-pairwise,gradient-squared",
    "--weighting",
    "error,inverse",
    "--formations",
    "paper-triangle",
    "--step-sizes",
    "0.01,0.05",
    "--trials",
    "10",
    "--steps",
    "60",
    "--chunk-size",
    "4",
    "--seed",
    "7",
    "--oscillation-window",
    "20",
    "--step-rule",
    "fixed",
    "--tolerance",
    "0.05",
]


def comparable(df: pd.DataFrame) -> pd.DataFrame:
    """Rows in (method, weighting, formation, step_size, box, trial) order, arrays as tuples."""
    keys = ["method", "weighting", "formation", "step_size", "box", "trial"]
    df = df.drop(columns=["cell"]).sort_values(keys, kind="stable").reset_index(drop=True)
    return df.assign(final_positions=df["final_positions"].map(lambda a: tuple(map(float, a))))


def assert_same_rows(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(comparable(a), comparable(b), check_exact=True)


@pytest.fixture(scope="module")
def small_spec():
    return SweepSpec(**SMALL)


@pytest.fixture(scope="module")
def reference(small_spec, tmp_path_factory):
    """The small sweep run in-process (no Dask): the rows every other run must reproduce."""
    path = run_sweep(small_spec, tmp_path_factory.mktemp("ref") / "res", workers=0, progress=False)
    return load_results(path)


def dask_exe() -> str:
    exe = Path(sys.executable).with_name("dask")
    return str(exe) if exe.exists() else shutil.which("dask")


def _stop(procs) -> None:
    """Terminate processes this test started (and their children), by pid."""
    import psutil

    family = []
    for p in procs:
        try:
            family += psutil.Process(p.pid).children(recursive=True)
        except psutil.NoSuchProcess:
            pass
    for p in reversed(procs):
        if p.poll() is None:
            p.terminate()
    for p in reversed(procs):
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    _, alive = psutil.wait_procs(family, timeout=10)
    for child in alive:
        child.kill()


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A real ``dask scheduler`` and a ``dask worker`` (2 processes) on 127.0.0.1."""
    from distributed import Client

    d = tmp_path_factory.mktemp("dask")
    sched_file = d / "scheduler.json"
    procs, logs = [], []

    def start(name, *args):
        logs.append(open(d / f"{name}.log", "wb"))  # noqa: SIM115 - closed in finally
        procs.append(
            subprocess.Popen([dask_exe(), name, *args], stdout=logs[-1], stderr=subprocess.STDOUT, cwd=d)
        )

    try:
        start(
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--scheduler-file",
            str(sched_file),
        )
        deadline = time.monotonic() + 60
        while not sched_file.exists():
            assert procs[0].poll() is None, (d / "scheduler.log").read_text()
            assert time.monotonic() < deadline, "dask scheduler did not start"
            time.sleep(0.05)
        start(
            "worker",
            "--scheduler-file",
            str(sched_file),
            "--nworkers",
            "2",
            "--nthreads",
            "1",
            "--no-dashboard",
            "--host",
            "127.0.0.1",
        )
        address = json.loads(sched_file.read_text())["address"]
        with Client(address, set_as_default=False) as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        _stop(procs)
        for fh in logs:
            fh.close()


# -- the spec -------------------------------------------------------------------------
def test_spec_normalizes_and_orders_cells():
    spec = SweepSpec(
        methods=["newton-pairwise", "consensus"],
        grid={"weighting": ["error", "sum"]},
        formations="paper-triangle",
        step_sizes=0.02,
        boxes=[5, 10],
        trials=3,
    )
    assert spec.methods == ("newton-pairwise", "consensus")
    assert spec.formations == ("paper-triangle",) and spec.step_sizes == (0.02,)
    assert spec.boxes == (5.0, 10.0)
    cells = [(c.box, c.method, c.options.get("weighting", "")) for c in spec.cells()]
    # the weighting is crossed with newton-pairwise only; consensus appears once per box
    assert cells == [
        (5.0, "newton-pairwise", "error"),
        (5.0, "newton-pairwise", "sum"),
        (5.0, "consensus", ""),
        (10.0, "newton-pairwise", "error"),
        (10.0, "newton-pairwise", "sum"),
        (10.0, "consensus", ""),
    ]
    assert [c.index for c in spec.cells()] == list(range(6))
    assert spec.n_trials_total == 18


def test_family_sizes_expand():
    spec = SweepSpec(methods="consensus", formations=["paper-triangle", "polygon-N"], sizes=[4, 6])
    assert spec.formation_names == ("paper-triangle", "polygon-4", "polygon-6")
    assert [f.n_robots for f in spec.formation_objects()] == [6, 4, 6]
    grid = SweepSpec(methods="consensus", formations="grid-RxC", sizes=["2x3", "3x3"])
    assert grid.formation_names == ("grid-2x3", "grid-3x3")


@pytest.mark.parametrize(
    ("changes", "key", "fragment"),
    [
        ({"methods": ["newton-foo"]}, "methods", "unknown value 'newton-foo'"),
        ({"methods": []}, "methods", "at least one"),
        ({"methods": ["consensus", "consensus"]}, "methods", "'consensus' twice"),
        ({"grid": {"weighting": ["squared"]}}, "weighting", "one of 'error', 'inverse', 'sum'"),
        ({"methods": ["consensus"], "grid": {"weighting": ["sum"]}}, "weighting", "newton-pairwise"),
        ({"grid": {"noise_std": [-1]}}, "noise_std", "Got -1"),
        ({"grid": {"loss_prob": [1.5]}}, "loss_prob", "in [0, 1]"),
        ({"grid": {"step_rule": ["halving"]}}, "step_rule", "unknown value 'halving'"),
        ({"grid": {"speed": [1]}}, "speed", "no axis 'speed'"),
        ({"formations": ["paper-square"]}, "formations", "unknown formation 'paper-square'"),
        ({"formations": ["polygon-N"]}, "sizes", "give its sizes"),
        ({"sizes": [4]}, "sizes", "family patterns"),
        ({"formations": ["polygon-N"], "sizes": [0]}, "sizes", "positive ints"),
        ({"formations": ["polygon-N", "polygon-4"], "sizes": [4]}, "formations", "twice"),
        ({"step_sizes": [0.01, -0.1]}, "step_sizes", "Got -0.1"),
        ({"boxes": [0]}, "boxes", "in (0, 1e+30]"),
        ({"trials": 0}, "trials", "Got 0"),
        ({"trials": 2.5}, "trials", "must be an int"),
        ({"n_steps": 0}, "n_steps", "Got 0"),
        ({"tolerance": 0.0}, "tolerance", "Got 0.0"),
        ({"seed": -1}, "seed", "Got -1"),
        ({"chunk_size": 0}, "chunk_size", "Got 0"),
        ({"oscillation_window": 0}, "oscillation_window", "Got 0"),
    ],
)
def test_spec_rejects_bad_fields(changes, key, fragment):
    with pytest.raises(SpecError) as err:
        SweepSpec(**{**SMALL, **changes})
    assert err.value.key == key
    assert fragment in str(err.value)
    assert isinstance(err.value, ValueError)


def test_from_yaml_equals_constructor(tmp_path):
    path = tmp_path / "sweep.yaml"
    path.write_text(
        "methods: [newton-pairwise, gradient-squared]\n"
        "weighting: [error, inverse]\n"
        "formations: paper-triangle\n"
        "step_sizes: [1e-2, 0.05]\n"  # PyYAML reads 1e-2 as a string
        "trials: 10\nn_steps: 60\nchunk_size: 4\nseed: 7\noscillation_window: 20\n"
    )
    assert SweepSpec.from_yaml(path) == SweepSpec(**SMALL)


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        (
            "methods: [consensus]\nformations: [paper-triangle]\nstepz: 10\n",
            ["unknown key 'stepz'", "the nearest valid key is 'steps'", "n_steps"],
        ),
        ("methods: [consensus]\nformations: [paper-triangle]\ntrials: -3\n", ["key 'trials'", "Got -3"]),
        ("methods: [consensus]\nformations: [paper-triangle]\nboxes: [ten]\n", ["key 'boxes'", "'ten'"]),
        ("methods: [consensus]\n", ["missing key 'formations'"]),
        ("- consensus\n- paper-triangle\n", ["must be a mapping"]),
        ("methods: [consensus\n", ["not valid YAML"]),
    ],
)
def test_from_yaml_errors_name_file_and_key(tmp_path, text, fragments):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(nf.InputError) as err:
        SweepSpec.from_yaml(path)
    msg = str(err.value)
    assert msg.startswith(str(path)), msg
    for fragment in fragments:
        assert fragment in msg


def test_spec_survives_json_round_trip(small_spec):
    assert SweepSpec.from_dict(json.loads(json.dumps(small_spec.to_dict()))) == small_spec


# -- seeds ----------------------------------------------------------------------------
def test_seed_scheme_is_the_documented_spawn_tree():
    spec = SweepSpec(
        methods="consensus", formations=["paper-triangle", "polygon-N"], sizes=[5], seed=11, trials=8
    )
    f = spec.formation_objects()[1]
    nested = np.random.SeedSequence(11).spawn(2)[1].spawn(8)[5]
    want = np.random.default_rng(nested).uniform(0.0, 10.0, size=(f.n_robots, f.dim))
    np.testing.assert_array_equal(initial_positions(spec, 1, 10.0, [5])[0], want)
    assert seed_key(spec, 1, 5) == "11/f1/t5"


def test_boxes_scale_the_same_start_and_trials_differ():
    spec = SweepSpec(methods="consensus", formations="paper-triangle", seed=3)
    x10 = initial_positions(spec, 0, 10.0, range(4))
    x5 = initial_positions(spec, 0, 5.0, range(4))
    np.testing.assert_array_equal(x5, x10 / 2)  # scaling by a power of two is exact
    assert not np.allclose(x10[0], x10[1])
    assert x10.min() >= 0.0 and x10.max() <= 10.0


def test_trial_rows_do_not_depend_on_trial_count_or_grid(reference, small_spec):
    fewer = SweepSpec(**{**SMALL, "trials": 4, "step_sizes": (0.05,), "grid": {"weighting": ("inverse",)}})
    rows = pd.concat([run_trials(fewer, c, range(4)) for c in fewer.cells()])
    ref = reference[
        (reference.trial < 4) & (reference.step_size == 0.05) & (reference.weighting.fillna("") != "error")
    ]
    assert_same_rows(rows, ref)


def test_every_method_starts_trial_from_the_same_positions(reference):
    # common random numbers: a trial's seed key is the same in every cell ...
    keys = reference.groupby("trial")["seed_key"].nunique()
    assert (keys == 1).all()
    # ... and one step of length lambda from those starts is all that separates the methods
    spec = SweepSpec(**{**SMALL, "n_steps": 1, "step_sizes": (0.01,)})
    x0 = initial_positions(spec, 0, 10.0, [3]).reshape(-1)
    for cell in spec.cells():
        moved = np.asarray(run_trials(spec, cell, [3])["final_positions"].iloc[0]) - x0
        assert np.all(np.linalg.norm(moved.reshape(-1, 2), axis=1) <= 0.01 + 1e-12)


def test_numba_thread_limit_is_per_thread():
    numba = pytest.importorskip("numba")
    seen = []

    def work():
        limit_numba_threads(1)
        seen.append(numba.get_num_threads())

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert seen == [1]


# -- results, determinism -------------------------------------------------------------
def test_results_table_is_one_row_per_trial(reference, small_spec, tmp_path):
    assert list(reference.columns) == list(RESULT_COLUMNS)
    assert len(reference) == small_spec.n_trials_total == 60
    per_cell = reference.groupby(["method", "weighting", "step_size"], dropna=False)["trial"]
    assert (per_cell.apply(lambda t: sorted(t) == list(range(10)))).all()
    assert set(zip(reference.method, reference.weighting.fillna(""), strict=True)) == {
        ("newton-pairwise", "error"),
        ("newton-pairwise", "inverse"),
        ("gradient-squared", ""),
    }
    assert reference["converged"].dtype == bool
    assert (reference.seed_key == [f"7/f0/t{t}" for t in reference.trial]).all()


def test_plain_read_parquet_reads_the_directory(small_spec, tmp_path):
    path = run_sweep(small_spec, tmp_path / "res", workers=0, progress=False)
    assert sorted(os.listdir(path))[:2] == [MANIFEST, LOCK]
    df = pd.read_parquet(path)
    for col in (
        "method",
        "weighting",
        "formation",
        "trial",
        "converged",
        "convergence_step",
        "final_max_error",
        "min_distance",
        "path_length_mean",
    ):
        assert col in df.columns
    assert_same_rows(df, load_results(path))
    status = sweep_status(path)
    assert status.complete and status.done_trials == 60 and status.total_chunks == 18


def test_a_trial_run_alone_gives_its_row(reference, small_spec):
    alone = pd.concat(
        [run_trials(small_spec, cell, [t]) for cell in small_spec.cells() for t in range(small_spec.trials)]
    )
    assert_same_rows(alone, reference)


@pytest.mark.slow
@pytest.mark.parametrize(("workers", "chunk_size"), [(1, 10), (2, 3)])
def test_local_cluster_rows_equal_in_process_rows(reference, tmp_path, workers, chunk_size):
    spec = SweepSpec(**{**SMALL, "chunk_size": chunk_size})
    path = run_sweep(spec, tmp_path / "res", workers=workers, progress=False, executor="processes")
    assert_same_rows(load_results(path), reference)


def test_threaded_executor_rows_equal_in_process_rows(reference, tmp_path):
    import numba

    before = numba.get_num_threads()
    spec = SweepSpec(**{**SMALL, "chunk_size": 3})
    path = run_sweep(spec, tmp_path / "res", workers=2, progress=False, executor="threads")
    assert_same_rows(load_results(path), reference)
    assert numba.get_num_threads() == before  # the process's setting is given back


def test_auto_executor_takes_threads_only_when_every_cell_is_compiled():
    from newtonform.sweep.run import all_compiled

    assert all_compiled(SweepSpec(**SMALL))
    # newton-single runs in NumPy: its cells hold the interpreter's lock, so processes pay
    assert not all_compiled(SweepSpec(**{**SMALL, "methods": ("newton-pairwise", "newton-single")}))


def test_run_chunks_threads_gives_each_task_the_cores_asked_for():
    from newtonform.sweep.store import run_chunks

    seen = []
    run_chunks(lambda c, n: (c, n), [1, 2], lambda c, r: seen.append(r), workers=2, threads=True)
    assert seen == [(1, 2), (2, 2)]


def test_unknown_executor_is_refused(small_spec, tmp_path):
    with pytest.raises(nf.InputError, match="executor.*auto, threads, processes.*'fork'"):
        run_sweep(small_spec, tmp_path / "res", executor="fork", progress=False)
    assert not (tmp_path / "res").exists()


@pytest.mark.slow
def test_external_dask_scheduler_and_workers(reference, small_spec, dask_cluster, tmp_path):
    path = run_sweep(small_spec, tmp_path / "res", scheduler=dask_cluster, progress=False)
    assert_same_rows(load_results(path), reference)
    assert_same_rows(pd.read_parquet(path), reference)


@pytest.mark.slow
def test_cli_through_external_dask_scheduler(reference, dask_cluster, tmp_path, capsys):
    from newtonform.cli import main

    res = tmp_path / "res"
    assert main([*SMALL_ARGS, "--results", str(res), "--scheduler", dask_cluster]) == 0
    assert "60 run now, 0 already there" in capsys.readouterr().out
    assert_same_rows(pd.read_parquet(res), reference)


@pytest.mark.slow
def test_task_errors_on_workers(dask_cluster):
    from newtonform._validation import check_int
    from newtonform.sweep.store import run_chunks

    got = []
    # a bug in a task (TypeError) becomes a SweepError naming the chunk ...
    with pytest.raises(SweepError, match="'x' failed on a Dask worker: TypeError"):
        run_chunks(operator.truediv, ["x"], lambda c, r: got.append(r), scheduler=dask_cluster)
    # ... bad input (a NewtonformError) keeps its type and message
    with pytest.raises(nf.InputError, match="must be an int"):
        run_chunks(
            functools.partial(check_int, where="test"), ["y"], lambda c, r: None, scheduler=dask_cluster
        )
    run_chunks(operator.truediv, [6, 3], lambda c, r: got.append((c, r)), scheduler=dask_cluster)
    assert sorted(got) == [(3, 3.0), (6, 6.0)]  # numba_threads is 1 on an external cluster


def test_unreachable_scheduler_is_a_sweep_error(small_spec, tmp_path):
    import dask

    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        with pytest.raises(SweepError, match="cannot connect to the Dask scheduler"):
            run_sweep(small_spec, tmp_path / "res", scheduler="tcp://127.0.0.1:9", progress=False)
    assert not (tmp_path / "res").exists()  # nothing was written, nothing is left behind


def test_progress_bar_counts_trials_with_eta(small_spec, tmp_path, capsys):
    run_sweep(small_spec, tmp_path / "res", workers=0, progress=True)
    err = capsys.readouterr().err
    assert "60/60" in err and "trial/s" in err
    import re

    # the time so far, and the time to go of newtonform.sweep.eta
    assert re.search(r"\d+/60 \[\d\d:\d\d,\s+[\d.]+ ?trial/s, remaining \d\d:\d\d\]", err), err


# -- resume and refusal ---------------------------------------------------------------
def test_resume_writes_only_missing_chunks(reference, small_spec, tmp_path):
    res = tmp_path / "res"
    run_sweep(small_spec, res, workers=0, progress=False)
    names = sorted(p.name for p in res.glob("*.parquet"))
    kept = {n: (res / n).stat() for n in names[::2]}
    for n in names[1::2]:
        (res / n).unlink()
    stale = res / f".{names[1]}.4242.tmp"
    stale.write_bytes(b"half a parquet file")  # what a killed writer leaves
    assert sweep_status(res).done_chunks == len(kept)
    run_sweep(small_spec, res, workers=0, progress=False)
    assert not stale.exists()
    for n, st in kept.items():  # untouched
        assert (res / n).stat().st_ino == st.st_ino and (res / n).stat().st_mtime_ns == st.st_mtime_ns
    assert_same_rows(load_results(res), reference)


def test_different_sweep_is_refused(small_spec, tmp_path):
    res = tmp_path / "res"
    run_sweep(small_spec, res, workers=0, progress=False)
    before = {p.name: p.read_bytes() for p in res.iterdir()}
    other = small_spec.replace(trials=12, methods=("newton-pairwise",))
    with pytest.raises(ResultsDirectoryError) as err:
        run_sweep(other, res, workers=0, progress=False)
    msg = str(err.value)
    assert str(res) in msg and "trials: 10 there, 12 here" in msg and "methods:" in msg
    assert "seed" not in msg  # only the fields that differ
    assert {p.name: p.read_bytes() for p in res.iterdir()} == before


def test_changed_chunk_size_is_refused_too(small_spec, tmp_path):
    res = tmp_path / "res"
    run_sweep(small_spec, res, workers=0, progress=False)
    with pytest.raises(ResultsDirectoryError, match="chunk_size: 4 there, 5 here"):
        run_sweep(small_spec.replace(chunk_size=5), res, workers=0, progress=False)


def test_foreign_directory_is_refused(small_spec, tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ResultsDirectoryError, match="not a sweep's results directory"):
        run_sweep(small_spec, tmp_path, workers=0, progress=False)
    assert os.listdir(tmp_path) == ["notes.txt"]  # left as it was


def test_edited_manifest_is_refused(small_spec, tmp_path):
    res = run_sweep(small_spec, tmp_path / "res", workers=0, progress=False)
    doc = json.loads((res / MANIFEST).read_text())
    doc["spec"]["trials"] = 5
    (res / MANIFEST).write_text(json.dumps(doc))
    with pytest.raises(ResultsDirectoryError, match="does not match its own hash"):
        run_sweep(small_spec, res, workers=0, progress=False)


def test_busy_directory_is_refused(small_spec, tmp_path):
    fcntl = pytest.importorskip("fcntl")
    res = tmp_path / "res"
    res.mkdir()
    with open(res / LOCK, "a+b") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        with pytest.raises(SweepError, match="another process is writing"):
            run_sweep(small_spec, res, workers=0, progress=False)
    assert list(res.glob("*.parquet")) == []


def test_formation_files_are_named_and_fingerprinted(tmp_path):
    shape = tmp_path / "kite.yaml"
    shape.write_text("points: [[0, 0], [2, 0], [1, 1], [1, -2]]\n")
    spec = SweepSpec(
        methods="consensus", formations=[str(shape), "paper-triangle"], trials=3, n_steps=20, chunk_size=2
    )
    res = run_sweep(spec, tmp_path / "res", workers=0, progress=False)
    df = load_results(res)
    assert list(df.formation.unique()) == ["kite", "paper-triangle"]
    assert set(df[df.formation == "kite"].n_robots) == {4}
    shape.write_text("points: [[0, 0], [3, 0], [1, 1], [1, -2]]\n")  # same name, other geometry
    with pytest.raises(ResultsDirectoryError, match="formation 'kite': its geometry differs"):
        run_sweep(SweepSpec(**{**spec.to_dict()}), res, workers=0, progress=False)


def test_load_results_of_an_empty_directory(tmp_path):
    df = load_results(tmp_path)
    assert list(df.columns) == list(RESULT_COLUMNS) and len(df) == 0
    with pytest.raises(nf.InputError, match="no sweep results directory"):
        load_results(tmp_path / "missing")
