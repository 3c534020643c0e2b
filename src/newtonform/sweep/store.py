"""Where a sweep's chunks run and where their results go.

:func:`run_chunks` runs chunk tasks in this process, on a local Dask cluster or
on an existing one, and hands each result over as soon as it completes;
:class:`SweepStore` keeps the results directory.

A sweep's results directory holds

``_sweep.json``
    The manifest: the sweep's specification (as JSON), a fingerprint of every
    formation's geometry, the derived counts and columns, and a SHA-256 hash of
    every other field. Written once, just before the first chunk.
``_sweep.sha256.jsonl``
    The checksum journal: one JSON line per chunk,
    ``{"bytes": ..., "name": ..., "sha256": ..., "sweep": ...}`` (``sweep`` is
    :func:`sweep_identity` of the manifest), appended and flushed to disk after
    the chunk's temporary file is and before it is renamed into place, so every
    chunk file under its final name has its line. The last line for a name
    counts; a torn last line (a process killed mid-append, before the rename)
    is skipped.
``_sweep.lock``
    Locked (``flock``) by the process writing results; the kernel releases it
    when that process ends, however it ends.
``cell00003-trials0000100-0000199.parquet``
    One Parquet file per completed chunk (trials 100..199 of cell 3), written
    to a temporary name starting with ``.``, recorded in the journal, and
    renamed into place. Files are never overwritten.
``_corrupt/``
    Chunk files that failed their check when the sweep was resumed (wrong size
    or SHA-256, or not in the journal), moved here as ``<name>.<UTC time>``
    and never deleted.

Names starting with ``.`` or ``_`` are ignored by ``pandas.read_parquet(DIR)``
(pyarrow's dataset discovery skips them), so the directory reads as one table.
:func:`verify_results_directory` checks every chunk against the journal before
:func:`newtonform.sweep.results.read_results` reads it.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import re
import shlex
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .._atomic import writing
from ..exceptions import InputError, NewtonformError
from ..formation import Formation

__all__ = [
    "MANIFEST",
    "JOURNAL",
    "CORRUPT",
    "LOCK",
    "FORMAT_VERSION",
    "ChunkRecord",
    "IncompleteSweepError",
    "SweepCompleteness",
    "check_complete",
    "chunk_trials",
    "sweep_completeness",
    "ResultsDirectoryError",
    "SweepError",
    "SweepPath",
    "SweepStore",
    "chunk_file_name",
    "chunk_problem",
    "check_scheduler_address",
    "file_digest",
    "formation_fingerprint",
    "manifest_hash",
    "read_journal",
    "read_manifest",
    "run_chunks",
    "limit_numba_threads",
    "available_cores",
    "manifest_document",
    "manifest_differences",
    "sweep_identity",
    "verify_results_directory",
    "write_atomic",
]

#: Manifest file name (leading underscore: ignored by ``pandas.read_parquet``).
MANIFEST = "_sweep.json"
#: Checksum journal file name: one JSON line per committed chunk.
JOURNAL = "_sweep.sha256.jsonl"
#: Directory inside the results directory that damaged chunk files are moved to.
CORRUPT = "_corrupt"
#: Lock file name.
LOCK = "_sweep.lock"
#: Version of the directory layout written in the manifest (2: chunk checksums in
#: ``_sweep.sha256.jsonl``, manifest hash over every field).
FORMAT_VERSION = 2

_CHUNK_RE = re.compile(r"cell\d{5,}-trials\d{7,}-\d{7,}\.parquet")
_TEMP_RE = re.compile(r"\.(?:cell\d+-trials\d+-\d+\.parquet|_sweep\.json)\.\d+\.tmp")
_SHA_RE = re.compile(r"[0-9a-f]{64}")
#: Said after a failed write of a results directory's file (a full disk).
_RESUME_NOTE = "the chunks written before are kept; free space and run the same sweep again to finish it"
#: Fields of the manifest that do not decide which sweep it is.
_NOT_IDENTITY = ("hash", "newtonform_version")


class ResultsDirectoryError(InputError):
    """The results directory belongs to another sweep, holds foreign files or is damaged."""


class SweepError(NewtonformError, RuntimeError):
    """A sweep could not run: results directory busy, scheduler unreachable, task failed."""


def chunk_file_name(cell_index: int, start: int, stop: int) -> str:
    """File name of the chunk holding trials ``start .. stop - 1`` of cell ``cell_index``."""
    return f"cell{cell_index:05d}-trials{start:07d}-{stop - 1:07d}.parquet"


def formation_fingerprint(formation: Formation) -> str:
    """SHA-256 of a formation's distances, adjacency and template (its geometry), and its robot radius.

    The radius enters only when it is positive, so the fingerprints of point robots are
    those of before radii existed.
    """
    h = hashlib.sha256()
    for arr in (formation.distances, formation.adjacency, formation.template):
        a = np.ascontiguousarray(arr)
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    if getattr(formation, "robot_radius", 0.0) > 0:
        h.update(f"robot_radius={formation.robot_radius!r}".encode())
    return h.hexdigest()


def _canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _sha256_of(obj) -> str:
    return hashlib.sha256(_canonical(obj).encode()).hexdigest()


def manifest_hash(doc: dict) -> str:
    """SHA-256 of every field of a manifest except ``hash``, in canonical JSON.

    Stored as the manifest's ``hash``: an edit of any field (``spec``,
    ``n_trials``, ``columns``, ...) no longer matches it.
    """
    return _sha256_of({k: v for k, v in doc.items() if k != "hash"})


def sweep_identity(doc: dict) -> str:
    """SHA-256 of the fields of a manifest that decide which sweep it is.

    Every field except ``hash`` and ``newtonform_version``: two manifests with
    the same identity describe the same chunks, whichever version wrote them.
    Each line of the checksum journal carries it.
    """
    return _sha256_of({k: v for k, v in doc.items() if k not in _NOT_IDENTITY})


def write_atomic(final: Path, write: Callable, *, before_rename: Callable | None = None) -> None:
    """Write ``final`` by calling ``write(binary_file)`` on a temporary file, then renaming it.

    The temporary file is ``.<name>.<pid>.tmp`` beside ``final`` (ignored by
    pyarrow); it is flushed to disk before ``os.replace``, so ``final`` either
    does not exist or is complete. ``before_rename()``, if given, is called
    between the two (the temporary file is removed if it raises).
    """
    final = Path(final)
    tmp = final.with_name(f".{final.name}.{os.getpid()}.tmp")
    try:
        with writing(final, _RESUME_NOTE):  # an OSError (a full disk) names the file
            with open(tmp, "wb") as fh:
                write(fh)
                fh.flush()
                os.fsync(fh.fileno())
            if before_rename is not None:
                before_rename()
            os.replace(tmp, final)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(final.parent)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory handles
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


# -- the manifest ---------------------------------------------------------------------
def manifest_document(manifest: dict) -> dict:
    """The manifest ``manifest`` as written: with ``kind``, ``format`` and ``hash`` filled in."""
    doc = {"kind": "newtonform-sweep", "format": FORMAT_VERSION, **manifest}
    doc.pop("hash", None)
    doc["hash"] = manifest_hash(doc)
    return doc


def _parse_manifest(path: Path) -> dict | None:
    """The manifest at ``path`` (not checked against its hash), or None if there is none."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except UnicodeDecodeError:
        raise ResultsDirectoryError(f"{path} is not UTF-8 text; it is not a sweep manifest") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ResultsDirectoryError(f"{path} is not valid JSON ({exc}); it is not a sweep manifest") from None
    if not isinstance(doc, dict) or doc.get("kind") != "newtonform-sweep":
        raise ResultsDirectoryError(f"{path} is not a newtonform sweep manifest")
    if doc.get("format") != FORMAT_VERSION:
        raise ResultsDirectoryError(
            f"{path} has layout format {doc.get('format')!r} (written by newtonform "
            f"{doc.get('newtonform_version', '?')}); this version of newtonform reads format "
            f"{FORMAT_VERSION}, which records a SHA-256 of every chunk in {JOURNAL}: finish or read "
            f"that sweep with the version that wrote it, read its files unchecked with "
            f"pandas.read_parquet, or run the sweep again into a new results directory"
        )
    return doc


def _hash_ok(doc: dict) -> bool:
    try:
        return manifest_hash(doc) == doc.get("hash")
    except (TypeError, ValueError):  # NaN or other values canonical JSON refuses
        return False


def read_manifest(results_dir) -> dict | None:
    """The manifest of a results directory as a dict, or None if it has none.

    Raises
    ------
    ResultsDirectoryError
        If the manifest is not valid JSON, not a newtonform sweep manifest, of
        another layout format, or does not match its hash (any field edited by
        hand or damaged).
    """
    path = Path(results_dir) / MANIFEST
    doc = _parse_manifest(path)
    if doc is not None and not _hash_ok(doc):
        raise ResultsDirectoryError(
            f"{path} does not match its own hash: it was edited or damaged; restore it, or move it "
            f"out of the directory (e.g. into {path.parent / CORRUPT}) and run the same "
            f"'newtonform sweep' command again to write it anew"
        )
    return doc


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def manifest_differences(old: dict, new: dict) -> list[str]:
    """Human-readable differences between two manifests.

    The fields of their specs; if those agree, their formations' geometry; if
    that agrees too, the other fields (counts, columns, ...), except
    ``newtonform_version`` and ``hash``.
    """

    def part(doc, key):
        value = doc.get(key)
        return value if isinstance(value, dict) else {}

    diffs = []
    o, n = part(old, "spec"), part(new, "spec")
    for key in sorted(set(o) | set(n)):
        if o.get(key) != n.get(key):
            diffs.append(f"{key}: {_short(o.get(key))} there, {_short(n.get(key))} here")
    if not diffs:
        of, nf = part(old, "formations"), part(new, "formations")
        for name in sorted(set(of) | set(nf)):
            if of.get(name) != nf.get(name):
                diffs.append(f"formation {name!r}: its geometry differs from the recorded one")
    if not diffs:
        for key in sorted((set(old) | set(new)) - {"spec", "formations", *_NOT_IDENTITY}):
            if old.get(key) != new.get(key):
                diffs.append(f"{key}: {_short(old.get(key))} there, {_short(new.get(key))} here")
    return diffs


# -- the checksum journal -------------------------------------------------------------
class ChunkRecord(NamedTuple):
    """A line of the checksum journal: what a committed chunk file must be."""

    sha256: str
    bytes: int
    sweep: str


def _parse_record(line: bytes) -> tuple[str, ChunkRecord] | None:
    try:
        rec = json.loads(line)
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None
    if not isinstance(rec, dict):
        return None
    name, sha, size, sweep = rec.get("name"), rec.get("sha256"), rec.get("bytes"), rec.get("sweep")
    if not (
        isinstance(name, str)
        and _CHUNK_RE.fullmatch(name)
        and isinstance(sha, str)
        and _SHA_RE.fullmatch(sha)
        and type(size) is int
        and size >= 0
        and isinstance(sweep, str)
    ):
        return None
    return name, ChunkRecord(sha, size, sweep)


def read_journal(results_dir) -> dict[str, ChunkRecord]:
    """The committed chunks recorded in a results directory's checksum journal.

    Returns
    -------
    dict
        Chunk file name -> :class:`ChunkRecord`, from the last line naming it.
        Lines that are not complete records (the torn last line of a process
        killed while appending, or a damaged line) are skipped: their chunks
        count as not committed.
    """
    try:
        data = (Path(results_dir) / JOURNAL).read_bytes()
    except FileNotFoundError:
        return {}
    records = {}
    for line in data.split(b"\n"):
        parsed = _parse_record(line) if line.strip() else None
        if parsed is not None:
            records[parsed[0]] = parsed[1]
    return records


def file_digest(path) -> tuple[str, int]:
    """SHA-256 (hex) and size in bytes of a file."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        while block := fh.read(1 << 20):
            h.update(block)
            size += len(block)
    return h.hexdigest(), size


def chunk_problem(
    path, record: ChunkRecord | None, identity: str, records: dict[str, ChunkRecord] | None = None
) -> str | None:
    """What is wrong with a chunk file given its journal record, or None if it is intact.

    Parameters
    ----------
    path : path-like
        The chunk file.
    record : ChunkRecord or None
        Its entry in the journal (:func:`read_journal`), None if it has none.
    identity : str
        :func:`sweep_identity` of the sweep it must belong to.
    records : dict, optional
        The whole journal: a file whose bytes are those recorded for another chunk
        is then named as swapped with that chunk, or a copy of it, rather than as
        truncated or damaged.
    """
    if record is not None and record.sweep != identity:
        return f"recorded in {JOURNAL} for another sweep"
    digest, size = file_digest(path)
    if record is not None and size == record.bytes and digest == record.sha256:
        return None
    name = Path(path).name
    other = next(
        (
            n
            for n, r in (records or {}).items()
            if n != name and r.sweep == identity and r.sha256 == digest and r.bytes == size
        ),
        None,
    )
    if other is not None:
        twin = Path(path).with_name(other)
        mine = (records or {}).get(name)
        swapped = mine is not None and twin.is_file() and file_digest(twin) == (mine.sha256, mine.bytes)
        how = f"it was swapped with {other}" if swapped else f"{other} was copied over it"
        return f"it holds the bytes recorded in {JOURNAL} for chunk {other} ({how})"
    if record is None:
        return (
            f"not recorded in {JOURNAL} (its writer stopped before recording it, or the file was "
            "put there by hand)"
        )
    if size != record.bytes:
        return f"{size} bytes where {record.bytes} were written (truncated or appended to)"
    return f"its SHA-256 differs from the one recorded in {JOURNAL} (the file is damaged)"


def verify_results_directory(results_dir, files: Iterable) -> dict | None:
    """Check result files of a sweep's results directory before they are read.

    A directory with a newtonform manifest (or a checksum journal) is a sweep's:
    its manifest must match its hash and every file must be a chunk whose size
    and SHA-256 match its line in the journal. A directory without either (plain
    Parquet files, or a ``_sweep.json`` that newtonform did not write) is not
    checked.

    Parameters
    ----------
    results_dir : path-like
    files : iterable of path-like
        The files that will be read, inside ``results_dir``.

    Returns
    -------
    dict or None
        The manifest, or None for a directory that is not a sweep's.

    Raises
    ------
    ResultsDirectoryError
        Naming the first bad file, what is wrong with it and how to repair it.
    """
    root = Path(os.fspath(results_dir))
    has_journal = (root / JOURNAL).exists()
    try:
        doc = read_manifest(root)
    except ResultsDirectoryError:
        if not has_journal and _foreign_manifest(root / MANIFEST):
            return None  # a _sweep.json that newtonform did not write: plain Parquet files
        raise
    if doc is None:
        if not has_journal:
            return None
        raise ResultsDirectoryError(
            f"results directory {root} has {JOURNAL} but no {MANIFEST} (moved or deleted): run the "
            f"same 'newtonform sweep' command again with --results {root} to write it anew"
        )
    records, identity = read_journal(root), sweep_identity(doc)
    bad = []
    for f in map(Path, files):
        rel = f.relative_to(root)
        if len(rel.parts) != 1 or not _CHUNK_RE.fullmatch(f.name):
            raise ResultsDirectoryError(
                f"{f} is not a chunk file of the sweep recorded in {root / MANIFEST}; move it out of {root}"
            )
        problem = chunk_problem(f, records.get(f.name), identity, records)
        if problem is not None:
            bad.append((f, problem))
    if bad:
        more = f" (and {len(bad) - 1} more damaged chunk file(s))" if len(bad) > 1 else ""
        raise ResultsDirectoryError(
            f"{bad[0][0]}: {bad[0][1]}{more}; to repair it, run the same 'newtonform sweep' command "
            f"again with --results {root}, or newtonform sweep --resume {shlex.quote(str(root))}: it "
            f"moves damaged chunks into {root / CORRUPT} and computes them again"
        )
    return doc


class IncompleteSweepError(ResultsDirectoryError):
    """A sweep's results directory lacks trials: chunks were deleted, or the sweep did not finish."""


class SweepCompleteness(NamedTuple):
    """How many of a sweep's trials its results directory holds (:func:`sweep_completeness`).

    ``total_trials`` is the manifest's ``n_trials``, ``present_trials`` the trials in
    the chunk files present; ``deleted`` names the chunk files the checksum journal
    records as written that are absent, ``unwritten_chunks`` counts the chunks neither
    present nor recorded (the sweep stopped before writing them); ``results_dir`` is
    the directory.
    """

    total_trials: int
    present_trials: int
    deleted: tuple[str, ...]
    unwritten_chunks: int
    results_dir: str

    @property
    def missing_trials(self) -> int:
        return self.total_trials - self.present_trials

    @property
    def complete(self) -> bool:
        return self.missing_trials == 0

    def resume_command(self) -> str:
        """The command that computes the missing trials."""
        return f"newtonform sweep --resume {shlex.quote(self.results_dir)}"

    def reasons(self) -> str:
        """Why trials are missing: chunk files deleted, chunks never written."""
        why = []
        if self.deleted:
            why.append(
                f"{len(self.deleted)} chunk file(s) recorded in {JOURNAL} as written are gone "
                f"(deleted or moved, e.g. {self.deleted[0]})"
            )
        if self.unwritten_chunks:
            why.append(
                f"{self.unwritten_chunks} chunk(s) were never written (the sweep was stopped before "
                "it finished, or is still running)"
            )
        return "; ".join(why)

    def describe(self, alternative: str = "") -> str:
        """One line: how many trials are missing, why, and (last) the command that finishes them.

        ``alternative`` (what else can be done) comes before the command.
        """
        return (
            f"results directory {self.results_dir} holds {self.present_trials} of the sweep's "
            f"{self.total_trials} trials: {self.missing_trials} are missing ({self.reasons()}); "
            f"{alternative + ', or ' if alternative else ''}finish them with: {self.resume_command()}"
        )


def chunk_trials(name: str) -> int:
    """Trials in the chunk file ``name`` (:func:`chunk_file_name`)."""
    m = re.fullmatch(r"cell\d+-trials(\d+)-(\d+)\.parquet", name)
    if m is None:
        raise ValueError(f"{name!r} is not a chunk file name")
    return int(m.group(2)) - int(m.group(1)) + 1


def sweep_completeness(results_dir, doc: dict, files: Iterable) -> SweepCompleteness:
    """Compare the chunk files present with the sweep's manifest ``doc`` and its journal.

    Parameters
    ----------
    results_dir : path-like
    doc : dict
        The directory's manifest (:func:`read_manifest`).
    files : iterable of path-like
        The chunk files present (checked by :func:`verify_results_directory`).
    """
    root = Path(os.fspath(results_dir))
    present = {Path(f).name for f in files}
    identity = sweep_identity(doc)
    recorded = {n for n, r in read_journal(root).items() if r.sweep == identity}
    deleted = tuple(sorted(recorded - present))
    n_chunks, total = doc.get("n_chunks"), doc.get("n_trials")
    if type(n_chunks) is not int or type(total) is not int:  # the hash matched: written so
        raise ResultsDirectoryError(f"{root / MANIFEST} has no chunk or trial count")
    return SweepCompleteness(
        total_trials=total,
        present_trials=sum(chunk_trials(n) for n in present),
        deleted=deleted,
        unwritten_chunks=max(0, n_chunks - len(present) - len(deleted)),
        results_dir=str(root),
    )


def check_complete(results_dir, doc: dict, files: Iterable, *, allow_partial: bool = False):
    """:func:`sweep_completeness`, raising :class:`IncompleteSweepError` for a partial sweep.

    With ``allow_partial`` a partial sweep is returned (its ``missing_trials`` say how
    many trials are missing) instead of refused.
    """
    state = sweep_completeness(results_dir, doc, files)
    if not state.complete and not allow_partial:
        raise IncompleteSweepError(
            state.describe(
                f"read the {state.present_trials} trial(s) there as they are with --allow-partial "
                "(allow_partial=True in Python)"
            )
        )
    return state


def _foreign_manifest(path: Path) -> bool:
    """Whether ``path`` is a JSON object that does not claim to be a newtonform sweep manifest."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    return isinstance(doc, dict) and doc.get("kind") != "newtonform-sweep"


def _move_aside(path: Path, name: str) -> Path:
    """Move chunk file ``path / name`` to ``path / CORRUPT / <name>.<UTC time>``; never overwrites."""
    corrupt = path / CORRUPT
    corrupt.mkdir(exist_ok=True)
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    target, i = corrupt / f"{name}.{stamp}", 1
    while os.path.lexists(target):
        i += 1
        target = corrupt / f"{name}.{stamp}-{i}"
    os.rename(path / name, target)
    _fsync_dir(corrupt)
    _fsync_dir(path)
    return target


class SweepStore:
    """An open, locked results directory (use :meth:`open`; a context manager).

    Attributes
    ----------
    path : pathlib.Path
    done : set of str
        Chunk file names present and intact (size and SHA-256 as recorded in the
        journal) when the store was opened, and those written since.
    moved : dict
        Chunk file name -> where :meth:`open` moved it (in ``path / CORRUPT``)
        because it failed its check; those chunks are not in ``done``.
    """

    def __init__(
        self,
        path: Path,
        lock_file,
        done: set[str],
        names: frozenset[str],
        manifest_text: str | None,
        created: bool,
        identity: str = "",
        moved: dict[str, Path] | None = None,
    ):
        self.path = path
        self.done = done
        self.moved = dict(moved or {})
        self._names = names
        self._lock = lock_file
        self._manifest_text = manifest_text  # None once the manifest is on disk
        self._created = created
        self._identity = identity
        self._journal_torn = _ends_torn(path / JOURNAL)

    @classmethod
    def open(cls, results_dir, manifest: dict, names: Iterable[str]) -> SweepStore:
        """Create or reopen a results directory for the sweep described by ``manifest``.

        On reopening, every chunk file present is checked against the checksum
        journal; one that is not recorded there, or whose size or SHA-256
        differs, is moved into ``CORRUPT`` (see :attr:`moved`) and will be
        written again. A directory whose manifest is missing but whose journal
        records only chunks of this sweep gets its manifest written again.

        Parameters
        ----------
        results_dir : path-like
        manifest : dict
            With keys ``spec`` and ``formations`` (fingerprints) at least; ``kind``,
            ``format`` and ``hash`` are filled in.
        names : iterable of str
            Every chunk file name of the sweep.

        Raises
        ------
        ResultsDirectoryError
            If the directory holds a different sweep, or files that are not this
            sweep's, or is a file, or its manifest was edited or is damaged.
        SweepError
            If another process is writing to it.
        """
        path = Path(results_dir)
        if path.exists() and not path.is_dir():
            raise ResultsDirectoryError(f"results path {path} exists and is not a directory")
        created = not path.exists()
        path.mkdir(parents=True, exist_ok=True)
        doc = manifest_document(manifest)
        identity = sweep_identity(doc)
        text = json.dumps(doc, indent=2, sort_keys=True, allow_nan=False) + "\n"
        names = frozenset(names)
        lock_existed = (path / LOCK).exists()
        lock = _lock(path)
        moved: dict[str, Path] = {}
        adopted = None
        try:
            old = _parse_manifest(path / MANIFEST)
            entries = os.listdir(path)
            records = read_journal(path)
            if old is not None and not _hash_ok(old):
                diffs = manifest_differences(old, doc)
                raise ResultsDirectoryError(
                    f"{path / MANIFEST} does not match its own hash: it was edited or damaged"
                    f"{' (' + '; '.join(diffs) + ')' if diffs else ''}; restore it, or move it out of "
                    f"the directory (e.g. into {path / CORRUPT}) and run this sweep again: the chunks "
                    f"recorded for it in {JOURNAL} are checked and kept"
                )
            if old is None and records:
                if any(r.sweep != identity for r in records.values()):
                    raise ResultsDirectoryError(
                        f"results directory {path} has no {MANIFEST} and its {JOURNAL} records chunks "
                        "of a different sweep; run this sweep into a new results directory"
                    )
                old = adopted = doc  # the journal shows the directory holds this sweep
            if old is None:
                foreign = sorted(e for e in entries if not e.startswith((".", "_")))
                if foreign:
                    raise ResultsDirectoryError(
                        f"results directory {path} is not empty and has no {MANIFEST}, so it is "
                        f"not a sweep's results directory (it holds {', '.join(foreign[:3])}"
                        f"{', ...' if len(foreign) > 3 else ''}); choose a new results directory"
                    )
            elif sweep_identity(old) != identity:
                diffs = manifest_differences(old, doc)
                raise ResultsDirectoryError(
                    f"results directory {path} holds a different sweep ({'; '.join(diffs)}); "
                    f"run it into a new results directory, or repeat the sweep recorded in "
                    f"{path / MANIFEST} to finish it"
                )
            foreign = sorted(e for e in entries if not e.startswith((".", "_")) and e not in names)
            if foreign:
                raise ResultsDirectoryError(
                    f"results directory {path} holds files that are not chunks of this sweep: "
                    f"{', '.join(foreign[:3])}{', ...' if len(foreign) > 3 else ''}"
                )
            if adopted is not None:  # write the lost manifest again
                write_atomic(path / MANIFEST, lambda fh: fh.write(text.encode("utf-8")))
            for e in entries:
                if _TEMP_RE.fullmatch(e):  # left by a process that was killed mid-write
                    (path / e).unlink(missing_ok=True)
            done = set()
            for e in sorted(entries):
                if e not in names:
                    continue
                if chunk_problem(path / e, records.get(e), identity) is None:
                    done.add(e)
                else:  # damaged or never committed: keep the bytes, compute the chunk again
                    moved[e] = _move_aside(path, e)
        except BaseException:
            if not lock_existed and not moved:  # leave a refused directory as it was
                (path / LOCK).unlink(missing_ok=True)
            lock.close()
            raise
        return cls(path, lock, done, names, text if old is None else None, created, identity, moved)

    def write_chunk(self, name: str, table) -> Path:
        """Write one chunk (a ``pandas.DataFrame``) atomically as ``name`` and record its checksum.

        The Parquet bytes go to a temporary file, flushed to disk; a line with
        their SHA-256 and size is appended to the journal and flushed to disk;
        then the file is renamed into place. Never overwrites.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        if name not in self._names or not _CHUNK_RE.fullmatch(name):
            raise SweepError(f"{name!r} is not a chunk of the sweep in {self.path}")
        final = self.path / name
        if final.exists():
            raise SweepError(f"{final} already exists; result files are never overwritten")
        sink = pa.BufferOutputStream()
        pq.write_table(pa.Table.from_pandas(table, preserve_index=False), sink)
        data = sink.getvalue().to_pybytes()
        if self._manifest_text is not None:
            text = self._manifest_text
            write_atomic(self.path / MANIFEST, lambda fh: fh.write(text.encode("utf-8")))
            self._manifest_text = None
        digest = hashlib.sha256(data).hexdigest()
        write_atomic(
            final, lambda fh: fh.write(data), before_rename=lambda: self._record(name, digest, len(data))
        )
        self.done.add(name)
        return final

    def _record(self, name: str, sha256: str, size: int) -> None:
        """Append a chunk's line to the journal and flush it to disk."""
        line = _canonical({"name": name, "sha256": sha256, "bytes": size, "sweep": self._identity})
        journal = self.path / JOURNAL
        new = not journal.exists()
        with writing(journal, _RESUME_NOTE), open(journal, "ab") as fh:
            # after a torn last line, start on a line of its own
            fh.write((b"\n" if self._journal_torn else b"") + line.encode() + b"\n")
            fh.flush()
            os.fsync(fh.fileno())
        self._journal_torn = False
        if new:
            _fsync_dir(self.path)

    def close(self) -> None:
        """Release the lock; remove the directory again if this store made it and wrote nothing."""
        if self._lock is None:
            return
        if self._created and self._manifest_text is not None:
            (self.path / LOCK).unlink(missing_ok=True)
        self._lock.close()
        self._lock = None
        if self._created and self._manifest_text is not None:
            try:
                self.path.rmdir()
            except OSError:  # not empty after all: leave it
                pass

    def __enter__(self) -> SweepStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class SweepPath(type(Path())):
    """A results directory (a :class:`pathlib.Path`) with what :func:`run_sweep` repaired in it.

    Attributes
    ----------
    moved_aside : tuple of str
        Names of the chunk files that failed their check (size, SHA-256, or not
        recorded in the journal) and were moved into ``self / CORRUPT`` as
        ``<name>.<UTC time>``, then computed again; empty for a path made by
        joining (``p / "x"``).
    """

    moved_aside: tuple[str, ...] = ()

    @classmethod
    def of(cls, path, moved_aside: Iterable[str] = ()) -> SweepPath:
        """``path`` as a :class:`SweepPath` with :attr:`moved_aside` set."""
        p = cls(path)
        p.moved_aside = tuple(moved_aside)
        return p


def _ends_torn(path: Path) -> bool:
    """Whether a file exists, is not empty and does not end with a newline."""
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            if fh.tell() == 0:
                return False
            fh.seek(-1, os.SEEK_END)
            return fh.read(1) != b"\n"
    except FileNotFoundError:
        return False


def _lock(path: Path):
    fh = open(path / LOCK, "a+b")  # noqa: SIM115 - held open for the store's lifetime
    try:
        import fcntl
    except ImportError:  # pragma: no cover - no flock on this platform: no locking
        return fh
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.close()
        raise SweepError(
            f"another process is writing sweep results to {path} (it holds {path / LOCK}); "
            "wait for it to finish"
        ) from None
    return fh


# -- running chunks -----------------------------------------------------------------
def check_scheduler_address(address: str) -> str:
    """Refuse a Dask scheduler address that cannot name a scheduler (before any connection).

    A partly built ``distributed.Client`` prints a traceback when it is collected, so
    malformed addresses are refused here, where they enter, with one message.
    """
    from distributed.comm.addressing import parse_address, parse_host_port

    text = address.strip() if isinstance(address, str) else address
    try:
        if not isinstance(text, str) or not text or any(c.isspace() for c in text):
            raise ValueError("expected an address like tcp://HOST:8786")
        scheme, loc = parse_address(text)
        if scheme in ("tcp", "tls", "ws", "wss"):
            parse_host_port(loc)
    except ValueError as exc:
        raise InputError(f"The Dask scheduler address {address!r} is not valid: {exc}") from None
    return text


def run_chunks(
    task: Callable,
    chunks: Sequence,
    done: Callable,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    threads: bool = False,
) -> None:
    """Run ``task(chunk, numba_threads)`` for every chunk; call ``done(chunk, result)`` as each ends.

    Parameters
    ----------
    task : callable
        Importable by the workers (a module-level function or a partial of one).
    chunks : sequence
    done : callable
        Called in this process, in completion order.
    workers : int, optional
        ``0``: run in this process, one chunk after another (``numba_threads`` is
        None: the process's setting is kept). ``None`` or ``K >= 1``: a local
        cluster of ``min(K or cores, len(chunks))`` single-threaded worker
        processes on 127.0.0.1, dashboard off; each task may use
        ``cores // workers`` numba threads.
    scheduler : str, optional
        Address of an existing Dask scheduler; tasks use one numba thread.
    threads : bool, default False
        With ``workers`` ``None`` or ``K >= 1`` and no scheduler: run the chunks
        one after another in this process, each on ``K`` (default: every core)
        numba threads, instead of starting worker processes. For tasks whose
        work is in multi-threaded compiled code this is the faster local choice:
        nothing to start, nothing to send between processes.

    Raises
    ------
    SweepError
        If the scheduler is unreachable or a task fails with an error that is
        not a :class:`~newtonform.exceptions.NewtonformError` (those propagate).
    """
    if workers == 0:
        for chunk in chunks:
            done(chunk, task(chunk, None))
        return
    if threads and scheduler is None:
        _run_here_threaded(task, chunks, done, workers or available_cores())
        return
    from distributed import Client, LocalCluster

    if scheduler is not None:
        check_scheduler_address(scheduler)
        try:
            client = Client(scheduler, set_as_default=False)
        except (OSError, ValueError) as exc:
            raise SweepError(f"cannot connect to the Dask scheduler at {scheduler!r}: {exc}") from None
        with client:
            _run_on(client, task, chunks, 1, done)
        return
    import dask
    from dask.system import CPU_COUNT

    n = min(workers or CPU_COUNT, len(chunks))
    # Dask's nannies start workers with MALLOC_TRIM_THRESHOLD_=65536, which makes the
    # simulation's many short-lived NumPy temporaries about 30% slower; the tasks hold
    # little memory, so the workers keep glibc's default (the nannies read this at start).
    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}))
    environ.pop("MALLOC_TRIM_THRESHOLD_", None)
    cluster = client = None
    interrupted = False
    try:
        with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}), _sigint_deferred():
            # the worker processes start with SIGINT blocked: Ctrl-C reaches only this process,
            # which shuts the cluster down (no tracebacks from every worker); one pressed while
            # they start is delivered here once they are up
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                silence_logs=logging.ERROR,
                # no dashboard; the scheduler's remaining HTTP routes on a free local port
                scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            )
        client = Client(cluster, set_as_default=False)
        _run_on(client, task, chunks, max(1, CPU_COUNT // n), done)
    except KeyboardInterrupt:  # Ctrl-C, or SIGTERM as the command line turns it into one
        interrupted = True
        raise
    finally:
        with _quiet_dask() if interrupted else contextlib.nullcontext():
            _shut_down(client, cluster, interrupted)


def available_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def _run_here_threaded(task: Callable, chunks: Sequence, done: Callable, n_threads: int) -> None:
    """:func:`run_chunks` in this process, each task on ``n_threads`` numba threads (then restored)."""
    import numba

    before = numba.get_num_threads()
    try:
        for chunk in chunks:
            done(chunk, task(chunk, n_threads))
    finally:
        numba.set_num_threads(before)


@contextlib.contextmanager
def _sigint_deferred():
    """Defer SIGINT while worker processes start, and start them with SIGINT blocked.

    Within, SIGINT is blocked in the calling (main) thread, whose mask the threads and
    processes started meanwhile inherit: the worker processes never see Ctrl-C (it is
    for this process, which shuts them down). A SIGINT that reaches this process
    meanwhile (through another thread) is only recorded, and raised as
    KeyboardInterrupt when the block ends. Outside the main thread nothing changes.
    """
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    got = []
    old_handler = signal.signal(signal.SIGINT, lambda signum, frame: got.append(signum))
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)  # runs the handler of a pending one
        signal.signal(signal.SIGINT, old_handler)
    if got:
        raise KeyboardInterrupt


def _shut_down(client, cluster, interrupted: bool) -> None:
    """Close the client and the local cluster; after an interrupt, stop the workers first.

    Closing the scheduler under workers that are still running a task makes each of them
    log its lost heartbeat and connection; after an interrupt the worker processes are
    ended at once instead (their tasks' results are not wanted), then the scheduler.
    """
    if interrupted and cluster is not None:
        for w in list(getattr(cluster, "workers", {}).values()):
            proc = getattr(getattr(w, "process", None), "process", None)  # the nanny's worker process
            with contextlib.suppress(Exception):
                if proc is not None and proc.is_alive():
                    proc.kill()
    try:
        if client is not None:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


@contextlib.contextmanager
def _quiet_dask():
    """Silence Dask's loggers while a cluster is torn down after an interrupt."""
    names = ("distributed", "tornado", "asyncio")
    loggers = [logging.getLogger(n) for n in names]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


def _run_on(client, task, chunks, numba_threads, done) -> None:
    from distributed import as_completed

    pending = {client.submit(task, c, numba_threads, pure=False): c for c in chunks}
    try:
        for fut in as_completed(list(pending), loop=client.loop):
            chunk = pending.pop(fut)
            try:
                result = fut.result()
            except NewtonformError:
                raise
            except Exception as exc:
                raise SweepError(f"{chunk!r} failed on a Dask worker: {type(exc).__name__}: {exc}") from exc
            finally:
                fut.release()
            done(chunk, result)
    finally:
        if pending:
            client.cancel(list(pending))


def limit_numba_threads(n: int) -> None:
    """Use at most ``n`` numba threads in the calling thread, if numba is installed.

    ``numba.set_num_threads`` is thread-local, so a Dask task calls this itself.
    """
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a dependency
        return
    try:
        numba.set_num_threads(max(1, min(int(n), int(numba.config.NUMBA_NUM_THREADS))))
    except (ValueError, RuntimeError):  # pragma: no cover - no usable threading layer
        pass
