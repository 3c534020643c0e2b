"""The counter-based random numbers of the pipeline's conditions (NumPy side).

Every random number of a run (sensing noise, lost messages, asynchronous
updates) is a pure function of the trial's 64-bit key and a counter
``(step, robot i, robot j, coordinate, stream)``: two rounds of the SplitMix64
finalizer (Steele, Lea and Flood, "Fast splittable pseudorandom number
generators", OOPSLA 2014) over the key and the counter. A trial's numbers thus
never depend on the batch it runs in, the chunk, the worker or the thread, and
the compiled engine (:mod:`newtonform.kernels._loops`, which holds the same
functions for numba) and this NumPy reference draw the same numbers.

Normal deviates come from the Box-Muller transform of two such uniforms.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "STREAM_NOISE",
    "STREAM_LOSS",
    "STREAM_SCHEDULE",
    "STREAM_RANGE",
    "trial_keys",
    "uniform",
    "normal",
]

#: Stream numbers: which condition a number is for.
STREAM_NOISE, STREAM_LOSS, STREAM_SCHEDULE, STREAM_RANGE = 1, 2, 3, 4

_G1 = np.uint64(0x9E3779B97F4A7C15)
_G2 = np.uint64(0xD1B54A32D192ED03)
_G3 = np.uint64(0xAEF17502108EF2D9)
_G4 = np.uint64(0xF1357AEA2E62A9C5)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def _mix(z: np.ndarray) -> np.ndarray:
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def _bits(key, k, i, j, c, stream) -> np.ndarray:
    """64 random bits per counter (arithmetic modulo 2^64: the wrap-around is the point)."""
    u = lambda v: np.asarray(v, dtype=np.uint64)  # noqa: E731
    with np.errstate(over="ignore"):
        h = _mix(u(key) ^ (u(k) * _G1))
        return _mix(h ^ (u(i) * _G2 + u(j) * _G3 + (u(c) * np.uint64(8) + u(stream)) * _G4))


def uniform(key, k, i, j, c, stream) -> np.ndarray:
    """Uniform numbers in ``[0, 1)`` (53 bits) for broadcast arrays of keys and counters."""
    return (_bits(key, k, i, j, c, stream) >> np.uint64(11)).astype(np.float64) * 2.0**-53


def normal(key, k, i, j, c, stream) -> np.ndarray:
    """Standard normal numbers: component ``c`` of the Box-Muller pairs ``(2 (c // 2), 2 (c // 2) + 1)``."""
    c = np.asarray(c, dtype=np.int64)
    q = 2 * (c // 2)
    u1 = ((_bits(key, k, i, j, q, stream) >> np.uint64(11)).astype(np.float64) + 1.0) * 2.0**-53
    u2 = (_bits(key, k, i, j, q + 1, stream) >> np.uint64(11)).astype(np.float64) * 2.0**-53
    r = np.sqrt(-2.0 * np.log(u1))
    ang = 2.0 * np.pi * u2
    return np.where(c % 2 == 0, r * np.cos(ang), r * np.sin(ang))


def trial_keys(seed, n_trials: int) -> np.ndarray:
    """The 64-bit keys of ``n_trials`` trials: trial ``t`` from ``SeedSequence(seed, spawn_key=(t,))``.

    ``seed`` is None (fresh entropy), an int, a :class:`numpy.random.SeedSequence`,
    or already an array of ``n_trials`` keys (returned as uint64).
    """
    from ._validation import check_int
    from .exceptions import InputError

    if isinstance(seed, np.ndarray) and seed.ndim == 1:
        if len(seed) != n_trials:
            raise InputError(f"seed holds {len(seed)} trial keys for {n_trials} trial(s)")
        return seed.astype(np.uint64)
    if isinstance(seed, np.random.SeedSequence):
        ss = seed
    elif seed is None:
        ss = np.random.SeedSequence()
    else:
        ss = np.random.SeedSequence(check_int(seed, "seed", "simulate", low=0))
    return np.array(
        [
            np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, t)).generate_state(1, np.uint64)[0]
            for t in range(n_trials)
        ],
        dtype=np.uint64,
    )
