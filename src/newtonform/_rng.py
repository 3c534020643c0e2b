"""The counter-based random numbers of the pipeline's conditions (NumPy side).

Every random number of a run (sensing noise, lost messages, asynchronous
updates) is a pure function of the trial's 64-bit key and a counter
``(step k, robot i, robot j, stream)``: the SplitMix64 finalizer (Steele, Lea and
Flood, "Fast splittable pseudorandom number generators", OOPSLA 2014) of
``key ^ (k G1 + i G2 + j G3 + stream G4)`` (odd 64-bit constants, arithmetic
modulo 2^64). A trial's numbers thus never depend on the batch it runs in, the
chunk, the worker or the thread, and the compiled engine
(:mod:`newtonform.kernels._loops`, which holds the same functions for numba) and
this NumPy reference draw the same numbers.

Of the 64 bits, bits 8-31 give a uniform number in ``[0, 1)`` (24 bits) and bits
40-63 a second one. Normal deviates are the Box-Muller transform of the pair,
evaluated in float32 with polynomials for the logarithm and the sine and cosine
(so that the compiled lanes stay vectorized): Gaussian numbers truncated at
``sqrt(-2 ln 2^-24) = 5.77`` standard deviations, accurate to float32 rounding
(about 1e-7 relative). The compiled transform runs without fast-math flags, so the
compiled and NumPy deviates are equal bit for bit, whichever loop draws them.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "STREAM_NOISE",
    "STREAM_LOSS",
    "STREAM_SCHEDULE",
    "STREAM_RANGE",
    "STREAM_HEADING",
    "trial_keys",
    "bits",
    "uniform",
    "normal_pair",
    "normal",
]

#: Stream numbers: which condition a number is for (noise of coordinates ``2q, 2q+1``
#: uses stream ``STREAM_NOISE + 8 q``).
STREAM_NOISE, STREAM_LOSS, STREAM_SCHEDULE, STREAM_RANGE = 1, 2, 3, 4
#: The stream of the unicycles' random initial headings (counter ``(0, i, 0)``).
STREAM_HEADING = 5

_G1 = np.uint64(0x9E3779B97F4A7C15)
_G2 = np.uint64(0xD1B54A32D192ED03)
_G3 = np.uint64(0xAEF17502108EF2D9)
_G4 = np.uint64(0xF1357AEA2E62A9C5)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_U24 = np.uint64(0xFFFFFF)

_F = np.float32
_POLY_LOG = (_F(1.0), _F(1.0 / 3.0), _F(1.0 / 5.0), _F(1.0 / 7.0), _F(1.0 / 9.0))
_POLY_SIN = (_F(1.0), _F(-1.0 / 6.0), _F(1.0 / 120.0), _F(-1.0 / 5040.0), _F(1.0 / 362880.0))
_POLY_COS = (_F(1.0), _F(-0.5), _F(1.0 / 24.0), _F(-1.0 / 720.0), _F(1.0 / 40320.0))


def bits(key, k, i, j, stream) -> np.ndarray:
    """64 random bits per counter, for broadcast arrays of keys and counters."""
    u = lambda v: np.asarray(v, dtype=np.uint64)  # noqa: E731
    with np.errstate(over="ignore"):  # arithmetic modulo 2^64: the wrap-around is the point
        z = u(key) ^ (u(k) * _G1 + u(i) * _G2 + u(j) * _G3 + u(stream) * _G4)
        z = (z ^ (z >> np.uint64(30))) * _M1
        z = (z ^ (z >> np.uint64(27))) * _M2
        return z ^ (z >> np.uint64(31))


def uniform(key, k, i, j, stream) -> np.ndarray:
    """Uniform numbers in ``[0, 1)`` (24 bits) for broadcast arrays of keys and counters."""
    return ((bits(key, k, i, j, stream) >> np.uint64(8)) & _U24).astype(np.float64) * 2.0**-24


def _horner(x, coeffs):
    out = coeffs[-1]
    for c in coeffs[-2::-1]:
        out = c + x * out
    return out


def _log32(u: np.ndarray) -> np.ndarray:
    b = u.view(np.int32)
    e = ((b >> 23) & 0xFF) - 127
    m = ((b & 0x7FFFFF) | 0x3F800000).view(np.float32)
    big = m > _F(1.4142135623730951)
    m = np.where(big, m * _F(0.5), m)
    e = np.where(big, e + 1, e)
    s = (m - _F(1.0)) / (m + _F(1.0))
    return e.astype(np.float32) * _F(0.6931471805599453) + _F(2.0) * s * _horner(s * s, _POLY_LOG)


def normal_pair(b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two standard normal numbers (float32 Box-Muller) of 64-bit words ``b``."""
    u1 = (((b >> np.uint64(40)) & _U24).astype(np.int32).astype(np.float32) + _F(1.0)) * _F(2.0**-24)
    u2 = ((b >> np.uint64(8)) & _U24).astype(np.int32).astype(np.float32) * _F(2.0**-24)
    r = np.sqrt(_F(-2.0) * _log32(np.asarray(u1, dtype=np.float32)))
    q = np.floor(u2 * _F(4.0) + _F(0.5))
    th = (u2 - q * _F(0.25)) * _F(6.283185307179586)
    t2 = th * th
    sn = th * _horner(t2, _POLY_SIN)
    cs = _horner(t2, _POLY_COS)
    qi = q.astype(np.int64)
    swap = (qi & 1).astype(np.float32)
    x = cs + swap * (sn - cs)
    y = sn + swap * (cs - sn)
    sign_c = _F(1.0) - _F(2.0) * (((qi + 1) >> 1) & 1).astype(np.float32)
    sign_s = _F(1.0) - _F(2.0) * ((qi >> 1) & 1).astype(np.float32)
    return (r * (sign_c * x)).astype(np.float64), (r * (sign_s * y)).astype(np.float64)


def normal(key, k, i, j, c) -> np.ndarray:
    """The sensing noise (standard normal) of coordinate ``c`` for the counter ``(k, i, j)``."""
    c = np.asarray(c, dtype=np.int64)
    first, second = normal_pair(bits(key, k, i, j, STREAM_NOISE + 8 * (c // 2)))
    return np.where(c % 2 == 0, first, second)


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
