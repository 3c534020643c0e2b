"""Outputs whole or not at all, damaged trajectory files named, partial sweeps refused.

* Every output of ``simulate``, ``navigate``, ``reproduce``, ``animate`` and ``report`` is
  written under a temporary name and renamed into place once complete: a failure part way
  (here a full disk, raised where the bytes are written) exits 2 with one line naming the
  target, leaves no temporary file, and keeps an earlier complete output.
* ``animate`` on a damaged ``trajectory.npz`` exits 2 with one line naming the file and
  what is wrong.
* The readers of a sweep compare what they read with its manifest and journal: a sweep
  that lacks trials is refused (how many, and the command that computes them) unless
  ``allow_partial``; a swapped or copied chunk is named as such.
"""

from __future__ import annotations

import dataclasses
import errno
import hashlib
import json
import os
import pathlib
import re
import resource
import shlex
import shutil
import signal
import zipfile

import numpy as np
import pandas as pd
import pytest

from newtonform._atomic import atomic_path, staged_directory
from newtonform.cli import main
from newtonform.exceptions import OutputError
from newtonform.sweep import summary
from newtonform.sweep.results import read_results
from newtonform.sweep.run import SweepSpec, load_results, run_sweep, sweep_status
from newtonform.sweep.store import JOURNAL, IncompleteSweepError, ResultsDirectoryError, read_journal

#: The small sweep of tests/test_sweep_integrity.py (its kernels are compiled already there).
SPEC = dict(methods=["gradient-squared"], formations=["paper-triangle"], trials=40, chunk_size=10, n_steps=50)
#: Its chunk files, in order: trials 0-9, 10-19, 20-29, 30-39 of the one cell.
CHUNKS = [f"cell00000-trials{a:07d}-{a + 9:07d}.parquet" for a in (0, 10, 20, 30)]

SIMULATE = ["simulate", "--formation", "paper-triangle", "--steps", "30", "--no-figures"]


# -- helpers ------------------------------------------------------------------------------
def one_line_error(capsys, argv) -> str:
    """Run the CLI; it must exit 2 with exactly one stderr line and no traceback."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert err.startswith("newtonform: error: ") and "Traceback" not in err, err
    return err


def snapshot(root: pathlib.Path) -> dict:
    """Every file below ``root`` (hidden ones too): relative path -> bytes."""
    if not root.exists():
        return {}
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def leftovers(root: pathlib.Path) -> list[str]:
    """Temporary files or staging directories below ``root``."""
    return [str(p) for p in root.rglob("*") if ".partial" in p.name or p.name.endswith(".tmp")]


class FullDisk:
    """A file whose writes fail with ENOSPC once ``room`` bytes were written (those stay written)."""

    def __init__(self, fh, room: int):
        self._fh, self._room = fh, room

    def write(self, data):
        if len(data) > self._room:
            self._fh.write(data[: self._room])
            self._fh.flush()
            self._room = 0
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._room -= len(data)
        return self._fh.write(data)

    def writelines(self, lines):
        for line in lines:
            self.write(line)

    def __getattr__(self, name):
        return getattr(self._fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._fh.close()


def fill_disk_on(monkeypatch, name_part: str, room: int = 100) -> None:
    """Make ``Path.open`` for writing a file whose name holds ``name_part`` run out of space."""
    real = pathlib.Path.open

    def fake(self, mode="r", *args, **kwargs):
        fh = real(self, mode, *args, **kwargs)
        if name_part in self.name and any(c in mode for c in "wa"):
            return FullDisk(fh, room)
        return fh

    monkeypatch.setattr(pathlib.Path, "open", fake)


# -- the shared helper --------------------------------------------------------------------
def test_atomic_path_replaces_only_when_complete(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    os.chmod(target, 0o640)
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("stop")
    assert target.read_text() == "old" and leftovers(tmp_path) == []
    with atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".txt" and tmp != target
        tmp.write_text("new")
    assert target.read_text() == "new" and leftovers(tmp_path) == []
    assert target.stat().st_mode & 0o777 == 0o640  # the mode of the file it replaced


def test_atomic_path_of_a_new_file_follows_the_umask(tmp_path):
    old = os.umask(0o027)
    try:
        with atomic_path(tmp_path / "a.txt") as tmp:
            tmp.write_text("x")
    finally:
        os.umask(old)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o640


def test_staged_directory_new_target_appears_whole_or_not_at_all(tmp_path):
    target = tmp_path / "deep" / "er" / "out"
    with pytest.raises(OutputError, match=re.escape(str(target / "b.csv"))):
        with staged_directory(target) as stage:
            stage.path("a.txt").write_text("a")
            raise OSError(errno.ENOSPC, "No space left on device", str(stage.path("b.csv")))
    assert not (tmp_path / "deep").exists()  # the folders it made are gone too
    assert leftovers(tmp_path) == []
    with staged_directory(target) as stage:
        stage.path("a.txt").write_text("a")
        stage.path("sub/b.txt").write_text("b")
    assert snapshot(target) == {"a.txt": b"a", "sub/b.txt": b"b"}
    assert leftovers(tmp_path) == []


def test_staged_directory_existing_target_keeps_its_files_until_complete(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    (target / "a.txt").write_text("old a")
    (target / "mine.txt").write_text("not ours")
    (target / "stale.png").write_text("old figure")
    before = snapshot(target)
    with pytest.raises(KeyboardInterrupt), staged_directory(target) as stage:
        stage.path("a.txt").write_text("new a")
        stage.remove("stale.png")
        raise KeyboardInterrupt
    assert snapshot(target) == before and leftovers(tmp_path) == []
    with staged_directory(target) as stage:
        stage.path("a.txt").write_text("new a")
        stage.path("b.txt").write_text("b")
        stage.remove("stale.png", "b.txt")  # b.txt is written by this run: kept
    assert snapshot(target) == {"a.txt": b"new a", "b.txt": b"b", "mine.txt": b"not ours"}


def test_staging_left_by_a_killed_process_is_removed(tmp_path):
    dead = 4_000_000  # above Linux's pid_max: no such process
    with pytest.raises(ProcessLookupError):
        os.kill(dead, 0)
    target = tmp_path / "out"
    stale = tmp_path / f".out.partial-{dead}-abc"
    stale.mkdir()
    (stale / "trajectory.csv").write_text("half")
    with staged_directory(target) as stage:
        stage.path("x").write_text("x")
    assert not stale.exists() and snapshot(target) == {"x": b"x"}


# -- simulate (item 18) -------------------------------------------------------------------
@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "run"
    assert main([*SIMULATE, "--output-dir", str(out)]) == 0
    return out


@pytest.mark.parametrize("existing", [False, True])
def test_simulate_on_a_full_disk_leaves_nothing_truncated(run_dir, tmp_path, capsys, monkeypatch, existing):
    out = tmp_path / "out"
    if existing:  # an earlier complete run is kept
        shutil.copytree(run_dir, out)
    before = snapshot(out)
    fill_disk_on(monkeypatch, "trajectory", room=500)  # trajectory.csv is about 8 kB
    err = one_line_error(capsys, [*SIMULATE, "--output-dir", str(out)])
    assert f"cannot write {out / 'trajectory.csv'}: No space left on device (the disk is full)" in err
    assert snapshot(out) == before and leftovers(tmp_path) == []
    assert out.exists() == existing


def test_simulate_over_a_file_size_limit_leaves_nothing_truncated(run_dir, tmp_path, capsys):
    """The kernel refuses the write (RLIMIT_FSIZE: EFBIG), as it refuses one on a full disk."""
    out = tmp_path / "out"
    shutil.copytree(run_dir, out)
    before = snapshot(out)
    old_limit = resource.getrlimit(resource.RLIMIT_FSIZE)
    old_handler = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (3000, old_limit[1]))  # trajectory.csv is about 8 kB
    try:
        code = main([*SIMULATE, "--output-dir", str(out)])
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, old_limit)
        signal.signal(signal.SIGXFSZ, old_handler)
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert f"cannot write {out / 'trajectory.csv'}: File too large" in err
    assert snapshot(out) == before and leftovers(tmp_path) == []


def test_simulate_failing_in_a_later_file_writes_none(run_dir, tmp_path, capsys, monkeypatch):
    """trajectory.csv and final_positions.csv are complete when trajectory.npz fails: none appear."""
    real = np.savez_compressed

    def half_then_full(file, **arrays):
        real(file, **arrays)
        size = os.path.getsize(file)
        os.truncate(file, size // 2)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(np, "savez_compressed", half_then_full)
    out = tmp_path / "out"
    err = one_line_error(capsys, [*SIMULATE, "--output-dir", str(out)])
    assert f"cannot write {out / 'trajectory.npz'}" in err and "No space left on device" in err
    assert not out.exists() and leftovers(tmp_path) == []


def test_simulate_writes_the_same_files_as_before(run_dir, tmp_path):
    out = tmp_path / "again"
    assert main([*SIMULATE, "--output-dir", str(out)]) == 0
    a, b = snapshot(run_dir), snapshot(out)
    assert (
        sorted(a)
        == sorted(b)
        == ["final_positions.csv", "scenario.yaml", "summary.json", "trajectory.csv", "trajectory.npz"]
    )
    for name in ("final_positions.csv", "scenario.yaml", "trajectory.csv"):
        assert a[name] == b[name]
    assert os.stat(out).st_mode & 0o777 == 0o777 & ~_umask()
    assert {(out / n).stat().st_mode & 0o777 for n in b} == {0o666 & ~_umask()}


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# -- navigate, reproduce, animate ----------------------------------------------------------
def test_navigate_failing_part_way_keeps_the_earlier_output(tmp_path, capsys, monkeypatch):
    out = tmp_path / "nav"
    out.mkdir()
    (out / "path.csv").write_text("earlier")
    before = snapshot(out)
    from newtonform.plotting import trajectory as pt

    def full(ax, path, *, dpi=120):
        pathlib.Path(path).write_bytes(b"\x89PNG half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(pt, "save_figure", full)
    err = one_line_error(capsys, ["navigate", "--output-dir", str(out)])
    assert f"cannot write {out / 'navigation.png'}" in err and "disk is full" in err
    assert snapshot(out) == before and leftovers(tmp_path) == []
    monkeypatch.undo()
    assert main(["navigate", "--output-dir", str(out)]) == 0
    assert json.loads((out / "navigation.json").read_text())["status"] == "reached"
    assert (out / "path.csv").read_text().startswith("x1,x2")


def test_reproduce_failing_part_way_keeps_the_earlier_output(tmp_path, capsys, monkeypatch):
    import newtonform.plotting.trajectory as pt
    import newtonform.reproduce as rep

    monkeypatch.setattr(rep, "PAPER_RUNS", tuple(dataclasses.replace(r, n_steps=20) for r in rep.PAPER_RUNS))
    out = tmp_path / "paper"
    out.mkdir()
    (out / "report.md").write_text("an earlier report")
    before = snapshot(out)

    def full(traj, directory, names):
        path = pathlib.Path(directory) / names["paths"]
        path.write_bytes(b"\x89PNG half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    # the first run's trajectory.csv, summary.json and trajectory.npz are written, then its figure fails
    monkeypatch.setattr(pt, "save_run_figures", full)
    err = one_line_error(capsys, ["reproduce", "--output-dir", str(out), "--trials", "1"])
    assert f"cannot write {out / 'figures' / 'fig3_triangle-fixed_paths.png'}" in err
    assert snapshot(out) == before and leftovers(tmp_path) == []


def test_animate_failing_part_way_keeps_the_earlier_animation(run_dir, tmp_path, capsys, monkeypatch):
    from matplotlib import animation

    gif = tmp_path / "a.gif"
    gif.write_bytes(b"an earlier animation")
    real = animation.PillowWriter.finish

    def full(self):
        real(self)
        os.truncate(self.outfile, 10)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(animation.PillowWriter, "finish", full)
    argv = ["animate", str(run_dir), "--output", str(gif), "--max-frames", "3", "--dpi", "20"]
    err = one_line_error(capsys, argv)
    assert f"cannot write {gif}: No space left on device" in err
    assert gif.read_bytes() == b"an earlier animation" and leftovers(tmp_path) == []


# -- animate on a damaged trajectory.npz (item 15) -------------------------------------------
def _member_data_offset(path: pathlib.Path, member: str) -> tuple[int, int]:
    """Offset and length of the compressed bytes of ``member`` in a zip file."""
    with zipfile.ZipFile(path) as z:
        info = z.getinfo(member)
    raw = path.read_bytes()
    start = info.header_offset
    name_len, extra_len = (int.from_bytes(raw[start + k : start + k + 2], "little") for k in (26, 28))
    return start + 30 + name_len + extra_len, info.compress_size


def _positions_middle(path: pathlib.Path) -> int:
    start, size = _member_data_offset(path, "positions.npy")
    return start + size // 2


def _flip(path: pathlib.Path, offset: int) -> None:
    raw = bytearray(path.read_bytes())
    raw[offset] ^= 0xFF
    path.write_bytes(bytes(raw))


def _nan_positions(path: pathlib.Path) -> None:
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["positions"] = arrays["positions"].copy()
    arrays["positions"][3, 1, 0] = np.nan
    np.savez(path, **arrays)


DAMAGE = {
    "truncated": (lambda p: os.truncate(p, p.stat().st_size // 2), "is damaged (truncated or altered)"),
    "empty": (lambda p: os.truncate(p, 0), "is empty (0 bytes)"),
    "random bytes": (
        lambda p: p.write_bytes(np.random.default_rng(1).bytes(4000)),
        "is not a saved trajectory: it does not start like a .npz (zip) archive",
    ),
    "first byte flipped": (lambda p: _flip(p, 0), "is not a saved trajectory"),
    "a byte of the positions flipped": (
        lambda p: _flip(p, _positions_middle(p)),
        "is damaged (truncated or altered)",
    ),
    "a byte of the directory flipped": (
        lambda p: _flip(p, p.read_bytes().rindex(b"PK\x01\x02") + 1),
        "is damaged (truncated or altered)",
    ),
    "NaN position": (_nan_positions, "1 position(s) are not finite (NaN or infinite)"),
}


@pytest.mark.parametrize("kind", list(DAMAGE))
def test_animate_names_a_damaged_trajectory_file(run_dir, tmp_path, capsys, kind):
    d = tmp_path / "run"
    shutil.copytree(run_dir, d)
    npz = d / "trajectory.npz"
    damage, reason = DAMAGE[kind]
    damage(npz)
    gif = tmp_path / "a.gif"
    err = one_line_error(
        capsys, ["animate", str(d), "--output", str(gif), "--max-frames", "3", "--dpi", "20"]
    )
    assert f"trajectory file {str(npz)!r}" in err and reason in err
    assert "pickle" not in err and "BadZipFile" not in err and "EOFError" not in err
    assert not gif.exists() and leftovers(tmp_path) == []


def test_nan_position_names_robot_and_step(run_dir, tmp_path, capsys):
    from newtonform.trajectory import Trajectory

    d = tmp_path / "run"
    shutil.copytree(run_dir, d)
    _nan_positions(d / "trajectory.npz")
    steps = Trajectory.load(run_dir / "trajectory.npz").steps
    with pytest.raises(ValueError, match=f"the first of robot 1 at step {int(steps[3])}$"):
        Trajectory.load(d / "trajectory.npz")


# -- the readers of a sweep (item 19) ------------------------------------------------------
@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    return run_sweep(SweepSpec(**SPEC), tmp_path_factory.mktemp("clean") / "res", workers=0, progress=False)


@pytest.fixture(scope="module")
def reference(clean):
    return load_results(clean)


@pytest.fixture
def res(clean, tmp_path):
    out = tmp_path / "res"
    shutil.copytree(clean, out)
    return out


def _drop_from_journal(res, names) -> None:
    """The journal as a sweep killed before committing ``names`` leaves it."""
    lines = (res / JOURNAL).read_text().splitlines()
    (res / JOURNAL).write_text("".join(ln + "\n" for ln in lines if json.loads(ln)["name"] not in names))


def test_a_deleted_chunk_is_refused_by_every_reader(res, capsys):
    (res / CHUNKS[1]).unlink()
    expected = "holds 30 of the sweep's 40 trials: 10 are missing"
    for read in (load_results, summary.load_results, read_results):
        with pytest.raises(IncompleteSweepError, match=expected) as info:
            read(res)
        msg = str(info.value)
        assert CHUNKS[1] in msg and "deleted or moved" in msg
        assert f"finish them with: newtonform sweep --resume {res}" in msg
    err = one_line_error(capsys, ["report", str(res)])
    assert expected in err and "--allow-partial" in err
    assert not (res / "_report").exists() and leftovers(res) == []


def test_half_the_chunks_deleted_says_how_many_are_missing(res):
    for name in CHUNKS[::2]:
        (res / name).unlink()
    with pytest.raises(IncompleteSweepError, match="holds 20 of the sweep's 40 trials: 20 are missing"):
        load_results(res)


def test_allow_partial_reads_what_is_there_and_says_so(res, reference, tmp_path, capsys):
    (res / CHUNKS[1]).unlink()
    df = load_results(res, allow_partial=True)
    kept = reference[~reference["trial"].between(10, 19)].reset_index(drop=True)
    pd.testing.assert_frame_equal(df, kept, check_exact=True)
    state = df.attrs["completeness"]
    assert (state.total_trials, state.present_trials, state.missing_trials) == (40, 30, 10)
    assert len(summary.load_results(res, allow_partial=True)) == 30
    argv = ["report", str(res), "--allow-partial", "--failed-examples", "0", "--output", str(tmp_path / "_r")]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert captured.err.startswith("newtonform: note: partial sweep: ") and captured.err.count("\n") == 1
    report = (tmp_path / "_r" / "report.md").read_text()
    assert "**Partial sweep: 10 of its 40 trials are missing**" in report
    assert "30 trials: 1 formation(s)" in report
    assert f"`newtonform sweep --resume {res}`" in report


def test_the_printed_command_finishes_the_sweep(res, reference, capsys):
    (res / CHUNKS[1]).unlink()
    (res / CHUNKS[3]).unlink()
    _drop_from_journal(res, {CHUNKS[3]})  # as if killed before it was written
    with pytest.raises(IncompleteSweepError) as info:
        load_results(res)
    msg = str(info.value)
    assert "holds 20 of the sweep's 40 trials: 20 are missing" in msg
    assert "1 chunk file(s) recorded in" in msg and "1 chunk(s) were never written" in msg
    assert msg.endswith(f"finish them with: newtonform sweep --resume {res}")
    command = msg.rsplit("finish them with: ", 1)[1]
    argv = shlex.split(command)
    assert argv[:3] == ["newtonform", "sweep", "--resume"]
    assert main(argv[1:]) == 0
    assert "trials: 20 run now, 20 already there, 40 in the sweep" in capsys.readouterr().out
    pd.testing.assert_frame_equal(load_results(res), reference, check_exact=True)


def test_resume_takes_no_grid_options(res, capsys):
    err = one_line_error(capsys, ["sweep", "--resume", str(res), "--trials", "5"])
    assert "drop --trials" in err
    err = one_line_error(capsys, ["sweep", "--methods", "consensus", "--formations", "paper-triangle"])
    assert "--results" in err
    err = one_line_error(capsys, ["sweep", "--resume", str(res.parent / "none")])
    assert "no _sweep.json" in err


def test_a_sweep_with_no_chunk_yet_is_partial(res):
    for name in CHUNKS:
        (res / name).unlink()
    _drop_from_journal(res, set(CHUNKS))
    with pytest.raises(IncompleteSweepError, match="holds 0 of the sweep's 40 trials"):
        load_results(res)
    df = load_results(res, allow_partial=True)
    assert len(df) == 0 and df.attrs["completeness"].unwritten_chunks == 4
    assert sweep_status(res).done_trials == 0


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_swapped_chunks_are_named_as_swapped(res):
    a, b = res / CHUNKS[0], res / CHUNKS[2]
    assert _sha(a) != _sha(b)
    tmp = res / ".swap"
    a.rename(tmp)
    b.rename(a)
    tmp.rename(b)
    with pytest.raises(ResultsDirectoryError) as info:
        load_results(res)
    msg = str(info.value)
    assert f"{a}: it holds the bytes recorded in {JOURNAL} for chunk {CHUNKS[2]}" in msg
    assert f"it was swapped with {CHUNKS[2]}" in msg and "truncated or appended" not in msg


def test_a_copied_chunk_is_named_as_a_copy(res):
    shutil.copyfile(res / CHUNKS[0], res / CHUNKS[3])
    records = read_journal(res)
    assert records[CHUNKS[0]] != records[CHUNKS[3]]
    with pytest.raises(ResultsDirectoryError) as info:
        read_results(res)
    msg = str(info.value)
    assert f"{res / CHUNKS[3]}: it holds the bytes recorded in {JOURNAL} for chunk {CHUNKS[0]}" in msg
    assert f"{CHUNKS[0]} was copied over it" in msg and "truncated or appended" not in msg


def test_a_truncated_chunk_is_still_named_truncated(res):
    os.truncate(res / CHUNKS[2], 100)
    with pytest.raises(ResultsDirectoryError, match="truncated or appended to"):
        load_results(res)


def test_sweep_on_a_full_disk_names_the_chunk_and_resumes(res, reference, capsys, monkeypatch):
    import newtonform.sweep.store as store

    (res / CHUNKS[2]).unlink()
    real_open = open

    def full_open(path, mode="r", *args, **kwargs):
        fh = real_open(path, mode, *args, **kwargs)
        if ".parquet." in os.fspath(path) and "w" in mode:
            return FullDisk(fh, 1000)
        return fh

    monkeypatch.setattr(store, "open", full_open, raising=False)
    err = one_line_error(capsys, ["sweep", "--resume", str(res), "--workers", "0"])
    assert f"cannot write {res / CHUNKS[2]}: No space left on device (the disk is full)" in err
    assert "run the same sweep again to finish it" in err
    assert leftovers(res) == [] and not (res / CHUNKS[2]).exists()
    monkeypatch.undo()
    assert main(["sweep", "--resume", str(res), "--workers", "0"]) == 0
    pd.testing.assert_frame_equal(load_results(res), reference, check_exact=True)


@pytest.mark.slow
def test_simulate_process_over_a_file_size_limit(run_dir, tmp_path):
    """The real command in its own process: exit 2, one stderr line, the earlier run kept."""
    import subprocess
    import sys

    out = tmp_path / "out"
    shutil.copytree(run_dir, out)
    before = snapshot(out)

    def limit():  # in the child: writes past 3000 bytes fail with EFBIG, as on a full disk
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (3000, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))

    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "newtonform", *SIMULATE, "--output-dir", str(out)],
        capture_output=True,
        text=True,
        env=env,
        preexec_fn=limit,
        timeout=600,
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert f"cannot write {out / 'trajectory.csv'}: File too large" in proc.stderr
    assert snapshot(out) == before and leftovers(tmp_path) == []
