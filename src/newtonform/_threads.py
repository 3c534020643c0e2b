"""Serial compiled kernels run on several threads, over contiguous ranges of their blocks.

A kernel compiled with numba's ``parallel=True`` goes through the parfor passes and
is outlined into a gufunc, which about doubles its compile time (``run_lanes``: 11.1 s
parallel, 5.7 s serial, with an empty cache). The kernels here are serial instead: they
take a range ``b0, b1`` of independent blocks as their first two arguments and release
the interpreter's lock (``nogil=True``), and :func:`run_ranges` calls them on
``numba.get_num_threads()`` threads, each with one contiguous range, as numba's
static schedule splits a ``prange``. A block's result depends only on its own data, so
every thread count gives the same bits.

``numba.get_num_threads()`` is what :func:`numba.set_num_threads` set in the calling
thread (the sweep's tasks limit it that way), so these kernels use the same number of
threads as the ``parallel=True`` ones.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

__all__ = ["run_ranges", "thread_count"]

_POOL: ThreadPoolExecutor | None = None
_POOL_LOCK = threading.Lock()


def _forget_pool() -> None:
    """In a child made by ``fork``: the pool's threads did not come along, so start a new one."""
    global _POOL, _POOL_LOCK
    _POOL, _POOL_LOCK = None, threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def thread_count() -> int:
    """The number of numba threads of the calling thread (``numba.get_num_threads()``)."""
    import numba

    return int(numba.get_num_threads())


def _pool() -> ThreadPoolExecutor:
    global _POOL
    with _POOL_LOCK:
        if _POOL is None:
            import numba

            # room for several callers at once (threads of the user's program): the ranges of
            # one call never queue behind another call's
            workers = 4 * int(numba.config.NUMBA_NUM_THREADS)
            _POOL = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="newtonform")
        return _POOL


def run_ranges(kernel, n_blocks: int, *args, threads: int | None = None) -> None:
    """``kernel(b0, b1, *args)`` for contiguous ranges ``b0 .. b1 - 1`` that cover ``0 .. n_blocks - 1``.

    Parameters
    ----------
    kernel : callable
        A compiled function with ``nogil=True`` whose first two arguments are the
        range of blocks it does; the blocks must be independent (no two write the
        same memory).
    n_blocks : int
    *args
        The kernel's other arguments, the same for every range.
    threads : int, optional
        How many threads (default :func:`thread_count`); never more than ``n_blocks``.
        With one, the kernel runs once, in the calling thread.

    The calling thread runs the first range itself. It returns only when every range
    has finished, even on Ctrl-C (as a compiled parallel loop does): no thread writes
    into the arrays after it. If a range raises, the others still finish and the first
    error (or the interrupt) is raised.
    """
    n_blocks = int(n_blocks)
    t = max(1, min(thread_count() if threads is None else int(threads), n_blocks))
    if t == 1:
        kernel(0, n_blocks, *args)
        return
    bounds = [n_blocks * i // t for i in range(t + 1)]
    pool = _pool()
    futures = [pool.submit(kernel, bounds[i], bounds[i + 1], *args) for i in range(1, t)]
    first: BaseException | None = None
    try:
        kernel(bounds[0], bounds[1], *args)
    except BaseException as exc:  # noqa: BLE001 - re-raised once every range has finished
        first = exc
    for fut in futures:
        while True:
            try:
                exc = fut.exception()
                break
            except BaseException as interrupt:  # noqa: BLE001 - Ctrl-C: wait for the range anyway
                first = interrupt if first is None else first
        if exc is not None and first is None:
            first = exc
    if first is not None:
        raise first
