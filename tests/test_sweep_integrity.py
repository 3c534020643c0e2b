"""Integrity of a sweep's results directory: damaged chunks and manifests are found, kept, redone.

Every chunk file's SHA-256 and size are recorded in the checksum journal
``_sweep.sha256.jsonl`` before it is renamed into place. Resuming moves a chunk that fails the
check into ``_corrupt/`` (its bytes kept) and computes it again, so the final
table equals an undamaged sweep's bit for bit; the readers refuse a damaged
directory and name the file.
"""

import hashlib
import json
import shutil

import pandas as pd
import pytest

from newtonform.cli import main
from newtonform.sweep import summary
from newtonform.sweep.report import write_report
from newtonform.sweep.results import read_results
from newtonform.sweep.run import (
    ResultsDirectoryError,
    SweepSpec,
    load_results,
    run_sweep,
    sweep_status,
)
from newtonform.sweep.store import CORRUPT, FORMAT_VERSION, JOURNAL, MANIFEST, read_journal

SPEC = dict(methods=["gradient-squared"], formations=["paper-triangle"], trials=40, chunk_size=10, n_steps=50)

#: The same sweep on the command line (the other fields are SweepSpec's defaults).
ARGS = [
    "sweep",
    "--methods",
    "gradient-squared",
    "--formations",
    "paper-triangle",
    "--trials",
    "40",
    "--chunk-size",
    "10",
    "--steps",
    "50",
    "--workers",
    "0",
    "--no-progress",
]

REPAIR = "run the same 'newtonform sweep' command again"


def sorted_table(df: pd.DataFrame) -> pd.DataFrame:
    """Rows in (method, weighting, formation, step_size, box, trial) order, arrays as tuples."""
    keys = ["method", "weighting", "formation", "step_size", "box", "trial"]
    df = df.sort_values(keys, kind="stable").reset_index(drop=True)
    return df.assign(final_positions=df["final_positions"].map(lambda a: tuple(map(float, a))))


def assert_same_table(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(sorted_table(a), sorted_table(b), check_exact=True)


@pytest.fixture(scope="module")
def spec():
    return SweepSpec(**SPEC)


@pytest.fixture(scope="module")
def clean(spec, tmp_path_factory):
    """A complete, undamaged results directory of ``spec``."""
    return run_sweep(spec, tmp_path_factory.mktemp("clean") / "res", workers=0, progress=False)


@pytest.fixture(scope="module")
def reference(clean):
    return load_results(clean)


@pytest.fixture
def res(clean, tmp_path):
    """A private copy of the clean results directory."""
    return shutil.copytree(clean, tmp_path / "res")


def chunks(path) -> list:
    return sorted(path.glob("cell*.parquet"))


def journal_lines(path) -> list[str]:
    return (path / JOURNAL).read_text().splitlines()


def drop_journal_line(path, name: str) -> None:
    keep = [line for line in journal_lines(path) if json.loads(line)["name"] != name]
    (path / JOURNAL).write_text("".join(line + "\n" for line in keep))


# -- damage to one chunk, by class --------------------------------------------------------------
def truncate(path, victim):
    victim.write_bytes(victim.read_bytes()[: victim.stat().st_size // 2])


def empty(path, victim):
    victim.write_bytes(b"")


def append_garbage(path, victim):
    with open(victim, "ab") as fh:
        fh.write(b"\x00garbage after the footer\n")


def flip_one_byte(path, victim):
    data = bytearray(victim.read_bytes())
    data[len(data) // 2] ^= 0x01
    victim.write_bytes(bytes(data))


def replace_by_other_chunk(path, victim):
    # a valid Parquet file of the same sweep, with other trials: readable, silently wrong
    victim.write_bytes(chunks(path)[0].read_bytes())


def delete_journal_line(path, victim):
    drop_journal_line(path, victim.name)


def torn_journal_line(path, victim):
    # the victim's line damaged into a fragment: the chunk counts as not committed
    lines = journal_lines(path)
    (i,) = [i for i, line in enumerate(lines) if json.loads(line)["name"] == victim.name]
    torn = lines.pop(i)
    (path / JOURNAL).write_text("".join(line + "\n" for line in lines) + torn[: len(torn) // 2])


DAMAGE = [
    truncate,
    empty,
    append_garbage,
    flip_one_byte,
    replace_by_other_chunk,
    delete_journal_line,
    torn_journal_line,
]


@pytest.mark.parametrize("damage", DAMAGE, ids=[d.__name__ for d in DAMAGE])
def test_damaged_chunk_is_refused_then_moved_aside_and_recomputed(damage, spec, res, reference, tmp_path):
    victim = chunks(res)[1]
    damage(res, victim)
    damaged_bytes = victim.read_bytes()

    # status counts only intact chunks
    status = sweep_status(res)
    assert status.damaged == (victim.name,)
    assert (status.done_chunks, status.done_trials) == (3, 30)

    # every reader refuses the directory, naming the file and the repair
    for read in (read_results, load_results, summary.load_results, lambda p: write_report(p, tmp_path / "r")):
        with pytest.raises(ResultsDirectoryError) as err:
            read(res)
        msg = str(err.value)
        assert msg.startswith(str(victim)) and REPAIR in msg and "\n" not in msg, msg
    # a single chunk file of the directory is checked too
    with pytest.raises(ResultsDirectoryError, match=victim.name):
        read_results(victim)
    assert not (tmp_path / "r").exists()

    # resume: moved aside (bytes kept), computed again, the table is the undamaged one
    path = run_sweep(spec, res, workers=0, progress=False)
    assert path.moved_aside == (victim.name,)
    (kept,) = (res / CORRUPT).iterdir()
    assert kept.name.startswith(victim.name + ".") and kept.read_bytes() == damaged_bytes
    assert_same_table(load_results(res), reference)
    assert_same_table(pd.read_parquet(res), reference)  # pyarrow skips _corrupt and the journal
    assert sweep_status(res).complete and sweep_status(res).damaged == ()
    assert set(read_journal(res)) == {c.name for c in chunks(res)}

    # and it stays repaired: nothing more to move or run
    assert run_sweep(spec, res, workers=0, progress=False).moved_aside == ()
    assert len(list((res / CORRUPT).iterdir())) == 1


def test_kill_while_appending_to_the_journal(spec, res, reference):
    # what a kill in the middle of appending a chunk's line leaves: the line torn, the
    # chunk only in its temporary file (the rename comes after the line is on disk)
    victim = chunks(res)[-1]
    torn_journal_line(res, victim)
    victim.rename(res / f".{victim.name}.4242.tmp")
    assert sweep_status(res).done_trials == 30 and sweep_status(res).damaged == ()
    assert run_sweep(spec, res, workers=0, progress=False).moved_aside == ()
    assert not (res / f".{victim.name}.4242.tmp").exists()
    lines = journal_lines(res)
    assert len(lines) == 5  # 3 intact, the torn fragment, the victim's new line on a line of its own
    assert json.loads(lines[-1])["name"] == victim.name
    assert {c.name for c in chunks(res)} == set(read_journal(res))
    assert_same_table(load_results(res), reference)


def test_two_damaged_chunks_are_both_named(spec, res, reference):
    a, b = chunks(res)[0], chunks(res)[3]
    flip_one_byte(res, a)
    empty(res, b)
    with pytest.raises(ResultsDirectoryError, match=r"and 1 more damaged chunk file\(s\)"):
        load_results(res)
    assert run_sweep(spec, res, workers=0, progress=False).moved_aside == (a.name, b.name)
    assert_same_table(load_results(res), reference)


def test_journal_records_every_committed_chunk(clean):
    records = read_journal(clean)
    assert sorted(records) == [c.name for c in chunks(clean)]
    for c in chunks(clean):
        assert records[c.name].sha256 == hashlib.sha256(c.read_bytes()).hexdigest()
        assert records[c.name].bytes == c.stat().st_size
    assert json.loads((clean / MANIFEST).read_text())["format"] == FORMAT_VERSION == 2


# -- the manifest -------------------------------------------------------------------------------
def _edit(doc: dict, field: str) -> str:
    """Change one field of a manifest; return the difference run_sweep reports."""
    if field == "spec.trials":
        doc["spec"]["trials"] = 5
        return "trials: 5 there, 40 here"
    if field == "columns":
        doc["columns"] = doc["columns"][:-1]
        return "columns: "
    old = doc[field]
    doc[field] = old + 1
    return f"{field}: {old + 1} there, {old} here"


@pytest.mark.parametrize("field", ["n_trials", "n_chunks", "n_cells", "columns", "spec.trials"])
def test_edited_manifest_field_is_refused_then_rewritten(field, spec, res, reference, tmp_path):
    original = (res / MANIFEST).read_bytes()
    doc = json.loads(original)
    difference = _edit(doc, field)
    (res / MANIFEST).write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")
    before = {p.name: p.read_bytes() for p in res.iterdir() if p.is_file()}

    # the readers refuse it ...
    for read in (read_results, load_results, summary.load_results, lambda p: write_report(p, tmp_path / "r")):
        with pytest.raises(ResultsDirectoryError) as err:
            read(res)
        msg = str(err.value)
        assert msg.startswith(str(res / MANIFEST)) and "does not match its own hash" in msg, msg
    # ... and so does resuming, saying what differs from this sweep, and changing nothing
    with pytest.raises(ResultsDirectoryError) as err:
        run_sweep(spec, res, workers=0, progress=False)
    msg = str(err.value)
    assert msg.startswith(str(res / MANIFEST)) and "edited or damaged" in msg and difference in msg, msg
    assert {p.name: p.read_bytes() for p in res.iterdir() if p.is_file()} == before

    # the repair the message gives: move it aside and run the sweep again
    (res / CORRUPT).mkdir()
    (res / MANIFEST).rename(res / CORRUPT / MANIFEST)
    path = run_sweep(spec, res, workers=0, progress=False)
    assert path.moved_aside == ()  # every chunk was recorded for this sweep and intact
    assert (res / MANIFEST).read_bytes() == original
    assert json.loads((res / CORRUPT / MANIFEST).read_text()) == doc
    assert_same_table(load_results(res), reference)


def test_lost_manifest_is_refused_by_readers(res):
    (res / MANIFEST).unlink()
    with pytest.raises(ResultsDirectoryError, match=f"has {JOURNAL} but no {MANIFEST}"):
        load_results(res)


def test_journal_of_another_sweep_is_refused(spec, res):
    (res / MANIFEST).unlink()
    other = spec.replace(trials=30)
    with pytest.raises(ResultsDirectoryError, match="records chunks of a different sweep"):
        run_sweep(other, res, workers=0, progress=False)
    assert not (res / MANIFEST).exists()


def test_old_layout_format_is_named(spec, res):
    doc = json.loads((res / MANIFEST).read_text())
    doc["format"] = 1
    (res / MANIFEST).write_text(json.dumps(doc))
    for call in (lambda: load_results(res), lambda: run_sweep(spec, res, workers=0, progress=False)):
        with pytest.raises(ResultsDirectoryError) as err:
            call()
        msg = str(err.value)
        assert "layout format 1" in msg and "reads format 2" in msg and "new results directory" in msg


def test_plain_parquet_files_are_read_unchecked(clean, reference, tmp_path):
    plain = tmp_path / "plain"
    plain.mkdir()
    for c in chunks(clean):
        shutil.copy(c, plain / c.name)
    assert_same_table(read_results(plain), reference)
    assert len(summary.load_results(plain)) == 40


# -- the command line ---------------------------------------------------------------------------
def test_cli_rerun_says_what_it_moved_and_report_refuses(res, reference, capsys):
    a, b = chunks(res)[1], chunks(res)[2]
    truncate(res, a)
    append_garbage(res, b)

    assert main(["report", str(res)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert str(a) in err and REPAIR in err, err

    assert main([*ARGS, "--results", str(res)]) == 0
    out = capsys.readouterr().out
    line = f"moved 2 corrupt chunk(s) aside to {res / CORRUPT} and ran them again: {a.name}, {b.name}"
    assert line in out.splitlines(), out
    assert "trials: 20 run now, 20 already there, 40 in the sweep" in out
    assert_same_table(load_results(res), reference)

    assert main([*ARGS, "--results", str(res)]) == 0  # nothing left to repair
    out = capsys.readouterr().out
    assert "moved" not in out and "trials: 0 run now, 40 already there" in out
    assert main(["report", str(res)]) == 0
