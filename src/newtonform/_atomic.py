"""Outputs written whole or not at all.

Every file newtonform writes goes to a temporary name beside its target and is renamed
over it only once it is complete (``os.replace`` is atomic on one file system), so a
failure part way (a full disk, an error, Ctrl-C) leaves no half-written file and keeps
an earlier complete file of that name.

* :func:`atomic_path` does it for one file: it yields the temporary path to write.
* :class:`StagedDirectory` does it for the files of an output directory (``simulate``,
  ``navigate``, ``reproduce``, ``report``): they are written into a hidden staging
  directory and moved into place together once every one is complete. A new output
  directory appears in one rename; into an existing one each file is renamed, after all
  of them were written. Files of the directory that the run does not write are kept.
* :func:`writing` turns an :class:`OSError` of a write into an
  :class:`~newtonform.exceptions.OutputError` whose message names the target file
  (not the temporary one) and says that nothing was written under that name.

Temporary names start with ``.`` and hold the writing process's id; a staging
directory left by a process that was killed is removed by the next write into the
same directory.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .exceptions import OutputError

__all__ = [
    "NOTHING_WRITTEN",
    "atomic_path",
    "writing",
    "write_error",
    "shown_path",
    "StagedDirectory",
    "staged_directory",
]

#: Marker in the names of staging directories (``.<name>.partial-<pid>-<random>``).
_STAGE_MARK = ".partial-"

#: Active staging directories: staging root -> the directory it becomes (for messages).
_STAGES: dict[Path, Path] = {}


def shown_path(path) -> Path:
    """``path`` as the user knows it: a file inside an active staging directory maps to its target."""
    p = Path(path)
    for root, target in _STAGES.items():
        with contextlib.suppress(ValueError):
            return target / p.relative_to(root)
    return p


#: What a failed write leaves, said after the reason (:func:`write_error`).
NOTHING_WRITTEN = "nothing was written under that name"


def write_error(exc: OSError, path, note: str = NOTHING_WRITTEN) -> OutputError:
    """An :class:`OutputError` for ``exc``, raised while writing ``path``, naming ``path``, then ``note``."""
    if isinstance(exc, OutputError):
        return exc
    reason = exc.strerror or str(exc) or type(exc).__name__
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        reason += " (the disk is full)"
    err = OutputError(f"cannot write {shown_path(path)}: {reason}; {note}")
    err.errno = exc.errno
    return err


@contextlib.contextmanager
def writing(path, note: str = NOTHING_WRITTEN) -> Iterator[None]:
    """Turn an :class:`OSError` raised in the block into an :class:`OutputError` naming ``path``."""
    try:
        yield
    except OSError as exc:
        raise write_error(exc, path, note) from exc


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):  # platforms without directory handles
        _fsync(path)


@contextlib.contextmanager
def atomic_path(path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` when the block succeeds.

    The temporary file ``.<stem>.<pid>.<random>.partial<suffix>`` keeps the target's
    extension (writers that choose the format by it, such as matplotlib, see the right
    one). It is flushed to disk before the rename. If the block raises, the temporary
    file is removed and ``path`` is left as it was; an :class:`OSError` becomes an
    :class:`OutputError` naming ``path``.

    Parameters
    ----------
    path : path-like
        The target; its folder must exist.
    """
    path = Path(path)
    with writing(path):
        fd, name = tempfile.mkstemp(
            dir=path.parent, prefix=f".{path.stem}.{os.getpid()}.", suffix=f".partial{path.suffix}"
        )
        os.close(fd)
    tmp = Path(name)
    try:
        # the mode of the file it replaces, else what open() would give (mkstemp: 0600)
        os.chmod(tmp, _mode_of(path, 0o666))
        yield tmp
        with writing(path):
            _fsync(tmp)
            os.replace(tmp, path)
    except OSError as exc:
        raise write_error(exc, path) from exc
    finally:
        tmp.unlink(missing_ok=True)
    _fsync_dir(path.parent)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _mode_of(path: Path, default: int) -> int:
    """Permission bits of ``path`` if it exists, else ``default`` less the umask."""
    try:
        return os.stat(path).st_mode & 0o7777
    except OSError:
        return default & ~_umask()


def _pid_alive(pid: int) -> bool:
    if os.name != "posix":  # os.kill(pid, 0) is no probe there: keep every staging directory
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists, owned by someone else
        return True
    return True


def _remove_stale_stages(folder: Path, prefix: str) -> None:
    """Remove staging directories ``<prefix><pid>-*`` in ``folder`` whose process has ended."""
    try:
        entries = os.listdir(folder)
    except OSError:
        return
    for e in entries:
        if not e.startswith(prefix):
            continue
        pid = e[len(prefix) :].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
            shutil.rmtree(folder / e, ignore_errors=True)


class StagedDirectory:
    """The files of an output directory, written into a staging directory and moved into place together.

    Use :func:`staged_directory`. Write each file to :meth:`path` (or anywhere below
    :attr:`root`); when the ``with`` block ends without an error every file is renamed
    into the target directory. If the block raises, the staging directory is removed
    and the target is as it was (a target directory this object created is removed
    again).

    Attributes
    ----------
    target : pathlib.Path
        The output directory.
    root : pathlib.Path
        The staging directory that mirrors it: ``<target>/.partial-<pid>-<random>``
        when the target exists, else ``<parent>/.<name>.partial-<pid>-<random>``.
    """

    def __init__(self, target):
        self.target = Path(target)
        self.root: Path | None = None
        self._remove: list[str] = []
        self._made: list[Path] = []  # ancestors of target this object created

    def path(self, name: str) -> Path:
        """Where to write the output file ``name`` (relative to the target; folders are created)."""
        if self.root is None:
            raise RuntimeError("StagedDirectory.path is for use inside its with block")
        p = self.root / name
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def remove(self, *names: str) -> None:
        """Delete these files of the target (left by an earlier run) when the files are moved in."""
        self._remove.extend(names)

    def __enter__(self) -> StagedDirectory:
        target = self.target
        with writing(target):
            if target.is_dir():
                prefix = _STAGE_MARK
                parent = target
            else:
                prefix = f".{target.name}{_STAGE_MARK}"
                parent = target.parent
                missing = []
                probe = parent
                while not probe.exists() and probe.parent != probe:
                    missing.append(probe)
                    probe = probe.parent
                for d in reversed(missing):
                    d.mkdir()
                    self._made.append(d)
            _remove_stale_stages(parent, prefix)
            self.root = Path(tempfile.mkdtemp(dir=parent, prefix=f"{prefix}{os.getpid()}-"))
            os.chmod(self.root, 0o777 & ~_umask())  # it may become the target (mkdtemp: 0700)
        _STAGES[self.root] = target
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        moved = False
        try:
            if exc_type is None:
                try:
                    moved = self._commit()
                except OSError as err:
                    raise write_error(err, self.target) from err
            elif isinstance(exc, OSError) and not isinstance(exc, OutputError):
                raise write_error(exc, exc.filename if exc.filename else self.target) from exc
        finally:
            _STAGES.pop(self.root, None)
            if not moved:
                shutil.rmtree(self.root, ignore_errors=True)
            if exc_type is not None or not self.target.exists():
                for d in reversed(self._made):
                    with contextlib.suppress(OSError):
                        d.rmdir()

    def _commit(self) -> bool:
        """Move the staged files into the target; True if the staging directory became the target."""
        files = sorted(p for p in self.root.rglob("*") if p.is_file() or p.is_symlink())
        for f in files:
            _fsync(f)
        if not self.target.exists():
            _fsync_dir(self.root)
            try:
                os.rename(self.root, self.target)  # the whole directory appears at once
            except OSError as exc:
                if exc.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                    raise
            else:
                _fsync_dir(self.target.parent)
                return True
        written = set()
        for f in files:
            rel = f.relative_to(self.root)
            written.add(rel.as_posix())
            dest = self.target / rel
            if dest.parent != self.target:
                dest.parent.mkdir(parents=True, exist_ok=True)
            os.replace(f, dest)
        for name in self._remove:
            if Path(name).as_posix() not in written:
                (self.target / name).unlink(missing_ok=True)
        _fsync_dir(self.target)
        return False


def staged_directory(target) -> StagedDirectory:
    """A :class:`StagedDirectory` for the output directory ``target`` (a context manager).

    Examples
    --------
    >>> with staged_directory("out") as stage:  # doctest: +SKIP
    ...     write_json({"a": 1}, stage.path("summary.json"))
    """
    return StagedDirectory(target)
