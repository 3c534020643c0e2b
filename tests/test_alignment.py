"""Procrustes residuals, the mirrored flag and the physical limit (minimax placement).

References: scipy's orthogonal Procrustes (O(d)) and Kabsch rotation fit (SO(3)), a
dense angle grid for SO(2), brute force over rotation and translation for the
minimax placement, and two closed forms: two robots (half the length error) and a
shape scaled about its enclosing-circle centre by ``s`` (``(s - 1) rho``, rho the
template's enclosing radius: the offsets of the boundary points average out only if
every robot travels ``(s - 1) rho``).
"""

import numpy as np
import pytest

import newtonform as nf
from newtonform import shapes
from newtonform.alignment import minimax_placement, mirrored, physical_limit, procrustes_residual
from newtonform.exceptions import InputError

TRI = nf.get_formation("paper-triangle")
OCT = shapes.octahedron(side=6.0)
PAR = nf.get_formation("paper-parallelogram")


def _rot2(theta, reflect=False):
    c, s = np.cos(theta), np.sin(theta)
    r = np.array([[c, -s], [s, c]])
    return r @ np.diag([1.0, -1.0]) if reflect else r


def _random_rotation_3d(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def test_procrustes_residual_matches_scipy_orthogonal_procrustes():
    linalg = pytest.importorskip("scipy.linalg")
    rng = np.random.default_rng(3)
    for dim in (2, 3):
        c = rng.normal(size=(7, dim))
        x = rng.normal(size=(5, 7, dim)) * 3.0
        got = procrustes_residual(x, c, reflection=True)
        for t in range(5):
            cc, p = c - c.mean(0), x[t] - x[t].mean(0)
            r, _ = linalg.orthogonal_procrustes(cc, p)
            want = np.sqrt(((cc @ r - p) ** 2).sum() / len(c))
            assert got[t] == pytest.approx(want, rel=1e-10, abs=1e-12)
        np.testing.assert_allclose(got, nf.metrics.shape_error(x, c), rtol=1e-12)


def test_rotation_only_residual_matches_kabsch_in_3d_and_an_angle_grid_in_2d():
    transform = pytest.importorskip("scipy.spatial.transform")
    rng = np.random.default_rng(4)
    c = rng.normal(size=(6, 3))
    x = rng.normal(size=(4, 6, 3))
    got = procrustes_residual(x, c, reflection=False)
    for t in range(4):
        cc, p = c - c.mean(0), x[t] - x[t].mean(0)
        rot, _ = transform.Rotation.align_vectors(p, cc)
        want = np.sqrt(((rot.apply(cc) - p) ** 2).sum() / len(c))
        assert got[t] == pytest.approx(want, rel=1e-8)
    c2 = rng.normal(size=(5, 2))
    x2 = rng.normal(size=(5, 2))
    theta = np.linspace(0.0, 2 * np.pi, 200001)
    cc, p = c2 - c2.mean(0), x2 - x2.mean(0)
    rots = np.stack(
        [np.stack([np.cos(theta), -np.sin(theta)], -1), np.stack([np.sin(theta), np.cos(theta)], -1)], -2
    )
    grid = np.sqrt(((np.einsum("kab,nb->kna", rots, cc) - p) ** 2).sum(-1).mean(-1)).min()
    assert procrustes_residual(x2, c2, reflection=False) == pytest.approx(grid, rel=1e-8)


def test_a_mirror_image_is_flagged_and_a_rotated_copy_is_not():
    c = TRI.template
    turned = c @ _rot2(0.9).T + [4.0, 1.0]
    flipped = c @ _rot2(0.9, reflect=True).T + [4.0, 1.0]
    assert not mirrored(turned, c)
    assert mirrored(flipped, c)
    assert procrustes_residual(flipped, c, reflection=True) < 1e-12
    assert procrustes_residual(flipped, c, reflection=False) > 0.5
    c3 = OCT.template @ np.diag([1.0, 1.0, 1.3])  # the octahedron is its own mirror image; stretch it
    rng = np.random.default_rng(5)
    r = _random_rotation_3d(rng)
    np.testing.assert_array_equal(
        mirrored(np.stack([c3 @ r.T, (c3 * [1, 1, -1]) @ r.T]), c3 + 0.0), [False, True]
    )


def test_a_start_that_is_the_shape_has_limit_zero_in_any_placement():
    c = TRI.template
    starts = np.stack([c, c @ _rot2(2.1).T + [7.0, -3.0], c @ _rot2(-0.4, reflect=True).T + 50.0])
    assert np.all(physical_limit(starts, c, 0.01) <= 1e-6 / 0.01 + 1e-9)
    rng = np.random.default_rng(6)
    r = _random_rotation_3d(rng)
    placed = np.stack([OCT.template @ r.T + [1.0, 2.0, 3.0], OCT.template + 4.0])
    # 3-D is a local search: the attained value, close to 0
    assert np.all(physical_limit(placed, OCT.template, 0.01) < 1e-3)


def test_limit_of_two_robots_is_half_the_length_error():
    c = np.array([[0.0, 0.0], [1.0, 0.0]])
    x = np.array([[[3.0, 1.0], [3.0, 4.0]], [[0.0, 0.0], [0.2, 0.1]]])
    want = np.abs(np.linalg.norm(x[:, 1] - x[:, 0], axis=-1) - 1.0) / 2.0 / 0.02
    np.testing.assert_allclose(physical_limit(x, c, 0.02), want, atol=1e-6 / 0.02)


@pytest.mark.parametrize("shape", [TRI, nf.get_formation("paper-parallelogram"), OCT])
def test_a_scaled_shape_needs_the_scaled_enclosing_radius(shape):
    c = shape.template
    centre, rho = _enclosing_centre(c)
    s = 1.7
    x = (c - centre) * s + centre
    got = physical_limit(x, c, 0.01)
    want = (s - 1.0) * rho / 0.01
    assert got >= want - 1e-6 / 0.01  # never below the minimum
    assert got == pytest.approx(want, abs=(1e-6 if shape.dim == 2 else 1e-3) / 0.01)


def _enclosing_centre(c):
    """Brute-force minimum enclosing ball: the best of the pair midpoints and circumcentres."""
    import itertools

    best = (None, np.inf)
    n, dim = c.shape
    for k in range(2, dim + 2):
        for sub in itertools.combinations(range(n), k):
            p = c[list(sub)]
            # centre in the affine hull of p, equidistant from them
            a = 2.0 * (p[1:] - p[0])
            b = (p[1:] ** 2).sum(1) - (p[0] ** 2).sum()
            basis = (p[1:] - p[0]).T
            try:
                coef = np.linalg.solve(a @ basis, b - a @ p[0])
            except np.linalg.LinAlgError:
                continue
            centre = p[0] + basis @ coef
            r = np.linalg.norm(c - centre, axis=1).max()
            if r < best[1]:
                best = (centre, r)
    return best


def _brute_force_minimax(x, c, n_angles=360):
    """min over an angle grid (both reflections) and a three-level translation grid of the max distance.

    Its excess over the minimum is at most ``rho pi / n_angles`` (angle) plus ``sqrt(2) range / 2000``
    (translation: 21 x 21 points, refined twice around the best by a factor 10).
    """
    theta = np.arange(n_angles) * 2 * np.pi / n_angles
    rots = np.concatenate([[_rot2(t) for t in theta], [_rot2(t, True) for t in theta]])
    off = x[None] - np.einsum("kab,nb->kna", rots, c)  # (K, n, 2)
    lo, hi = off.min(1), off.max(1)
    unit = np.stack(np.meshgrid(np.linspace(-1, 1, 21), np.linspace(-1, 1, 21)), -1).reshape(-1, 2)
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    for _ in range(3):
        t = centre[:, None] + unit[None] * half[:, None]  # (K, G, 2)
        f = np.linalg.norm(off[:, None] - t[:, :, None], axis=-1).max(-1)
        centre, half = t[np.arange(len(t)), f.argmin(1)], half / 10.0
    return f.min()


def test_minimax_placement_matches_brute_force_over_rotation_and_translation():
    rng = np.random.default_rng(7)
    c = np.array([[0.0, 0.0], [2.0, 0.0], [0.5, 1.5], [1.8, 1.1]])
    x = rng.uniform(0.0, 4.0, size=(3, 4, 2))
    radius, rot, trans = minimax_placement(x, c)
    placed = c @ np.swapaxes(rot, -1, -2) + trans[:, None]
    np.testing.assert_allclose(np.linalg.norm(x - placed, axis=-1).max(-1), radius, rtol=1e-12)  # attained
    rho = np.linalg.norm(c - _enclosing_centre(c)[0], axis=1).max()
    for t in range(len(x)):
        brute = _brute_force_minimax(x[t], c)
        grid_error = rho * np.pi / 360 + np.sqrt(2) * (np.ptp(x[t], axis=0).max() + 2 * rho) / 2000
        assert radius[t] <= brute + 1e-6
        assert brute - radius[t] <= grid_error


def test_limit_is_the_same_in_steps_for_every_step_size_and_per_trial():
    x = nf.random_initial_positions(TRI, n_trials=3, rng=1)
    a = physical_limit(x, TRI.template, 0.01)
    np.testing.assert_allclose(physical_limit(x, TRI.template, [0.01, 0.02, 0.04]), a / [1, 2, 4])
    assert physical_limit(x[0], TRI.template, 0.01) == pytest.approx(a[0])


def test_bad_input_is_named():
    with pytest.raises(InputError, match="positions"):
        physical_limit(np.zeros((3, 5, 2)), TRI.template)
    with pytest.raises(InputError, match="step_size"):
        physical_limit(TRI.template, TRI.template, 0.0)
    with pytest.raises(InputError, match="4-D"):
        physical_limit(np.zeros((5, 4)), np.eye(5, 4))
    with pytest.raises(InputError, match="finite"):
        procrustes_residual(np.full((6, 2), np.nan), TRI.template)


def test_the_plane_enclosing_circle_is_the_ball_code_bit_for_bit():
    """``_enclosing_2d`` (the branch and bound's) against the general 3-D code with z = 0."""
    from newtonform._enclosing import _enclosing, _enclosing_2d

    rng = np.random.default_rng(11)
    for k in range(4000):
        n = int(rng.integers(1, 9))
        p = np.zeros((n, 3))
        if k % 4 == 0:
            p[:, :2] = rng.normal(size=(n, 2))
        elif k % 4 == 1:  # repeated and collinear points on a small lattice
            p[:, :2] = rng.integers(-2, 3, size=(n, 2))
        elif k % 4 == 2:  # exactly collinear
            t = rng.normal(size=n)
            p[:, 0], p[:, 1] = t, 2.0 * t + 1.0
        else:  # a tiny cluster far away
            p[:, :2] = rng.normal(size=(n, 2)) * 1e-9 + 1e6
        cx, cy, _, r = _enclosing(p)
        assert _enclosing_2d(p) == (cx, cy, r)


def _level_by_level_angles(x, c, order, rho, tol, n0):
    """The 2-D branch and bound with every trial's cells in one array per level (NumPy)."""
    from newtonform._enclosing import _placed_radius_2d

    n_trials = len(x)
    trial = np.repeat(np.arange(n_trials), 2 * n0)
    sign = np.tile(np.repeat([1.0, -1.0], n0), n_trials)
    hw = np.pi / n0
    theta = np.tile(np.tile((np.arange(n0) + 0.5) * 2.0 * hw, 2), n_trials)
    best = np.full(n_trials, np.inf)
    arg_t, arg_s = np.zeros(n_trials), np.ones(n_trials)
    p = np.zeros((len(c), 3))
    while trial.size:
        f = np.array(
            [_placed_radius_2d(x, t, c, order, th, s, p) for t, th, s in zip(trial, theta, sign, strict=True)]
        )
        for k in range(trial.size):
            if f[k] < best[trial[k]]:
                best[trial[k]], arg_t[trial[k]], arg_s[trial[k]] = f[k], theta[k], sign[k]
        alive = f - rho * hw < best[trial] - tol
        trial, theta, sign = trial[alive], theta[alive], sign[alive]
        hw /= 3.0
        trial, sign = np.repeat(trial, 3), np.repeat(sign, 3)
        theta = (theta[:, None] + np.array([-2.0 * hw, 0.0, 2.0 * hw])[None]).ravel()
    return arg_t, arg_s


def test_the_compiled_branch_and_bound_visits_the_cells_of_the_level_by_level_search():
    from newtonform._enclosing import minimax_angles_2d

    rng = np.random.default_rng(5)
    for shape in (TRI, PAR):
        c = shape.template - _enclosing_centre(shape.template)[0]
        rho = float(np.linalg.norm(c, axis=1).max())
        x = rng.uniform(0.0, 10.0, size=(6, shape.n_robots, 2))
        x[0] = shape.template  # already the shape: the minimum is 0
        order = np.random.default_rng(0).permutation(shape.n_robots)
        got_t, got_s = np.zeros(len(x)), np.ones(len(x))
        minimax_angles_2d(x, c, order, rho, 1e-3, 12, got_t, got_s)
        want_t, want_s = _level_by_level_angles(x, c, order, rho, 1e-3, 12)
        np.testing.assert_array_equal(got_t, want_t)
        np.testing.assert_array_equal(got_s, want_s)


def test_a_large_template_from_a_small_start_keeps_the_certified_minimum():
    """The branch and bound bounded by the start's enclosing radius (smaller than the template's).

    References: the same search bounded by the template's radius only (certified too, with
    more cells) and brute force over rotation and translation.
    """
    from newtonform._enclosing import minimax_angles_2d

    rng = np.random.default_rng(8)
    angle = np.sort(rng.uniform(0.0, 2 * np.pi, 12))
    c = 5.0 * np.stack([np.cos(angle), np.sin(angle)], -1) + rng.normal(scale=0.3, size=(12, 2))
    x = rng.uniform(0.0, 0.5, size=(3, 12, 2))
    tol = 1e-6
    radius = minimax_placement(x, c, tol=tol)[0]
    centre, rho = _enclosing_centre(c)
    cc = c - centre
    order = np.random.default_rng(0).permutation(12)
    arg_t, arg_s = np.zeros(3), np.ones(3)
    minimax_angles_2d(x.copy(), cc, order, rho, tol, 48, arg_t, arg_s)
    for t in range(3):
        placed = cc @ _rot2(arg_t[t], arg_s[t] < 0).T
        template_bound = _enclosing_centre(x[t] - placed)[1]
        assert abs(radius[t] - template_bound) <= tol + 1e-12
        rho_x = _enclosing_centre(x[t])[1]
        assert rho_x < rho / 5  # the regime where the start's radius bounds the search
        brute = _brute_force_minimax(x[t], c)
        grid_error = rho_x * np.pi / 360 + np.sqrt(2) * (np.ptp(x[t], axis=0).max() + 2 * rho) / 2000
        assert radius[t] <= brute + tol
        assert brute - radius[t] <= grid_error
