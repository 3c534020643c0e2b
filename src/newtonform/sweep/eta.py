"""The remaining time of a sweep whose cells cost different amounts per trial.

A sweep's cells differ in cost by orders of magnitude: a cell whose pipeline runs in
the compiled engine and one that runs the NumPy loop (``newton-single``, the safety
filter, ...) of the same size. A rate of trials per second measured on the fast cells
says nothing of the slow ones, so an estimate from it stops while a slow chunk runs.

Here each chunk has a *work* (``trials x steps x robots^2``) and a *kind* (``"compiled"``
or ``"numpy"``), and each kind its own speed, from the finished chunks' own run times
(measured in the task): ``speed = sum(work) / sum(seconds)``. The remaining time is the
remaining work of each kind at its speed, divided by the chunks that run at once. A kind
without a finished chunk yet takes the speed of the slowest known kind; and while no
chunk finishes, the estimate grows: the chunk that has run ``s`` seconds without
finishing shows that its kind runs at most at ``work / s``, and the rest of that kind's
work is counted at that speed.
"""

from __future__ import annotations

from collections.abc import Mapping

__all__ = ["chunk_work", "chunk_kind", "remaining_seconds", "SweepClock"]


def chunk_work(n_trials: int, n_steps: int, n_robots: int) -> float:
    """The work of a chunk: ``n_trials * max(n_steps, 1) * n_robots^2`` (pair updates)."""
    return float(n_trials) * max(int(n_steps), 1) * float(n_robots) ** 2


def chunk_kind(pipeline) -> str:
    """``"compiled"`` when every stage of the pipeline runs in the compiled engine, else ``"numpy"``."""
    return "compiled" if pipeline.compiled() is not None else "numpy"


def remaining_seconds(
    done: Mapping[str, tuple[float, float]],
    todo: Mapping[str, float],
    *,
    parallel: int = 1,
    running: tuple[str, float, float] | None = None,
) -> float | None:
    """Seconds left, or None while nothing is known of any speed.

    Parameters
    ----------
    done : mapping kind -> (work, seconds)
        The finished chunks' work and run time (each chunk's own, summed per kind).
    todo : mapping kind -> work
        The work not finished yet (running chunks included).
    parallel : int, default 1
        Chunks that run at once.
    running : (kind, work, seconds), optional
        The oldest running chunk: its kind, its work and how long it has run so far;
        its kind's speed is at most ``work / seconds`` (it has not finished).

    Returns
    -------
    float or None
    """
    speeds = {k: w / s for k, (w, s) in done.items() if w > 0 and s > 0}
    if running is not None:
        kind, work, seconds = running
        if seconds > 0:
            bound = work / seconds
            speeds[kind] = min(speeds.get(kind, bound), bound)
    if not speeds:
        return None
    slowest = min(speeds.values())
    total = sum(w / speeds.get(k, slowest) for k, w in todo.items() if w > 0)
    return total / max(int(parallel), 1)


class SweepClock:
    """The bookkeeping of :func:`remaining_seconds` over a sweep's chunks.

    Parameters
    ----------
    chunks : mapping name -> (kind, work)
        Every chunk still to run, in the order they run.
    parallel : int
        Chunks that run at once.
    start : float
        The time the chunks start (``time.monotonic()``).
    """

    def __init__(self, chunks: Mapping[str, tuple[str, float]], parallel: int, start: float):
        self._left = dict(chunks)
        self._parallel = max(int(parallel), 1)
        self._done: dict[str, tuple[float, float]] = {}
        self._last = float(start)

    def finished(self, name: str, seconds: float | None, now: float) -> None:
        """Chunk ``name`` finished at ``now`` after running ``seconds`` (None: not measured).

        Without its run time, the time since the last finish (or the start) times the
        chunks that run at once stands for it.
        """
        kind, work = self._left.pop(name)
        if seconds is None:
            seconds = (float(now) - self._last) * self._parallel
        w, s = self._done.get(kind, (0.0, 0.0))
        self._done[kind] = (w + work, s + float(seconds))
        self._last = float(now)

    def remaining(self, now: float) -> float | None:
        """Seconds left at ``now`` (None while nothing is known)."""
        todo: dict[str, float] = {}
        for kind, work in self._left.values():
            todo[kind] = todo.get(kind, 0.0) + work
        running = None
        if self._left:
            # chunks run in the order given, and each started at the start or when another
            # finished: the first one left has run at least since the last finish
            kind, work = next(iter(self._left.values()))
            running = (kind, work, float(now) - self._last)
        return remaining_seconds(self._done, todo, parallel=self._parallel, running=running)
