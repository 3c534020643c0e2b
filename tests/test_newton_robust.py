"""newton-robust (the Newton step towards a Procrustes-fitted target) and the gradient laws' gain rule."""

import json

import numpy as np
import pytest

import newtonform as nf
from newtonform.cli import main
from newtonform.laws import NewtonRobust, make_law
from newtonform.laws.gradient import stability_gain, template_hessian
from newtonform.laws.newton_robust import procrustes_targets
from newtonform.shapes import octahedron, paper_parallelogram, paper_triangle, regular_polygon

TRI = paper_triangle()
PAR = paper_parallelogram()


class _NumpyRobust(NewtonRobust):
    """newton-robust through its NumPy reference (the simulation then runs its NumPy loop)."""

    def _step(self, positions, step_sizes, observed, visible, own=None):
        return self._step_numpy(positions, step_sizes, observed, visible, own)


def _fit_cost(y, c, q, t):
    return float(((y - c @ q - t) ** 2).sum())


def _brute_force_target_2d(y, c, i):
    """Robot i's target by a search over angles and both reflections (no SVD, no closed form)."""
    yb, cb = y.mean(0), c.mean(0)
    yc, cc = y - yb, c - cb
    best = (np.inf, None)
    for refl in (1.0, -1.0):
        lo, hi = 0.0, 2 * np.pi
        for width in (2 * np.pi, 0.01, 1e-4, 1e-6):
            th = np.linspace(lo, hi, 2001)
            cos, sin = np.cos(th), np.sin(th)
            # placements c @ q: a rotation, then (refl = -1) a mirror of the second axis
            q = np.stack([np.stack([cos, sin], -1), np.stack([-sin, cos], -1)], -2) @ np.diag([1.0, refl])
            cost = ((yc[None] - np.einsum("ja,tab->tjb", cc, q)) ** 2).sum(axis=(1, 2))
            k = int(np.argmin(cost))
            lo, hi = th[k] - width / 1000, th[k] + width / 1000
            if cost[k] < best[0]:
                best = (cost[k], q[k])
    q = best[1]
    return cc[i] @ q + yb


def test_the_fit_is_the_least_squares_placement_2d(rng):
    # an independent search over O(2) finds the same target as the law's closed form
    x = rng.uniform(0, 10, size=(5, 6, 2))
    a, _ = procrustes_targets(x, TRI.template, np.broadcast_to(TRI.adjacency, (5, 6, 6)))
    for t in range(5):
        for i in (0, 3, 5):
            z = _brute_force_target_2d(x[t], TRI.template, i)
            np.testing.assert_allclose(a[t, i] + x[t, i], z, atol=1e-5)


def test_polar_factor_2d_matches_the_svd(rng):
    # the closed form (sqrt(x^2 + y^2), not hypot, since it vectorizes), compiled and NumPy,
    # against U V^T of the SVD, over scales from 1e-100 to 1e100
    from newtonform.kernels._loops import _polar2
    from newtonform.laws.newton_robust import _best_orthogonal

    m = rng.standard_normal((400, 2, 2)) * 10.0 ** rng.uniform(-100, 100, (400, 1, 1))
    u, _, vt = np.linalg.svd(m)
    want = u @ vt
    got = _best_orthogonal(m)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    for t in range(len(m)):
        q = np.array(_polar2(m[t, 0, 0], m[t, 0, 1], m[t, 1, 0], m[t, 1, 1])).reshape(2, 2)
        np.testing.assert_array_equal(q, got[t])  # the kernel rounds as the NumPy reference
    np.testing.assert_array_equal(_best_orthogonal(np.zeros((1, 2, 2)))[0], np.eye(2))


def test_the_fit_is_the_least_squares_placement_3d(rng):
    # compiled (Jacobi SVD) vs NumPy (LAPACK SVD), and no random orthogonal placement fits better
    f = octahedron(side=6.0)
    x = rng.uniform(0, 10, size=(4, 6, 3))
    lam = np.full((4, 6), 100.0)
    law = NewtonRobust(f, robust_gain=1.0)
    got = law.step(x, lam).displacement
    want = law._step_numpy(x, lam).displacement
    np.testing.assert_allclose(got, want, atol=1e-12)
    c = f.template - f.template.mean(0)
    for t in range(4):
        yb = x[t].mean(0)
        z = x[t] + got[t]  # every robot's target: one shared fit with exact observations
        q, *_ = np.linalg.lstsq(c, z - yb, rcond=None)
        best = _fit_cost(x[t], c, q, yb)
        g = np.linalg.qr(rng.normal(size=(4000, 3, 3)))[0] * rng.choice([-1.0, 1.0], size=(4000, 1, 1))
        costs = ((x[t][None] - yb - np.einsum("ja,tab->tjb", c, g)) ** 2).sum(axis=(1, 2))
        assert best <= costs.min() + 1e-9
        np.testing.assert_allclose(q @ q.T, np.eye(3), atol=1e-9)  # the targets are a rigid copy


def test_move_is_the_capped_newton_step(rng):
    x = rng.uniform(0, 10, size=(6, 6, 2))
    lam = rng.uniform(0.005, 0.05, size=(6, 6))
    a, _ = procrustes_targets(x, TRI.template, np.broadcast_to(TRI.adjacency, (6, 6, 6)))
    out = NewtonRobust(TRI, robust_gain=0.3).step(x, lam)
    length = np.minimum(lam, 0.3 * np.linalg.norm(a, axis=-1))
    want = a / np.linalg.norm(a, axis=-1, keepdims=True) * length[..., None]
    np.testing.assert_allclose(out.displacement, want, rtol=1e-10, atol=1e-15)


@pytest.mark.parametrize("flip", [False, True])
def test_equivariance(rng, flip):
    # rotating (or mirroring) and translating every observation moves the moves the same way
    x = rng.uniform(0, 10, size=(3, 6, 2))
    obs = x[:, None] + rng.normal(scale=0.3, size=(3, 6, 6, 2))
    lam = np.full((3, 6), 0.5)
    th = 0.7
    q = np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]])
    if flip:
        q = q @ np.diag([1.0, -1.0])
    shift = np.array([-4.0, 2.5])
    law = NewtonRobust(TRI, robust_gain=1.0)
    a = law.step(x, lam, observed=obs).displacement
    b = law.step(x @ q + shift, lam, observed=obs @ q + shift).displacement
    np.testing.assert_allclose(b, a @ q, atol=1e-12)


def test_step_with_observations_matches_the_numpy_reference(rng):
    for f in (TRI,):
        t, n, d = 4, f.n_robots, f.dim
        x = rng.uniform(0, 10, size=(t, n, d))
        obs = x[:, None] + rng.normal(scale=0.2, size=(t, n, n, d))
        own = x + rng.normal(scale=0.2, size=x.shape)
        vis = rng.random((t, n, n)) < 0.7
        vis[:, np.arange(n), np.arange(n)] = False
        lam = np.full((t, n), 0.02)
        for own_position in ("snapshot", "current"):
            law = NewtonRobust(f, own_position=own_position)
            got = law.step(x, lam, observed=obs, visible=vis, own=own)
            want = law._step_numpy(x, lam, obs, vis, own)
            np.testing.assert_allclose(got.displacement, want.displacement, atol=1e-13)
            np.testing.assert_allclose(got.max_error, want.max_error, atol=1e-13)
            np.testing.assert_array_equal(got.n_degenerate, want.n_degenerate)


def test_a_robot_that_sees_nobody_does_not_move(rng):
    x = rng.uniform(0, 10, size=(1, 6, 2))
    vis = np.zeros((1, 6, 6), dtype=bool)
    out = NewtonRobust(TRI).step(
        x, np.full((1, 6), 0.01), observed=np.broadcast_to(x[:, None], (1, 6, 6, 2)), visible=vis
    )
    np.testing.assert_array_equal(out.displacement, 0.0)


def _hard_starts(f, rng):
    n = f.n_robots
    line = np.zeros((n, 2))
    line[:, 0] = np.linspace(0, 10, n)
    coincident = np.full((n, 2), 5.0)
    clusters = np.repeat([[1.0, 1.0], [9.0, 9.0]], [n // 2, n - n // 2], axis=0)
    mirrored = f.template * [1.0, -1.0] + 0.01 * rng.normal(size=(n, 2))
    return np.stack([line, coincident, clusters, mirrored, *rng.uniform(0, 10, size=(4, n, 2))])


@pytest.mark.parametrize("f", [TRI, PAR], ids=lambda f: f.name)
def test_forms_both_paper_shapes_from_hard_starts(f, rng):
    x0 = _hard_starts(f, rng)
    b = nf.simulate_batch(f, x0, n_steps=1500, method="newton-robust", record_every=None)
    assert (b.max_error[:, -1] < 1e-6).all(), b.max_error[:, -1]
    # coincident start: all robots fit the identity placement of the template about the point
    np.testing.assert_allclose(
        b.final_positions[1] - b.final_positions[1].mean(0), f.template - f.template.mean(0), atol=1e-5
    )


def test_octahedron_in_3d_compiled_equals_numpy(rng):
    f = octahedron(side=6.0)
    x0 = rng.uniform(0, 10, size=(4, 6, 3))
    a = nf.simulate_batch(f, x0, n_steps=800, method="newton-robust", record_every=100)
    b = nf.simulate_batch(f, x0, n_steps=800, method=_NumpyRobust(f), record_every=100)
    np.testing.assert_allclose(a.positions, b.positions, atol=1e-10)
    assert (a.max_error[:, -1] < 1e-3).all()


def test_compiled_lanes_engine_equals_numpy_under_sensing(rng):
    # n <= 32: trials in the lanes; delay (with the snapshot), noise and lost updates at once
    x0 = rng.uniform(0, 10, size=(3, 6, 2))
    opts = dict(noise_std=0.05, delay_steps=4, loss_prob=0.3, seed=7, record_every=50)
    a = nf.simulate_batch(TRI, x0, n_steps=300, method="newton-robust", **opts)
    b = nf.simulate_batch(TRI, x0, n_steps=300, method=_NumpyRobust(TRI), **opts)
    np.testing.assert_allclose(a.positions, b.positions, atol=1e-8)
    np.testing.assert_allclose(a.max_error, b.max_error, atol=1e-8)


def test_compiled_robots_engine_equals_numpy(rng):
    # n > 32: the other robots in the lanes; ideal, then delay with the snapshot
    f = regular_polygon(40, side=1.0)
    x0 = rng.uniform(0, 10, size=(2, 40, 2))
    for opts in ({}, {"delay_steps": 5, "seed": 3}):
        a = nf.simulate_batch(f, x0, n_steps=200, method="newton-robust", record_every=50, **opts)
        b = nf.simulate_batch(f, x0, n_steps=200, method=_NumpyRobust(f), record_every=50, **opts)
        np.testing.assert_allclose(a.positions, b.positions, atol=1e-10)
    assert nf.build_pipeline(f, method="newton-robust").compiled() is not None


def test_holds_up_under_noise_delay_and_loss(rng):
    x0 = rng.uniform(0, 10, size=(16, 6, 2))
    for opts in ({"noise_std": 0.05}, {"delay_steps": 30}, {"loss_prob": 0.9}):
        b = nf.simulate_batch(
            TRI, x0, n_steps=1500, method="newton-robust", seed=2, record_every=None, **opts
        )
        assert (b.max_error[:, -100:].max(axis=1) < 0.05).all(), (opts, b.max_error[:, -1])


def test_snapshot_is_faster_than_the_current_position_under_delay(rng):
    # research/robust_law/REPORT.md section 4: the fit mixing time stamps slows convergence
    x0 = rng.uniform(0, 10, size=(16, 6, 2))
    steps = {}
    for own in ("snapshot", "current"):
        b = nf.simulate_batch(
            TRI, x0, n_steps=3000, method="newton-robust", delay_steps=200, own_position=own
        )
        steps[own] = np.median(nf.metrics.convergence_steps(b.max_error, 0.05))
    assert steps["snapshot"] < steps["current"]


def test_options_and_bad_input():
    law = make_law("newton-robust", TRI, robust_gain=0.5, own_position="current")
    assert law.config == {"robust_gain": 0.5, "own_position": "current"}
    with pytest.raises(
        nf.InputError, match="'robust_gain' option of law 'newton-robust' must be a number in"
    ):
        make_law("newton-robust", TRI, robust_gain=1.5)
    with pytest.raises(nf.InputError, match="'own_position' option"):
        make_law("newton-robust", TRI, own_position="later")
    with pytest.raises(nf.InputError, match="own must have shape"):
        law.step(np.zeros((1, 6, 2)), np.ones((1, 6)), own=np.zeros((1, 5, 2)))


def test_cli_method_newton_robust(tmp_path, capsys):
    out = tmp_path / "r"
    args = ["simulate", "--formation", "paper-parallelogram", "--method", "newton-robust", "--steps", "900"]
    assert main([*args, "--robust-gain", "1", "--output-dir", str(out), "--no-figures"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["method"] == "newton-robust"
    assert summary["converged"]
    assert main([*args, "--robust-gain", "2", "--output-dir", str(out), "--no-figures"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--robust-gain must be a number in (0, 1]" in err[0]


# -- the gradient laws' stability-bound gain ---------------------------------------------------
def _potential(x, f, kind):
    """The gradient laws' potentials, written out pair by pair (an independent reference)."""
    v = 0.0
    for i, j in f.edges:
        r = np.linalg.norm(x[i] - x[j])
        d = f.distances[i, j]
        v += 0.25 * (r * r - d * d) ** 2 if kind == "squared" else 0.5 * (r - d) ** 2
    return v


def _numerical_hessian(f, kind, h=1e-4):
    x0 = np.asarray(f.template, dtype=float).ravel()
    m = x0.size
    hess = np.empty((m, m))
    shape = f.template.shape
    for a in range(m):
        for b in range(m):
            e_a = np.eye(m)[a] * h
            e_b = np.eye(m)[b] * h
            fpp = _potential((x0 + e_a + e_b).reshape(shape), f, kind)
            fpm = _potential((x0 + e_a - e_b).reshape(shape), f, kind)
            fmp = _potential((x0 - e_a + e_b).reshape(shape), f, kind)
            fmm = _potential((x0 - e_a - e_b).reshape(shape), f, kind)
            hess[a, b] = (fpp - fpm - fmp + fmm) / (4 * h * h)
    return hess


@pytest.mark.parametrize("kind", ["squared", "distance"])
def test_template_hessian_matches_finite_differences(kind):
    for f in (TRI, PAR):
        num = _numerical_hessian(f, kind)
        np.testing.assert_allclose(template_hessian(f, kind), num, atol=1e-5 * np.abs(num).max())
        lmax = np.linalg.eigvalsh(num)[-1]
        assert stability_gain(f, kind) == pytest.approx(0.9 * 2 / lmax, rel=1e-6)


@pytest.mark.parametrize("method", ["gradient-squared", "gradient-distance"])
def test_beyond_the_bound_the_gradient_law_diverges(method):
    # near the template, unclipped: 0.9 x the bound 2 / lambda_max contracts, 1.1 x grows
    f = PAR
    k90 = make_law(method, f, gain_rule="stability-bound").gain
    bound = k90 / 0.9
    kind = "squared" if method == "gradient-squared" else "distance"
    w, v = np.linalg.eigh(template_hessian(f, kind))
    x0 = f.template + 1e-7 * v[:, -1].reshape(f.template.shape)
    growth = {}
    for factor in (0.9, 1.1):
        law = make_law(method, f, gain=factor * bound)
        x = x0[None].copy()
        for _ in range(80):
            x += law.step(x, np.full((1, 6), 1e3)).displacement
        dev = x[0] - x[0].mean(0) - (f.template - f.template.mean(0))
        growth[factor] = np.linalg.norm(dev) / 1e-7
    assert growth[0.9] < 1e-2
    assert growth[1.1] > 1e2


def test_gain_rule_options():
    g = make_law("gradient-squared", TRI, gain_rule="stability-bound")
    assert g.gain == pytest.approx(stability_gain(TRI, "squared"))
    assert g.gain > 4 * make_law("gradient-squared", TRI).gain
    with pytest.raises(nf.InputError, match="give gain or gain_rule='stability-bound', not both"):
        make_law("gradient-distance", TRI, gain=0.1, gain_rule="stability-bound")
    with pytest.raises(nf.InputError, match="takes no option 'gain_rule'"):
        make_law("consensus", TRI, gain_rule="stability-bound")
    p = nf.build_pipeline(PAR, method="gradient-distance", gain_rule="stability-bound").params()
    assert p["gain_rule"] == "stability-bound" and p["gain"] == pytest.approx(stability_gain(PAR, "distance"))


def test_one_dimensional_formation(rng):
    # O(1) is {+1, -1}: the fit may mirror the line; the compiled engine pads it to 2-D
    f = nf.Formation.from_points([[0.0], [1.0], [3.0], [6.0]])
    x0 = rng.uniform(0, 10, size=(6, 4, 1))
    b = nf.simulate_batch(f, x0, n_steps=1500, method="newton-robust", record_every=None)
    assert (b.max_error[:, -1] < 1e-9).all()
    lam = np.full((6, 4), 0.01)
    law = NewtonRobust(f)
    np.testing.assert_allclose(
        law.step(x0, lam).displacement, law._step_numpy(x0, lam).displacement, atol=1e-15
    )


def test_stability_bound_refuses_a_dense_hessian_too_large():
    pts = np.stack(np.meshgrid(np.arange(50.0), np.arange(41.0)), -1).reshape(-1, 2)
    big = nf.Formation.from_points(pts, distance_storage="template")
    with pytest.raises(nf.InputError, match="needs n_robots \\* dim <= 4000"):
        make_law("gradient-squared", big, gain_rule="stability-bound")
