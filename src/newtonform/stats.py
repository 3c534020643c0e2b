"""Small statistics for Monte Carlo results: proportions, ECDFs, medians.

Everything here is plain NumPy (no plotting, no pandas) and vectorized where it
makes sense. Used by :mod:`newtonform.sweep.report` to summarize sweeps.
"""

from __future__ import annotations

from statistics import NormalDist
from typing import NamedTuple

import numpy as np

from ._validation import check_float
from .exceptions import InputError

__all__ = [
    "normal_quantile",
    "wilson_interval",
    "success_rate",
    "ecdf",
    "masked_quantiles",
    "median_iqr",
    "MedianIQR",
]


def normal_quantile(confidence: float) -> float:
    """Two-sided standard normal critical value ``z`` for a confidence level.

    ``z = Phi^{-1}(1 - (1 - confidence) / 2)``, e.g. 1.959963984540054 for 0.95.

    Parameters
    ----------
    confidence : float
        In the open interval (0, 1).
    """
    c = check_float(
        confidence, "confidence", "normal_quantile", low=0.0, high=1.0, low_open=True, high_open=True
    )
    return NormalDist().inv_cdf(1.0 - (1.0 - c) / 2.0)


def _counts(successes, n, where: str) -> tuple[np.ndarray, np.ndarray]:
    k = np.asarray(successes)
    m = np.asarray(n)
    for name, a in (("successes", k), ("n", m)):
        if a.dtype == bool or not (np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating)):
            raise InputError(
                f"The '{name}' parameter of {where} must hold integer counts. Got dtype {a.dtype} instead."
            )
        af = a.astype(float)
        if not np.all(np.isfinite(af)) or not np.all(af == np.round(af)):
            raise InputError(
                f"The '{name}' parameter of {where} must hold integer counts. Got {a!r} instead."
            )
    try:
        k, m = np.broadcast_arrays(k.astype(float), m.astype(float))
    except ValueError:
        raise InputError(
            f"The 'successes' and 'n' parameters of {where} must broadcast together. "
            f"Got shapes {np.shape(successes)} and {np.shape(n)}."
        ) from None
    bad = (m < 0) | (k < 0) | (k > m)
    if bad.any():
        i = np.flatnonzero(bad.ravel())[0]
        raise InputError(
            f"{where} needs 0 <= successes <= n. Got successes={k.ravel()[i]:g}, n={m.ravel()[i]:g}."
        )
    return k, m


def wilson_interval(successes, n, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Wilson score interval of a binomial proportion (Wilson 1927).

    With ``k`` successes in ``n`` trials and ``z`` the two-sided normal critical
    value (:func:`normal_quantile`), the interval is the set of proportions
    ``p`` not rejected by the score test,

    ``(2k + z^2 -+ z sqrt(z^2 + 4 k (n - k) / n)) / (2 (n + z^2))``,

    the exact closed form (no continuity correction; method 3 of Newcombe 1998).
    Written this way, ``k = 0`` gives a lower limit of exactly 0 and ``k = n``
    an upper limit of exactly 1.

    Parameters
    ----------
    successes : array_like of int
        Numbers of successes ``k``, ``0 <= k <= n``.
    n : array_like of int
        Numbers of trials, broadcast against ``successes``.
    confidence : float, default 0.95
        Confidence level in (0, 1).

    Returns
    -------
    low, high : ndarray of float
        Limits with the broadcast shape of the inputs (0-d for scalars). Where
        ``n == 0`` there is no estimate and both limits are NaN.

    Raises
    ------
    InputError
        Non-integer, negative or inconsistent counts, or a confidence outside (0, 1).

    References
    ----------
    E. B. Wilson, "Probable inference, the law of succession, and statistical
    inference", J. Amer. Statist. Assoc. 22 (1927) 209-212.
    R. G. Newcombe, "Two-sided confidence intervals for the single proportion:
    comparison of seven methods", Statist. Med. 17 (1998) 857-872.

    Examples
    --------
    >>> low, high = wilson_interval(3, 4)
    >>> round(float(low), 4), round(float(high), 4)
    (0.3006, 0.9544)
    """
    z = normal_quantile(confidence)
    k, m = _counts(successes, n, "wilson_interval")
    z2 = z * z
    ok = m > 0
    safe_m = np.where(ok, m, 1.0)
    root = z * np.sqrt(z2 + 4.0 * k * (safe_m - k) / safe_m)
    denom = 2.0 * (safe_m + z2)
    low = np.where(ok, (2.0 * k + z2 - root) / denom, np.nan)
    high = np.where(ok, (2.0 * k + z2 + root) / denom, np.nan)
    # At k = 0 and k = n the limits are 0 and 1 exactly; pin them against the rounding
    # of z * sqrt(z^2), which can leave -1e-17 or 1 + 2e-16.
    low = np.where(ok & (k == 0), 0.0, low)
    high = np.where(ok & (k == m), 1.0, high)
    return low, high


def success_rate(successes, n) -> np.ndarray:
    """``successes / n``, NaN where ``n == 0`` (no warning).

    Parameters
    ----------
    successes, n : array_like of int
        As in :func:`wilson_interval`.
    """
    k, m = _counts(successes, n, "success_rate")
    return np.where(m > 0, k / np.where(m > 0, m, 1.0), np.nan)


def ecdf(values, *, n_total: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Empirical distribution function of a sample, as its jump points.

    Parameters
    ----------
    values : array_like, shape (n_values,)
        Finite sample values (for convergence steps: those of the successful
        trials only).
    n_total : int, optional
        Denominator of the fractions, ``>= n_values``; default ``n_values``.
        Passing the number of all trials (successful or not) gives the
        fraction of all trials with a value ``<= x``, whose last value is the
        success rate.

    Returns
    -------
    x : ndarray, shape (n_distinct,)
        Distinct sample values, ascending.
    fraction : ndarray, shape (n_distinct,)
        ``#{values <= x[i]} / n_total``; a right-continuous step function
        (draw with ``where="post"``).

    Raises
    ------
    InputError
        Non-finite values, or ``n_total`` smaller than the sample.
    """
    v = np.asarray(values, dtype=float).ravel()
    if not np.all(np.isfinite(v)):
        raise InputError("ecdf needs finite values; drop NaN (e.g. non-successful trials) first")
    total = v.size if n_total is None else int(n_total)
    if total < v.size or (n_total is not None and int(n_total) != n_total):
        raise InputError(
            f"The 'n_total' parameter of ecdf must be an int >= the number of values "
            f"({v.size}). Got {n_total!r} instead."
        )
    if v.size == 0:
        return np.empty(0), np.empty(0)
    x, counts = np.unique(v, return_counts=True)
    return x, np.cumsum(counts) / total


def masked_quantiles(values, q, where=None) -> np.ndarray:
    """Quantiles of the values selected by ``where``, ignoring NaN.

    Linear interpolation between order statistics (NumPy's default ``"linear"``
    method, Hyndman and Fan type 7).

    Parameters
    ----------
    values : array_like, shape (n,)
    q : float or array_like of float
        Probabilities in [0, 1].
    where : array_like of bool, shape (n,), optional
        Entries to use (e.g. the ``converged`` column); default all.

    Returns
    -------
    ndarray of float, shape of ``q``
        NaN when no value is selected (no warning is raised).
    """
    v = np.asarray(values, dtype=float).ravel()
    if where is not None:
        w = np.asarray(where)
        if w.dtype != bool or w.shape != v.shape:
            raise InputError(
                f"The 'where' parameter of masked_quantiles must be a boolean array of shape "
                f"{v.shape}. Got dtype {w.dtype}, shape {w.shape} instead."
            )
        v = v[w]
    v = v[~np.isnan(v)]
    qa = np.asarray(q, dtype=float)
    if np.any((qa < 0) | (qa > 1)) or not np.all(np.isfinite(qa)):
        raise InputError(f"The 'q' parameter of masked_quantiles must be in [0, 1]. Got {q!r}.")
    if v.size == 0:
        return np.full(qa.shape, np.nan)
    return np.quantile(v, qa)


class MedianIQR(NamedTuple):
    """Median and quartiles of a selection of values (NaN when it is empty)."""

    median: float
    q25: float
    q75: float
    n: int

    @property
    def iqr(self) -> float:
        """Interquartile range ``q75 - q25``."""
        return self.q75 - self.q25


def median_iqr(values, where=None) -> MedianIQR:
    """Median, lower and upper quartiles of the values selected by ``where``.

    Parameters
    ----------
    values : array_like, shape (n,)
    where : array_like of bool, shape (n,), optional
        Entries to use; pass the ``converged`` column to summarize successful
        trials only. NaN values are ignored as well.

    Returns
    -------
    MedianIQR
        ``median``, ``q25``, ``q75`` (quantiles as in :func:`masked_quantiles`)
        and ``n``, the number of values used.

    Examples
    --------
    >>> median_iqr([100, 200, 300, 9999], where=[True, True, True, False])
    MedianIQR(median=200.0, q25=150.0, q75=250.0, n=3)
    """
    v = np.asarray(values, dtype=float).ravel()
    med, q25, q75 = masked_quantiles(v, [0.5, 0.25, 0.75], where)
    used = ~np.isnan(v)
    if where is not None:
        used &= np.asarray(where)
    return MedianIQR(float(med), float(q25), float(q75), int(used.sum()))
