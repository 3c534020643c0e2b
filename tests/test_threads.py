"""Serial compiled kernels over ranges of blocks on several threads (newtonform._threads)."""

import threading

import numpy as np
import pytest
from numba import njit

from newtonform._threads import run_ranges, thread_count


@njit(nogil=True)
def _fill(b0, b1, out, owner, tag):
    for b in range(b0, b1):
        out[b] += b * 2.0
        owner[b] = tag[b0]


def test_the_ranges_cover_every_block_once_and_split_like_a_static_schedule():
    for n, threads in [(1, 4), (7, 2), (8, 3), (256, 4), (5, 5)]:
        calls = []
        lock = threading.Lock()

        def record(b0, b1, calls=calls, lock=lock):
            with lock:
                calls.append((b0, b1))

        run_ranges(record, n, threads=threads)
        spans = sorted(calls)
        t = min(threads, n)
        assert spans == [(n * i // t, n * (i + 1) // t) for i in range(t)]


def test_a_compiled_kernel_writes_every_block_from_every_thread():
    n = 1000
    out = np.zeros(n)
    owner = np.zeros(n, dtype=np.int64)
    tag = np.arange(n, dtype=np.int64)
    run_ranges(_fill, n, out, owner, tag, threads=4)
    np.testing.assert_array_equal(out, 2.0 * np.arange(n))
    # four ranges, each block written by the call that owned its range
    assert len(np.unique(owner)) == 4
    assert owner[0] == 0 and owner[-1] == 750


def test_one_thread_runs_in_the_calling_thread():
    seen = []
    run_ranges(lambda b0, b1: seen.append((b0, b1, threading.current_thread())), 10, threads=1)
    assert seen == [(0, 10, threading.current_thread())]


def test_the_default_is_the_callers_numba_threads():
    import numba

    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        assert thread_count() == 1
        seen = []
        run_ranges(lambda b0, b1: seen.append((b0, b1)), 10)
        assert seen == [(0, 10)]
    finally:
        numba.set_num_threads(before)


@pytest.mark.parametrize("failing", [0, 2])  # the caller's own range, or a pool thread's
def test_an_error_in_one_range_is_raised_after_the_others_finish(failing):
    done = []

    def kernel(b0, b1):
        if b0 == failing:
            raise ValueError(f"range {b0} failed")
        done.append(b0)

    with pytest.raises(ValueError, match=f"range {failing} failed"):
        run_ranges(kernel, 4, threads=4)
    assert sorted(done) == [b for b in range(4) if b != failing]


def test_ctrl_c_while_waiting_returns_only_after_every_range():
    import signal
    import time

    written = []

    def kernel(b0, b1):
        if b0 > 0:  # the pool's ranges: still writing when the interrupt comes
            time.sleep(0.4)
            written.append(b0)

    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.1, signal.raise_signal, (signal.SIGINT,))
    try:
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            run_ranges(kernel, 3, threads=3)
        assert sorted(written) == [1, 2]  # nothing writes after run_ranges returned
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, old)


def test_a_forked_child_runs_ranges_on_a_pool_of_its_own():
    import multiprocessing

    run_ranges(lambda b0, b1: None, 4, threads=4)  # the parent's pool exists and has threads
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(1) as pool:
        got = pool.apply_async(_ranges_in_child).get(timeout=60)
    assert got == [(0, 2), (2, 4), (4, 6), (6, 8)]


def _ranges_in_child():
    seen = []
    lock = threading.Lock()

    def record(b0, b1):
        with lock:
            seen.append((b0, b1))

    run_ranges(record, 8, threads=4)
    return sorted(seen)
