"""Tests of newtonform.stats: Wilson intervals, ECDFs, medians over successes."""

import math
import warnings

import numpy as np
import pytest

from newtonform.exceptions import InputError
from newtonform.stats import (
    ecdf,
    masked_quantiles,
    median_iqr,
    normal_quantile,
    success_rate,
    wilson_interval,
)

Z95 = 1.959963984540054  # Phi^{-1}(0.975) to double precision


def test_normal_quantile_known_values():
    # NIST/SEMATECH e-Handbook of Statistical Methods, section 1.3.6.7.1 (critical values
    # of the normal distribution): two-sided 90%, 95%, 99% -> 1.645, 1.960, 2.576.
    assert normal_quantile(0.90) == pytest.approx(1.645, abs=5e-4)
    assert normal_quantile(0.95) == pytest.approx(1.960, abs=5e-4)
    assert normal_quantile(0.99) == pytest.approx(2.576, abs=5e-4)
    assert normal_quantile(0.95) == pytest.approx(Z95, rel=1e-15)


@pytest.mark.parametrize("bad", [0.0, 1.0, -0.5, 95, float("nan"), "0.95"])
def test_normal_quantile_rejects_levels_outside_open_unit_interval(bad):
    with pytest.raises(InputError, match="confidence"):
        normal_quantile(bad)


# Newcombe, R. G. (1998). Two-sided confidence intervals for the single proportion:
# comparison of seven methods. Statistics in Medicine 17, 857-872. Table II, method 3
# (Wilson score interval without continuity correction), limits to 4 decimals.
NEWCOMBE_1998 = [
    (81, 263, 0.2553, 0.3662),
    (15, 148, 0.0624, 0.1605),
    (0, 20, 0.0000, 0.1611),
    (1, 29, 0.0061, 0.1718),
]


@pytest.mark.parametrize(("k", "n", "low", "high"), NEWCOMBE_1998)
def test_wilson_matches_newcombe_1998_table_ii(k, n, low, high):
    lo, hi = wilson_interval(k, n)
    assert round(float(lo), 4) == low
    assert round(float(hi), 4) == high


def test_wilson_is_vectorized_over_newcombe_examples():
    k = np.array([r[0] for r in NEWCOMBE_1998])
    n = np.array([r[1] for r in NEWCOMBE_1998])
    lo, hi = wilson_interval(k, n)
    assert lo.shape == hi.shape == (4,)
    np.testing.assert_allclose(lo, [r[2] for r in NEWCOMBE_1998], atol=5e-5)
    np.testing.assert_allclose(hi, [r[3] for r in NEWCOMBE_1998], atol=5e-5)


def test_wilson_three_of_four_by_hand():
    # k = 3, n = 4, z = 1.959963984540054, z^2 = 3.841458820694125
    # 4 k (n - k) / n = 3;  sqrt(z^2 + 3) = sqrt(6.841458820694125) = 2.6156182
    # z * 2.6156182 = 5.1265176;  2k + z^2 = 9.8414588;  2 (n + z^2) = 15.6829176
    # low  = (9.8414588 - 5.1265176) / 15.6829176 = 4.7149412 / 15.6829176 = 0.300642
    # high = (9.8414588 + 5.1265176) / 15.6829176 = 14.9679764 / 15.6829176 = 0.954413
    z2 = Z95**2
    root = Z95 * math.sqrt(z2 + 3.0)
    lo, hi = wilson_interval(3, 4)
    assert float(lo) == pytest.approx((6 + z2 - root) / (2 * (4 + z2)), rel=1e-14)
    assert float(hi) == pytest.approx((6 + z2 + root) / (2 * (4 + z2)), rel=1e-14)
    assert float(lo) == pytest.approx(0.300642, abs=1e-6)
    assert float(hi) == pytest.approx(0.954413, abs=1e-6)


def test_wilson_equals_textbook_centre_half_width_form():
    # Wilson (1927): (p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)
    k = np.arange(0, 31)
    n = 30
    p = k / n
    z = Z95
    centre = (p + z**2 / (2 * n)) / (1 + z**2 / n)
    half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / (1 + z**2 / n)
    lo, hi = wilson_interval(k, n)
    np.testing.assert_allclose(lo, centre - half, atol=1e-14)
    np.testing.assert_allclose(hi, centre + half, atol=1e-14)


def test_wilson_extremes_are_exact():
    n = np.array([1, 4, 20, 1000])
    z2 = Z95**2
    lo0, hi0 = wilson_interval(0, n)
    assert np.all(lo0 == 0.0)  # exactly, not -1e-17
    np.testing.assert_allclose(hi0, z2 / (n + z2), rtol=1e-14)
    lon, hin = wilson_interval(n, n)
    assert np.all(hin == 1.0)
    np.testing.assert_allclose(lon, n / (n + z2), rtol=1e-14)


def test_wilson_symmetry_and_containment():
    n = 17
    k = np.arange(n + 1)
    lo, hi = wilson_interval(k, n)
    lo_c, hi_c = wilson_interval(n - k, n)
    np.testing.assert_allclose(lo, 1 - hi_c, atol=1e-14)
    assert np.all((lo <= k / n) & (k / n <= hi))
    assert np.all((lo >= 0) & (hi <= 1))


def test_wilson_widens_with_confidence_and_narrows_with_n():
    lo90, hi90 = wilson_interval(5, 10, confidence=0.90)
    lo99, hi99 = wilson_interval(5, 10, confidence=0.99)
    assert lo99 < lo90 and hi99 > hi90
    lo_big, hi_big = wilson_interval(500, 1000)
    assert hi_big - lo_big < hi90 - lo90


def test_wilson_zero_trials_is_nan_without_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lo, hi = wilson_interval([0, 2], [0, 4])
        rate = success_rate([0, 2], [0, 4])
    assert np.isnan(lo[0]) and np.isnan(hi[0])
    assert np.isfinite(lo[1]) and np.isfinite(hi[1])
    assert np.isnan(rate[0]) and rate[1] == 0.5


@pytest.mark.parametrize(
    ("k", "n", "match"),
    [
        (5, 4, "successes <= n"),
        (-1, 4, "successes <= n"),
        (1, -2, "successes <= n"),
        (1.5, 4, "integer counts"),
        (True, 4, "integer counts"),
        (np.nan, 4, "integer counts"),
    ],
)
def test_wilson_rejects_bad_counts(k, n, match):
    with pytest.raises(InputError, match=match):
        wilson_interval(k, n)


def test_wilson_accepts_integral_floats():
    lo, hi = wilson_interval(3.0, 4.0)
    assert float(lo) == pytest.approx(0.300642, abs=1e-6)


def test_ecdf_steps_and_scaling():
    x, f = ecdf([30, 10, 20, 20])
    np.testing.assert_array_equal(x, [10, 20, 30])
    np.testing.assert_allclose(f, [0.25, 0.75, 1.0])
    # 4 successes out of 10 trials: the curve ends at the success rate 0.4
    x, f = ecdf([30, 10, 20, 20], n_total=10)
    np.testing.assert_allclose(f, [0.1, 0.3, 0.4])


def test_ecdf_empty_and_bad_input():
    x, f = ecdf([], n_total=5)
    assert x.size == 0 and f.size == 0
    with pytest.raises(InputError, match="finite"):
        ecdf([1.0, np.nan])
    with pytest.raises(InputError, match="n_total"):
        ecdf([1, 2, 3], n_total=2)


def test_median_iqr_ignores_unsuccessful_trials():
    # successes 100, 200, 300: median 200; linear quartiles 100 + 0.5*100 = 150 and 250.
    r = median_iqr([100, 200, 300, -1], where=[True, True, True, False])
    assert (r.median, r.q25, r.q75, r.n) == (200.0, 150.0, 250.0, 3)
    assert r.iqr == 100.0
    # the failed trial's -1 would drag the median down if it were used
    assert median_iqr([100, 200, 300, -1]).median == 150.0


def test_median_iqr_ignores_nan_and_handles_nothing_selected():
    r = median_iqr([1.0, np.nan, 3.0])
    assert (r.median, r.n) == (2.0, 2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = median_iqr([5, 6], where=[False, False])
    assert math.isnan(r.median) and math.isnan(r.q25) and math.isnan(r.iqr) and r.n == 0


def test_masked_quantiles_validates():
    with pytest.raises(InputError, match="boolean"):
        masked_quantiles([1, 2], 0.5, where=[1, 0])
    with pytest.raises(InputError, match=r"\[0, 1\]"):
        masked_quantiles([1, 2], 1.5)
    np.testing.assert_allclose(masked_quantiles([1, 2, 3, 4], [0.25, 0.5]), [1.75, 2.5])
