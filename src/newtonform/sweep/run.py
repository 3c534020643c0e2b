"""Parameter sweeps: many random trials over a grid of methods and settings, through Dask.

A sweep is a grid of *cells* (:mod:`newtonform.sweep.spec`: formation, box, method,
law options, step size, the other stages and their options). Every cell runs the same
``trials`` random starts, split into chunks of ``chunk_size`` trials; each chunk
is one task (:func:`run_trials`) and one Parquet file of the results directory
(see :mod:`newtonform.sweep.store`), written as soon as it completes. Running the
same sweep again skips the chunks that exist. The grid and its validation are
:mod:`newtonform.sweep.spec` (re-exported here).

Seeds (common random numbers). Trial ``t`` of formation number ``f`` (its index
in :attr:`SweepSpec.formation_names`) starts from::

    ss = numpy.random.SeedSequence(seed, spawn_key=(f, t))
    x0 = random_initial_positions(formation, box=(0, L), rng=ss)   # (n_robots, dim)

``SeedSequence(seed, spawn_key=(f, t))`` is ``SeedSequence(seed).spawn(F)[f].spawn(T)[t]``.
The start depends on nothing else: every method, option and step size of the
sweep starts trial ``t`` from the same positions, and a box of size ``L`` gives
the same configuration scaled by ``L`` (``L * U[0, 1)``). The ``seed_key`` column
records it as ``"<seed>/f<f>/t<t>"``.
"""

from __future__ import annotations

import functools
import os
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._validation import check_float, check_int
from ..exceptions import InputError, NewtonformError
from ..pipeline import build_pipeline
from ..simulation import _warn_if_not_rigid, random_initial_positions, simulate_batch
from .eta import SweepClock, chunk_kind, chunk_work
from .results import RESULT_COLUMNS, read_results, rows_from_batch
from .spec import SpecError, SweepCell, SweepChunk, SweepSpec
from .store import (
    ResultsDirectoryError,
    SweepError,
    SweepPath,
    SweepStore,
    available_cores,
    check_scheduler_address,
    chunk_problem,
    formation_fingerprint,
    limit_numba_threads,
    manifest_document,
    read_journal,
    read_manifest,
    run_chunks,
    sweep_identity,
)

#: The key of a chunk task's run time in its table's ``attrs`` (taken off before writing).
CHUNK_SECONDS = "newtonform_chunk_seconds"

#: The ways a local sweep runs its chunks (``run_sweep``'s ``executor``).
EXECUTORS = ("auto", "threads", "processes")

__all__ = [
    "SweepSpec",
    "SweepCell",
    "SweepChunk",
    "SweepStatus",
    "SweepPath",
    "SweepError",
    "ResultsDirectoryError",
    "SpecError",
    "condition_keys",
    "initial_positions",
    "seed_key",
    "run_trials",
    "run_sweep",
    "all_compiled",
    "EXECUTORS",
    "CHUNK_SECONDS",
    "sweep_status",
    "load_results",
    "recorded_spec",
    "resume_sweep",
]


@dataclass(frozen=True)
class SweepStatus:
    """How much of a sweep's results directory is filled.

    ``done_chunks`` and ``done_trials`` count the chunk files that are present
    and intact (size and SHA-256 as recorded in the checksum journal);
    ``damaged`` names those present but not intact, which the next
    :func:`run_sweep` moves aside and computes again.
    """

    spec: SweepSpec
    total_chunks: int
    done_chunks: int
    total_trials: int
    done_trials: int
    damaged: tuple[str, ...] = ()

    @property
    def complete(self) -> bool:
        return self.done_chunks == self.total_chunks


# -- seeds and single chunks --------------------------------------------------------
def seed_key(spec: SweepSpec, formation_index: int, trial: int) -> str:
    """The ``seed_key`` of a trial: ``"<seed>/f<formation_index>/t<trial>"``."""
    return f"{spec.seed}/f{int(formation_index)}/t{int(trial)}"


def initial_positions(
    spec: SweepSpec, formation_index: int, box: float, trials, *, world=None, robot_radius=None
) -> np.ndarray:
    """The initial positions of some trials of formation ``formation_index``.

    Parameters
    ----------
    spec : SweepSpec
    formation_index : int
        Index into ``spec.formation_names``.
    box : float
        Box size ``L`` (need not be one of ``spec.boxes``).
    trials : sequence of int, length n_trials
    world : World or str, optional
    robot_radius : float, optional
        With obstacles or a radius (default the formation's) the starts are drawn outside
        the obstacles and apart (:func:`newtonform.random_initial_positions`), from the
        same seed.

    Returns
    -------
    ndarray, shape (n_trials, n_robots, dim)
    """
    f = spec.formation_objects()[formation_index]
    box = check_float(box, "box", "initial_positions", low=0.0, low_open=True)
    out = np.empty((len(trials), f.n_robots, f.dim))
    plain = world is None and (f.robot_radius if robot_radius is None else robot_radius) == 0.0
    for i, t in enumerate(trials):
        ss = np.random.SeedSequence(spec.seed, spawn_key=(int(formation_index), int(t)))
        if plain:  # random_initial_positions' own draw, without its checks for every trial
            out[i] = np.random.default_rng(ss).uniform(0.0, box, size=(f.n_robots, f.dim))
        else:
            out[i] = random_initial_positions(
                f, box=(0.0, box), rng=ss, world=world, robot_radius=robot_radius
            )
    return out


def condition_keys(spec: SweepSpec, formation_index: int, trials) -> np.ndarray:
    """The random keys of some trials' conditions (noise, lost messages, asynchrony).

    Trial ``t`` of formation ``f`` draws from ``SeedSequence(seed, spawn_key=(f, t, 1))``
    (its start from ``(f, t)``), so every cell of the sweep sees the same noise for
    the same trial.
    """
    return np.array(
        [
            np.random.SeedSequence(spec.seed, spawn_key=(int(formation_index), int(t), 1)).generate_state(
                1, np.uint64
            )[0]
            for t in trials
        ],
        dtype=np.uint64,
    )


def run_trials(spec: SweepSpec, cell: int | SweepCell, trials):
    """Simulate some trials of one cell in this process and return their results rows.

    Parameters
    ----------
    spec : SweepSpec
    cell : int or SweepCell
        A cell of ``spec.cells()`` or its index.
    trials : sequence of int, length n_trials
        Trial indices in ``0 .. spec.trials - 1``.

    Returns
    -------
    pandas.DataFrame
        ``n_trials`` rows with :data:`newtonform.sweep.results.RESULT_COLUMNS`.
    """
    cells = spec.cells()
    if not isinstance(cell, SweepCell):
        cell = cells[check_int(cell, "cell", "run_trials", low=0, high=len(cells) - 1)]
    trials = [check_int(t, "trials", "run_trials", low=0, high=spec.trials - 1) for t in trials]
    if not trials:
        raise InputError("The 'trials' parameter of run_trials must list at least one trial.")
    formation = spec.formation_objects()[cell.formation_index]
    random = build_pipeline(formation, method=cell.method, **cell.options).draws_random_numbers
    batch = simulate_batch(
        formation,
        initial_positions(
            spec,
            cell.formation_index,
            cell.box,
            trials,
            world=cell.options.get("world"),
            robot_radius=cell.options.get("robot_radius"),
        ),
        n_steps=spec.n_steps,
        step_size=cell.step_size,
        method=cell.method,
        seed=condition_keys(spec, cell.formation_index, trials) if random else None,
        tolerance=spec.tolerance,
        window=spec.oscillation_window,
        record_every=None,
        tail=spec.oscillation_window,
        check_rigidity=False,  # run_sweep checks each formation once
        initial_headings=np.asarray(spec.initial_headings) if spec.initial_headings else None,
        **cell.options,
    )
    keys = [seed_key(spec, cell.formation_index, t) for t in trials]
    return rows_from_batch(batch, {**cell.params(spec), "cell": cell.index}, trials, keys)


def _chunk_task(spec: SweepSpec, chunk: SweepChunk, numba_threads: int | None):
    """The task of one chunk (run on a Dask worker): :func:`run_trials` of its trials.

    The table carries the task's run time in seconds in ``attrs[CHUNK_SECONDS]``.
    """
    if numba_threads is not None:
        limit_numba_threads(numba_threads)
    t0 = time.monotonic()
    table = run_trials(spec, chunk.cell, range(chunk.start, chunk.stop))
    table.attrs[CHUNK_SECONDS] = time.monotonic() - t0
    return table


# -- running a sweep ----------------------------------------------------------------
def run_sweep(
    spec: SweepSpec,
    results_dir,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    executor: str = "auto",
) -> Path:
    """Run (or finish) a sweep into ``results_dir``, one Parquet file per chunk.

    Parameters
    ----------
    spec : SweepSpec
    results_dir : path-like
        Created if missing. If it holds the same sweep, the chunks already there
        are kept and only the missing ones run; a different sweep is refused.
    workers : int, optional
        How many cores to use locally (default: every core): worker processes of
        a local Dask cluster, or numba threads in this process (see
        ``executor``). ``0`` runs the chunks one after another in this process,
        without Dask, with the process's numba threads.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``) to run on
        instead of a local cluster. Its workers must be able to import
        newtonform. Not together with ``workers``.
    progress : bool, default True
        Show a progress bar of trials (with ETA) on stderr.
    executor : {"auto", "threads", "processes"}, default "auto"
        How a local sweep (no ``scheduler``) uses ``workers`` cores:
        ``"threads"`` runs the chunks one after another in this process, each on
        ``workers`` numba threads (no processes to start, nothing to send
        between them); ``"processes"`` starts a local Dask cluster of
        ``workers`` single-threaded processes; ``"auto"`` takes threads when
        every cell's pipeline runs in the compiled engine (whose step loop is
        multi-threaded) and processes otherwise (a stage that runs in Python
        holds the interpreter's lock). Results are the same either way.

    Returns
    -------
    SweepPath
        The results directory (a :class:`pathlib.Path`); read it with
        :func:`load_results` or ``pandas.read_parquet``. Its ``moved_aside``
        names the chunk files that were present but failed their checksum (or
        were never recorded), were moved into ``results_dir/_corrupt`` and were
        computed again.

    Raises
    ------
    ResultsDirectoryError
        If ``results_dir`` holds another sweep or foreign files, or its
        manifest was edited.
    SweepError
        If another process writes to ``results_dir``, the scheduler is
        unreachable, or a task fails for a reason other than bad input.
    """
    if not isinstance(spec, SweepSpec):
        raise InputError(f"run_sweep needs a SweepSpec; got {type(spec).__name__}")
    if workers is not None and scheduler is not None:
        raise InputError("run_sweep takes workers or scheduler, not both")
    if workers is not None:
        workers = check_int(workers, "workers", "run_sweep", low=0)
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
        raise InputError(f"The 'scheduler' parameter of run_sweep must be an address. Got {scheduler!r}.")
    if scheduler is not None:
        check_scheduler_address(scheduler)
    if executor not in EXECUTORS:
        raise InputError(
            f"The 'executor' parameter of run_sweep must be one of {', '.join(EXECUTORS)}; got {executor!r}"
        )
    for f in spec.formation_objects():  # once per formation, not once per chunk
        _warn_if_not_rigid(f, stacklevel=2)
    existed = Path(results_dir).exists()
    written: list[str] = []  # "" once this call holds the store, then the chunks it wrote
    try:
        return _run_into(spec, results_dir, workers, scheduler, progress, executor, written)
    except BaseException:
        # a sweep that created its directory and failed before writing any result leaves nothing
        if not existed and written == [""] and Path(results_dir).is_dir():
            shutil.rmtree(results_dir, ignore_errors=True)
        raise


def _run_into(spec, results_dir, workers, scheduler, progress, executor, written) -> SweepPath:
    chunks = spec.chunks()
    with SweepStore.open(results_dir, _manifest(spec), [c.name for c in chunks]) as store:
        written.append("")
        todo = [c for c in chunks if c.name not in store.done]
        threads = bool(todo) and (executor == "threads" or (executor == "auto" and all_compiled(spec)))
        local = workers != 0 and not threads and scheduler is None  # a local cluster of processes
        parallel = min(workers or available_cores(), len(todo)) if local else 1
        bar = _progress_bar(
            spec.n_trials_total,
            spec.n_trials_total - sum(c.n_trials for c in todo),
            progress,
            SweepClock(_chunk_costs(spec, todo), parallel, time.monotonic()) if progress else None,
        )
        try:

            def done(chunk: SweepChunk, table) -> None:
                # the task's own run time, not written to the results (None from workers of a
                # version that does not record it)
                seconds = table.attrs.pop(CHUNK_SECONDS, None)
                # noted first: a directory with a chunk being written (or just renamed into
                # place) is kept if an interrupt comes now
                written.append(chunk.name)
                store.write_chunk(chunk.name, table)
                if bar is not None:
                    bar.finished(chunk, seconds)

            if todo:
                task = functools.partial(_chunk_task, spec)
                run_chunks(task, todo, done, workers=workers, scheduler=scheduler, threads=threads)
        finally:
            if bar is not None:
                bar.close()
        return SweepPath.of(store.path, sorted(store.moved))


def all_compiled(spec: SweepSpec) -> bool:
    """Whether every cell of ``spec`` runs in the compiled engine (see ``run_sweep``'s ``executor``)."""
    formations = spec.formation_objects()
    for cell in spec.cells():
        try:
            pipe = build_pipeline(formations[cell.formation_index], method=cell.method, **cell.options)
        except NewtonformError:
            return False  # the chunks will raise it where the error belongs
        if not pipe.compiled():
            return False
    return True


def _manifest(spec: SweepSpec) -> dict:
    from .._version import __version__

    scene = _scene_fingerprints(spec)
    return {
        "spec": spec.to_dict(),
        "formations": {f.name: formation_fingerprint(f) for f in spec.formation_objects()},
        **scene,
        "formation_names": list(spec.formation_names),
        "n_cells": len(spec.cells()),
        "n_chunks": len(spec.chunks()),
        "n_trials": spec.n_trials_total,
        "columns": list(RESULT_COLUMNS),
        "seed_scheme": "SeedSequence(seed, spawn_key=(formation_index, trial)); "
        "x0 = random_initial_positions(formation, box=(0, L), rng=that)",
        "newtonform_version": __version__,
    }


def _scene_fingerprints(spec: SweepSpec) -> dict:
    """``worlds`` and ``paths``: the SHA-256 of the geometry of every world and path file of the grid.

    Recorded in the manifest (only when the grid has some), so that a sweep resumed after
    a file's obstacles or waypoints changed is refused like one whose formation changed.
    """
    from ..reference import ReferencePath
    from ..world import World

    out: dict = {}
    for key, read in (("world", World.from_file), ("path", ReferencePath.from_file)):
        names = sorted({c.options[key] for c in spec.cells() if c.options.get(key) is not None})
        if names:
            out[key + "s"] = {name: read(name).fingerprint() for name in names}
    return out


def _chunk_costs(spec: SweepSpec, chunks) -> dict:
    """``{chunk name: (kind, work)}`` of :mod:`newtonform.sweep.eta`, in the chunks' order."""
    formations = spec.formation_objects()
    kinds = {}
    for cell in {c.cell for c in chunks}:
        cell_ = spec.cells()[cell]
        f = formations[cell_.formation_index]
        try:
            kinds[cell] = (chunk_kind(build_pipeline(f, method=cell_.method, **cell_.options)), f.n_robots)
        except NewtonformError:  # the chunk will raise it where the error belongs
            kinds[cell] = ("numpy", f.n_robots)
    return {
        c.name: (kinds[c.cell][0], chunk_work(c.n_trials, spec.n_steps, kinds[c.cell][1])) for c in chunks
    }


class _Progress:
    """The sweep's bar: trials done, and the remaining time of :class:`SweepClock`, refreshed each second."""

    def __init__(self, total: int, initial: int, clock: SweepClock):
        import threading

        from tqdm.auto import tqdm

        self._clock = clock
        self._bar = tqdm(
            total=total,
            initial=initial,
            unit="trial",
            desc="sweep",
            file=sys.stderr,
            dynamic_ncols=True,
            bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}, {rate_fmt}{postfix}]",
            postfix="remaining ?",
        )
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._ticker = threading.Thread(target=self._tick, name="sweep-eta", daemon=True)
        self._ticker.start()

    def _show(self) -> None:
        from tqdm import tqdm

        eta = self._clock.remaining(time.monotonic())
        text = "remaining ?" if eta is None else f"remaining {tqdm.format_interval(eta)}"
        with self._lock:
            self._bar.set_postfix_str(text, refresh=True)

    def _tick(self) -> None:
        while not self._stop.wait(1.0):
            self._show()

    def finished(self, chunk: SweepChunk, seconds: float) -> None:
        self._clock.finished(chunk.name, seconds, time.monotonic())
        with self._lock:
            self._bar.update(chunk.n_trials)
        self._show()

    def close(self) -> None:
        self._stop.set()
        self._ticker.join()
        self._bar.close()


def _progress_bar(total: int, initial: int, enabled: bool, clock: SweepClock | None):
    if not enabled or clock is None:
        return None
    return _Progress(total, initial, clock)


# -- reading results ----------------------------------------------------------------
def sweep_status(results_dir, spec: SweepSpec | None = None) -> SweepStatus:
    """Chunks and trials of a sweep present in ``results_dir``.

    Parameters
    ----------
    results_dir : path-like
    spec : SweepSpec, optional
        The sweep to count; default the one recorded in the directory's manifest.
    """
    path = Path(results_dir)
    if spec is None:
        spec = recorded_spec(path)
    present = set(os.listdir(path)) if path.is_dir() else set()
    identity = sweep_identity(manifest_document(_manifest(spec)))
    records = read_journal(path) if present else {}
    done, damaged = [], []
    for c in spec.chunks():
        if c.name in present:
            ok = chunk_problem(path / c.name, records.get(c.name), identity) is None
            (done if ok else damaged).append(c)
    return SweepStatus(
        spec,
        len(spec.chunks()),
        len(done),
        spec.n_trials_total,
        sum(c.n_trials for c in done),
        tuple(c.name for c in damaged),
    )


def load_results(results_dir, *, columns: list[str] | None = None, allow_partial: bool = False):
    """The results table of a sweep directory, one row per trial.

    Reads the table with :func:`newtonform.sweep.results.read_results` and orders rows
    by cell (as in ``SweepSpec.cells()``) and trial.

    Parameters
    ----------
    results_dir : path-like
    columns : list of str, optional
    allow_partial : bool, default False
        Read a sweep that lacks trials (chunks deleted, or a sweep stopped part way)
        as it is, an empty table with
        :data:`newtonform.sweep.results.RESULT_COLUMNS` when no chunk is written yet;
        ``attrs["completeness"]`` (a :class:`~newtonform.sweep.store.SweepCompleteness`)
        says how many trials are missing.

    Returns
    -------
    pandas.DataFrame

    Raises
    ------
    ResultsDirectoryError
        If the manifest was edited or a chunk file is damaged or not recorded
        in the checksum journal (the message names the file; running the same
        sweep again repairs it). :class:`~newtonform.sweep.store.IncompleteSweepError`
        if trials are missing and not ``allow_partial``: the message says how many
        and the command that computes them (:func:`resume_sweep` in Python).
    """

    path = Path(results_dir)
    if not path.is_dir():
        raise InputError(f"no sweep results directory at {path}")
    df = read_results(path, columns=columns, allow_partial=allow_partial)
    if len(df) == 0:
        return df
    if read_manifest(path) is None or "cell" not in df.columns or "trial" not in df.columns:
        return df
    rank = np.lexsort((df["trial"].to_numpy(), df["cell"].to_numpy()))
    out = df.iloc[rank].reset_index(drop=True)
    out.attrs = dict(df.attrs)
    return out


def recorded_spec(results_dir) -> SweepSpec:
    """The :class:`SweepSpec` recorded in a results directory's manifest.

    Raises
    ------
    ResultsDirectoryError
        If the directory has no manifest, or it was edited or damaged.
    """
    path = Path(results_dir)
    doc = read_manifest(path) if path.is_dir() else None
    if doc is None:
        raise ResultsDirectoryError(f"{path} holds no sweep results (no _sweep.json)")
    return SweepSpec.from_dict(doc["spec"], source=str(path / "_sweep.json"))


def resume_sweep(results_dir, **kwargs) -> Path:
    """Finish the sweep recorded in ``results_dir``: compute its missing chunks.

    The sweep is the one of the directory's manifest (:func:`recorded_spec`); the
    keywords are :func:`run_sweep`'s (``workers``, ``scheduler``, ``progress``,
    ``executor``). Chunks that are present and intact are kept, damaged ones moved
    aside and computed again.
    """
    return run_sweep(recorded_spec(results_dir), results_dir, **kwargs)
