"""``newtonform sweep`` on the command line: flags, config files, bad input, SIGKILL and resume."""

import json
import os
import re
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from newtonform.cli import main
from newtonform.sweep.run import SweepSpec, load_results, run_sweep
from newtonform.sweep.store import MANIFEST
from test_sweep import SMALL, SMALL_ARGS, assert_same_rows


def one_line_error(capsys, argv) -> str:
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert err and "\n" not in err, err
    assert "Traceback" not in err
    return err


def counts(stdout: str) -> tuple[int, int, int]:
    m = re.search(r"trials: (\d+) run now, (\d+) already there, (\d+) in the sweep", stdout)
    assert m, stdout
    return tuple(int(g) for g in m.groups())


def test_cli_sweep_runs_then_finds_everything_there(tmp_path, capsys):
    res = tmp_path / "res"
    assert main([*SMALL_ARGS, "--results", str(res), "--workers", "0"]) == 0
    out = capsys.readouterr().out
    assert f"results: {res}" in out and counts(out) == (60, 0, 60)
    assert main([*SMALL_ARGS, "--results", str(res), "--workers", "0"]) == 0
    assert counts(capsys.readouterr().out) == (0, 60, 60)
    reference = run_sweep(SweepSpec(**SMALL), tmp_path / "api", workers=0, progress=False)
    assert_same_rows(pd.read_parquet(res), load_results(reference))


def test_cli_config_file_and_overrides(tmp_path, capsys):
    cfg = tmp_path / "sweep.yaml"
    cfg.write_text(
        "methods: [consensus, gradient-distance]\nformations: [polygon-N]\n"
        "sizes: [4, 5]\ntrials: 50\nn_steps: 30\nseed: 3\nboxes: [4, 8]\n"
    )
    res = tmp_path / "res"
    code = main(
        [
            "sweep",
            "--config",
            str(cfg),
            "--trials",
            "3",
            "--step-rule",
            "adaptive",
            "--results",
            str(res),
            "--workers",
            "0",
        ]
    )
    assert code == 0
    assert counts(capsys.readouterr().out) == (2 * 2 * 2 * 3, 0, 24)
    spec = json.loads((res / MANIFEST).read_text())["spec"]
    assert spec["trials"] == 3 and spec["step_rule"] == ["adaptive"]  # the flags win
    assert spec["sizes"] == ["4", "5"] and spec["boxes"] == [4.0, 8.0] and spec["seed"] == 3
    df = load_results(res)
    assert set(df.formation) == {"polygon-4", "polygon-5"} and set(df.box) == {4.0, 8.0}


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--methods", "newton-foo", "--formations", "paper-triangle"], "unknown value 'newton-foo'"),
        (["--methods", "consensus", "--formations", "paper-square"], "unknown formation"),
        (
            ["--methods", "consensus", "--formations", "paper-triangle", "--trials", "ten"],
            "invalid int value: 'ten'",
        ),
        (
            ["--methods", "consensus", "--formations", "paper-triangle", "--step-sizes", "0.1,x"],
            "'x' is not a number",
        ),
        (
            ["--methods", "consensus", "--formations", "paper-triangle", "--boxes", "-1"],
            "--boxes must be",
        ),
        (
            ["--methods", "consensus", "--formations", "paper-triangle", "--trials", "0"],
            "--trials must be an int",
        ),
        (
            [
                "--methods",
                "consensus",
                "--formations",
                "paper-triangle",
                "--workers",
                "1",
                "--scheduler",
                "tcp://127.0.0.1:8786",
            ],
            "not allowed with",
        ),
        (
            ["--methods", "consensus", "--formations", "paper-triangle", "--step-rule", "halving"],
            "--step-rule: unknown value 'halving'",
        ),
        (["--formations", "paper-triangle"], "needs --methods"),
        (["--methods", "consensus", "--formations", "paper-triangle", "--workers", "-2"], "--workers must"),
        (["--config", "missing-sweep.yaml"], "missing-sweep.yaml"),
    ],
)
def test_cli_bad_input_is_one_line_exit_2(tmp_path, capsys, args, fragment):
    err = one_line_error(capsys, ["sweep", *args, "--results", str(tmp_path / "res")])
    assert fragment in err
    assert not (tmp_path / "res").exists()


def test_cli_bad_config_names_file_and_key(tmp_path, capsys):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("methods: [consensus]\nformations: [paper-triangle]\nchunk_size: many\n")
    err = one_line_error(capsys, ["sweep", "--config", str(cfg), "--results", str(tmp_path / "r")])
    assert str(cfg) in err and "key 'chunk_size'" in err


def test_cli_unreachable_scheduler(tmp_path, capsys):
    import dask

    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        err = one_line_error(
            capsys, [*SMALL_ARGS, "--results", str(tmp_path / "res"), "--scheduler", "tcp://127.0.0.1:9"]
        )
    assert "cannot connect to the Dask scheduler at 'tcp://127.0.0.1:9'" in err


def test_cli_refuses_a_different_sweep(tmp_path, capsys):
    res = tmp_path / "res"
    assert main([*SMALL_ARGS, "--results", str(res), "--workers", "0"]) == 0
    capsys.readouterr()
    before = {p.name: p.read_bytes() for p in res.iterdir()}
    err = one_line_error(capsys, [*SMALL_ARGS, "--seed", "8", "--results", str(res), "--workers", "0"])
    assert str(res) in err and "seed: 7 there, 8 here" in err
    assert {p.name: p.read_bytes() for p in res.iterdir()} == before


def test_cli_help_lists_methods(capsys):
    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    out = re.sub(r"-\s+", "-", " ".join(capsys.readouterr().out.split()))  # undo line wrapping
    for name in ("newton-pairwise", "newton-single", "gradient-squared", "consensus", "--scheduler"):
        assert name in out


# -- SIGKILL in the middle, then the same command again ---------------------------------
KILL_ARGS = [
    "sweep",
    "--methods",
    "newton-pairwise",
    "--formations",
    "paper-triangle",
    "--trials",
    "60",
    "--chunk-size",
    "2",
    "--steps",
    "1000",
    "--seed",
    "5",
    "--workers",
    "1",
    "--no-progress",
]


def _chunk_files(path) -> list[str]:
    try:
        return [n for n in os.listdir(path) if n.endswith(".parquet") and not n.startswith(".")]
    except FileNotFoundError:
        return []


@pytest.mark.slow
def test_sigkill_then_rerun_finishes_with_every_trial_once(tmp_path):
    import psutil

    res = tmp_path / "res"
    cmd = [sys.executable, "-m", "newtonform", *KILL_ARGS, "--results", str(res)]
    total = 30  # chunks
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    family = []
    try:
        deadline = time.monotonic() + 120
        while len(_chunk_files(res)) < 3:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no chunk written"
            time.sleep(0.002)
        family = psutil.Process(proc.pid).children(recursive=True)
        os.kill(proc.pid, signal.SIGKILL)
        proc.communicate()
        at_kill = len(_chunk_files(res))
        assert 3 <= at_kill < total, at_kill
        # the local cluster's worker processes notice their parent is gone and exit
        _, alive = psutil.wait_procs(family, timeout=30)
        assert alive == []
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        for child in family:
            if child.is_running():
                child.kill()

    rerun = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    ran, there, n = counts(rerun.stdout)
    assert n == 60 and ran + there == 60 and there >= 2 * at_kill and ran > 0
    assert not [p for p in os.listdir(res) if p.endswith(".tmp")]

    df = load_results(res)
    assert len(df) == 60 and not df.duplicated(["method", "weighting", "trial"]).any()
    spec = SweepSpec(
        methods="newton-pairwise", formations="paper-triangle", trials=60, chunk_size=2, n_steps=1000, seed=5
    )
    uninterrupted = run_sweep(spec, tmp_path / "ref", workers=0, progress=False)
    assert_same_rows(df, load_results(uninterrupted))


# -- SIGINT and SIGTERM: one line, the exit code, nothing from the workers -----------------
def _blocked(pid) -> set[int]:
    """The signals blocked in process ``pid`` (its main thread), from /proc."""
    with open(f"/proc/{pid}/status") as fh:
        mask = int(next(ln for ln in fh if ln.startswith("SigBlk:")).split()[1], 16)
    return {s for s in range(1, 65) if mask >> (s - 1) & 1}


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="reads /proc")
def test_sigint_while_workers_start_is_deferred_and_they_never_see_it():
    import threading

    from newtonform.sweep.store import _sigint_deferred

    seen = {}
    with pytest.raises(KeyboardInterrupt):
        with _sigint_deferred():
            child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
            mask = lambda: seen.update(mask=signal.pthread_sigmask(signal.SIG_BLOCK, []))  # noqa: E731
            t = threading.Thread(target=mask)
            t.start()
            t.join()
            os.kill(os.getpid(), signal.SIGINT)  # recorded, not raised, while the workers start
            time.sleep(0.05)
            seen["inside"] = True
    try:
        assert seen["inside"] and signal.SIGINT in seen["mask"]  # threads started within inherit it
        assert signal.SIGINT in _blocked(child.pid)  # and so do processes: Ctrl-C is not for them
        assert signal.SIGINT not in _blocked(os.getpid())  # this process takes SIGINT again
    finally:
        child.kill()
        child.wait()


def test_sigterm_is_an_interrupt_with_exit_code_143(monkeypatch, capsys):
    import newtonform.cli.formations as formations

    def terminated(args):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises before this ends
        return 0

    before = signal.getsignal(signal.SIGTERM)
    monkeypatch.setattr(formations, "run", terminated)
    assert main(["formations"]) == 128 + signal.SIGTERM
    assert capsys.readouterr().err == "newtonform: interrupted\n"
    assert signal.getsignal(signal.SIGTERM) is before  # restored after the command


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_process_sweep_prints_one_line(tmp_path, sig):
    res = tmp_path / "res"
    cmd = [sys.executable, "-m", "newtonform", *KILL_ARGS, "--results", str(res)]
    cmd[cmd.index("--workers") + 1] = "2"
    cmd[cmd.index("--methods") + 1] = "newton-pairwise,newton-single"  # NumPy cells: workers busy
    cmd += ["--executor", "processes"]
    # SIGINT at its default, whatever the shell that started the tests did with it
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 300
        while not _chunk_files(res):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no chunk written"
            time.sleep(0.01)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 128 + sig, err
    assert err == "newtonform: interrupted\n"  # no worker traceback, no leaked semaphores
    assert _chunk_files(res)  # what was written stays
