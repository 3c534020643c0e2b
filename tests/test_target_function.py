"""Erkmen's target function (eq. 1-10) and the pairwise closed form (eq. 13-14)."""

import numpy as np
import pytest

import newtonform as nf
from newtonform import SingularJacobianError, TargetFunction, TargetFunctionError

PAPER_TARGETS = [[1.0, 1.0], [2.0, 3.0], [3.0, 8.0]]


def test_paper_worked_example_coefficients():
    # Paper section II, eq. 4-6: c1 = 4, c2 = 0.5, c3 = -3. c1 multiplies
    # (x-1)(x-2) (target 3 left out), c2 (x-2)(x-3) (target 1), c3 (x-1)(x-3) (target 2).
    tf = TargetFunction(PAPER_TARGETS)
    w = tf.lagrange_weights[0]
    c1, c2, c3 = w[2], w[0], w[1]
    assert (c1, c2, c3) == (4.0, 0.5, -3.0)


def test_paper_eq8_exactly():
    # eq. 8: F = [x1 x2 - (0.5 x1^3 + 3.5 x1^2 - 9 x1 + 6), x2 - 1.5 x1^2 + 2.5 x1 - 2]
    tf = TargetFunction(PAPER_TARGETS)
    np.testing.assert_array_equal(tf.f1_coeffs, [0.5, 3.5, -9.0, 6.0])
    np.testing.assert_array_equal(tf.poly_coeffs[0], [1.5, -2.5, 2.0])
    rng = np.random.default_rng(0)
    for x1, x2 in rng.uniform(-5, 5, size=(20, 2)):
        want = [x1 * x2 - (0.5 * x1**3 + 3.5 * x1**2 - 9 * x1 + 6), x2 - 1.5 * x1**2 + 2.5 * x1 - 2]
        np.testing.assert_allclose(tf([x1, x2]), want, rtol=1e-13, atol=1e-12)


def test_targets_are_roots_of_the_paper_example():
    tf = TargetFunction(PAPER_TARGETS)
    for z in PAPER_TARGETS:
        np.testing.assert_array_equal(tf(z), [0.0, 0.0])


@pytest.mark.parametrize("n", [2, 3, 4])
@pytest.mark.parametrize("m", [1, 2, 3, 5])
def test_random_targets_are_roots(n, m, rng):
    z = rng.uniform(-3, 3, size=(m, n))
    tf = TargetFunction(z)
    for zi in z:
        np.testing.assert_allclose(tf(zi), 0.0, atol=1e-9)
    # ... and a random point is not
    assert np.linalg.norm(tf(rng.uniform(-3, 3, size=n) + 10)) > 1e-3


@pytest.mark.parametrize("n,m", [(2, 1), (2, 3), (3, 2), (3, 4), (4, 3)])
def test_jacobian_matches_finite_differences(n, m, rng):
    tf = TargetFunction(rng.uniform(-2, 2, size=(m, n)))
    x = rng.uniform(-2, 2, size=n)
    h = 1e-6
    fd = np.empty((n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = h
        fd[:, k] = (tf(x + e) - tf(x - e)) / (2 * h)
    np.testing.assert_allclose(tf.jacobian(x), fd, rtol=1e-6, atol=1e-6)


def test_newton_converges_quadratically_near_a_target():
    tf = TargetFunction(PAPER_TARGETS)
    x = np.array([2.05, 3.1])
    errs = []
    for _ in range(4):
        x = x + tf.newton_step(x)
        errs.append(np.linalg.norm(x - [2.0, 3.0]))
    # e_{k+1} <= C e_k^2 with a moderate C while the error is above round-off
    ratios = [errs[k + 1] / errs[k] ** 2 for k in range(2) if errs[k] > 1e-7]
    assert ratios and max(ratios) < 50
    assert errs[-1] < 1e-12


def test_shared_coordinate_is_a_clear_error():
    with pytest.raises(TargetFunctionError, match=r"targets Z_1 .* and Z_2 .* share coordinate x1"):
        TargetFunction([[1.0, 2.0], [1.0, 5.0]])
    # the last coordinate is no interpolation node: sharing it is fine
    TargetFunction([[1.0, 2.0], [3.0, 2.0]])
    with pytest.raises(TargetFunctionError, match="share coordinate x2"):
        TargetFunction([[1.0, 2.0, 0.0], [3.0, 2.0, 1.0]])


@pytest.mark.parametrize("bad", [[[1.0]], [[np.nan, 1.0]], np.zeros((0, 2)), [[[1.0, 2.0]]]])
def test_malformed_targets(bad):
    with pytest.raises(TargetFunctionError):
        TargetFunction(bad)


def test_singular_jacobian_is_reported_not_nan():
    tf = TargetFunction(PAPER_TARGETS)
    # det J = x2 - P2(x1) + Q'(x1); at x1 = 3: P2 = 8, Q' = 2, so x2 = 6 is singular
    assert tf.is_singular([3.0, 6.0])
    with pytest.raises(SingularJacobianError, match="singular"):
        tf.newton_step([3.0, 6.0])
    assert not tf.is_singular([3.0, 6.5])


@pytest.mark.parametrize("n", [2, 3, 5])
def test_pairwise_closed_form_equals_general_m1(n, rng):
    for _ in range(20):
        x, z = rng.uniform(-4, 4, size=(2, n))
        general = TargetFunction(z[None]).newton_step(x)
        np.testing.assert_allclose(nf.pairwise_newton_step(x, z), general, rtol=1e-12, atol=1e-12)


def test_pairwise_closed_form_singular_line():
    # singular where z2 - x2 = 1
    with pytest.raises(SingularJacobianError):
        nf.pairwise_newton_step([0.0, 0.0], [3.0, 1.0])
    tf = TargetFunction([[3.0, 1.0]])
    assert tf.is_singular([0.0, 0.0])


def test_single_target_step_lands_on_the_target_when_level():
    # e2 = 0: the step is exactly e (no distortion)
    np.testing.assert_allclose(nf.pairwise_newton_step([1.0, 2.0], [4.0, 2.0]), [3.0, 0.0])
