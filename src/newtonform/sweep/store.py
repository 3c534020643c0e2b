"""Where a sweep's chunks run and where their results go.

:func:`run_chunks` runs chunk tasks in this process, on a local Dask cluster or
on an existing one, and hands each result over as soon as it completes;
:class:`SweepStore` keeps the results directory.

A sweep's results directory holds

``_sweep.json``
    The manifest: the sweep's specification (as JSON), a fingerprint of every
    formation's geometry and a hash of both. Written once, just before the
    first chunk.
``_sweep.lock``
    Locked (``flock``) by the process writing results; the kernel releases it
    when that process ends, however it ends.
``cell00003-trials0000100-0000199.parquet``
    One Parquet file per completed chunk (trials 100..199 of cell 3), written
    to a temporary name starting with ``.`` and renamed into place, so a file
    that exists is complete. Files are never overwritten.

Names starting with ``.`` or ``_`` are ignored by ``pandas.read_parquet(DIR)``
(pyarrow's dataset discovery skips them), so the directory reads as one table.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from ..exceptions import InputError, NewtonformError
from ..formation import Formation

__all__ = [
    "MANIFEST",
    "LOCK",
    "FORMAT_VERSION",
    "ResultsDirectoryError",
    "SweepError",
    "SweepStore",
    "chunk_file_name",
    "formation_fingerprint",
    "read_manifest",
    "run_chunks",
    "limit_numba_threads",
    "write_atomic",
]

#: Manifest file name (leading underscore: ignored by ``pandas.read_parquet``).
MANIFEST = "_sweep.json"
#: Lock file name.
LOCK = "_sweep.lock"
#: Version of the directory layout written in the manifest.
FORMAT_VERSION = 1

_CHUNK_RE = re.compile(r"cell\d{5,}-trials\d{7,}-\d{7,}\.parquet")
_TEMP_RE = re.compile(r"\.(?:cell\d+-trials\d+-\d+\.parquet|_sweep\.json)\.\d+\.tmp")


class ResultsDirectoryError(InputError):
    """The results directory belongs to another sweep or holds foreign files."""


class SweepError(NewtonformError, RuntimeError):
    """A sweep could not run: results directory busy, scheduler unreachable, task failed."""


def chunk_file_name(cell_index: int, start: int, stop: int) -> str:
    """File name of the chunk holding trials ``start .. stop - 1`` of cell ``cell_index``."""
    return f"cell{cell_index:05d}-trials{start:07d}-{stop - 1:07d}.parquet"


def formation_fingerprint(formation: Formation) -> str:
    """SHA-256 of a formation's distances, adjacency and template (its geometry)."""
    h = hashlib.sha256()
    for arr in (formation.distances, formation.adjacency, formation.template):
        a = np.ascontiguousarray(arr)
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def content_hash(spec: dict, fingerprints: dict) -> str:
    """SHA-256 of a spec dict and formation fingerprints in canonical JSON."""
    return hashlib.sha256(_canonical({"spec": spec, "formations": fingerprints}).encode()).hexdigest()


def write_atomic(final: Path, write: Callable) -> None:
    """Write ``final`` by calling ``write(binary_file)`` on a temporary file, then renaming it.

    The temporary file is ``.<name>.<pid>.tmp`` beside ``final`` (ignored by
    pyarrow); it is flushed to disk before ``os.replace``, so ``final`` either
    does not exist or is complete.
    """
    final = Path(final)
    tmp = final.with_name(f".{final.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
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


def read_manifest(results_dir) -> dict | None:
    """The manifest of a results directory as a dict, or None if it has none.

    Raises
    ------
    ResultsDirectoryError
        If the manifest is not valid JSON, not a newtonform sweep manifest, or
        its hash does not match its content (edited by hand).
    """
    path = Path(results_dir) / MANIFEST
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ResultsDirectoryError(f"{path} is not valid JSON ({exc}); it is not a sweep manifest") from None
    if not isinstance(doc, dict) or doc.get("kind") != "newtonform-sweep":
        raise ResultsDirectoryError(f"{path} is not a newtonform sweep manifest")
    if doc.get("format") != FORMAT_VERSION:
        raise ResultsDirectoryError(
            f"{path} has layout format {doc.get('format')!r}; this version of newtonform reads "
            f"format {FORMAT_VERSION}"
        )
    try:
        ok = content_hash(doc["spec"], doc["formations"]) == doc["hash"]
    except (KeyError, TypeError, ValueError):
        ok = False
    if not ok:
        raise ResultsDirectoryError(f"{path} does not match its own hash: it was edited or damaged")
    return doc


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def manifest_differences(old: dict, new: dict) -> list[str]:
    """Human-readable differences between two manifests' specs and formations."""
    diffs = []
    o, n = old["spec"], new["spec"]
    for key in sorted(set(o) | set(n)):
        if o.get(key) != n.get(key):
            diffs.append(f"{key}: {_short(o.get(key))} there, {_short(n.get(key))} here")
    if not diffs:
        for name in sorted(set(old["formations"]) | set(new["formations"])):
            if old["formations"].get(name) != new["formations"].get(name):
                diffs.append(f"formation {name!r}: its geometry differs from the recorded one")
    return diffs


class SweepStore:
    """An open, locked results directory (use :meth:`open`; a context manager).

    Attributes
    ----------
    path : pathlib.Path
    done : set of str
        Chunk file names already present when the store was opened.
    """

    def __init__(
        self,
        path: Path,
        lock_file,
        done: set[str],
        names: frozenset[str],
        manifest_text: str | None,
        created: bool,
    ):
        self.path = path
        self.done = done
        self._names = names
        self._lock = lock_file
        self._manifest_text = manifest_text  # None once the manifest is on disk
        self._created = created

    @classmethod
    def open(cls, results_dir, manifest: dict, names: Iterable[str]) -> SweepStore:
        """Create or reopen a results directory for the sweep described by ``manifest``.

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
            sweep's, or is a file.
        SweepError
            If another process is writing to it.
        """
        path = Path(results_dir)
        if path.exists() and not path.is_dir():
            raise ResultsDirectoryError(f"results path {path} exists and is not a directory")
        created = not path.exists()
        path.mkdir(parents=True, exist_ok=True)
        doc = {"kind": "newtonform-sweep", "format": FORMAT_VERSION, **manifest}
        doc["hash"] = content_hash(doc["spec"], doc["formations"])
        names = frozenset(names)
        lock_existed = (path / LOCK).exists()
        lock = _lock(path)
        text = None
        try:
            old = read_manifest(path)
            entries = os.listdir(path)
            if old is None:
                foreign = sorted(e for e in entries if not e.startswith((".", "_")))
                if foreign:
                    raise ResultsDirectoryError(
                        f"results directory {path} is not empty and has no {MANIFEST}, so it is "
                        f"not a sweep's results directory (it holds {', '.join(foreign[:3])}"
                        f"{', ...' if len(foreign) > 3 else ''}); choose a new results directory"
                    )
                text = json.dumps(doc, indent=2, sort_keys=True, allow_nan=False) + "\n"
            elif old["hash"] != doc["hash"]:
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
            for e in entries:
                if _TEMP_RE.fullmatch(e):  # left by a process that was killed mid-write
                    (path / e).unlink(missing_ok=True)
            done = {e for e in entries if e in names}
        except BaseException:
            if not lock_existed:  # leave a refused directory as it was
                (path / LOCK).unlink(missing_ok=True)
            lock.close()
            raise
        return cls(path, lock, done, names, text if old is None else None, created)

    def write_chunk(self, name: str, table) -> Path:
        """Write one chunk (a ``pandas.DataFrame``) atomically as ``name``; never overwrites."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        if name not in self._names or not _CHUNK_RE.fullmatch(name):
            raise SweepError(f"{name!r} is not a chunk of the sweep in {self.path}")
        final = self.path / name
        if final.exists():
            raise SweepError(f"{final} already exists; result files are never overwritten")
        arrow = pa.Table.from_pandas(table, preserve_index=False)
        if self._manifest_text is not None:
            text = self._manifest_text
            write_atomic(self.path / MANIFEST, lambda fh: fh.write(text.encode("utf-8")))
            self._manifest_text = None
        write_atomic(final, lambda fh: pq.write_table(arrow, fh))
        self.done.add(name)
        return final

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
def run_chunks(
    task: Callable,
    chunks: Sequence,
    done: Callable,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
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
    from distributed import Client, LocalCluster

    if scheduler is not None:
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
    with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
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
    with cluster, Client(cluster, set_as_default=False) as client:
        _run_on(client, task, chunks, max(1, CPU_COUNT // n), done)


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
