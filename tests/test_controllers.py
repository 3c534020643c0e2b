"""Formation controllers: the paper's equations (eq. 11-19) and the shared contract."""

import numpy as np
import pytest

import newtonform as nf
from newtonform.laws import LAWS, WEIGHTINGS, make_law
from newtonform.laws.literal import (
    moving_target,
    pairwise_directions_literal,
    single_directions_literal,
)
from newtonform.target_function import TargetFunction

TRI = nf.get_formation("paper-triangle")


def _unit(a):
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    return np.divide(a, n, out=np.zeros_like(a), where=n > 0)


def test_moving_target_is_on_the_line_at_the_desired_distance():
    # docs/paper-reading.md section 2: Z_ij = X_j + d_ij (X_i - X_j)/||X_i - X_j||, not X_j itself
    xi, xj = np.array([4.0, 0.0]), np.array([0.0, 0.0])
    z, coincident = moving_target(xi, xj, 3.0, 0, 1)
    np.testing.assert_allclose(z, [3.0, 0.0])
    assert not coincident
    z, coincident = moving_target(xj, xj, 3.0, 1, 0)
    np.testing.assert_allclose(z, [3.0, 0.0])  # coincident: +e1 for i > j
    assert coincident


@pytest.mark.parametrize("weighting", list(WEIGHTINGS))
@pytest.mark.parametrize("dim", [2, 3])
def test_pairwise_matches_literal_oracle(weighting, dim, rng):
    f = TRI if dim == 2 else nf.get_formation("octahedron")
    ctrl = make_law("newton-pairwise", f, weighting=weighting)
    x = rng.uniform(0, 10, size=(8, f.n_robots, dim))
    lam = np.full((8, f.n_robots), 0.01)
    out = ctrl.step(x, lam)
    for t in range(8):
        a, n_deg = pairwise_directions_literal(x[t], f.distances, f.adjacency, weighting)
        np.testing.assert_allclose(out.displacement[t], 0.01 * _unit(a), rtol=1e-12, atol=1e-14)
        assert out.n_degenerate[t] == n_deg


def test_pairwise_each_aij_is_the_m1_target_function_step(rng):
    # eq. 14 with the target of eq. 13: one TargetFunction per pair, summed ("sum" weighting)
    x = rng.uniform(0, 10, size=(6, 2))
    want = np.zeros_like(x)
    for i in range(6):
        for j in range(6):
            if i != j:
                z, _ = moving_target(x[i], x[j], TRI.distances[i, j], i, j)
                want[i] += TargetFunction([z]).newton_step(x[i])
    a, _ = pairwise_directions_literal(x, TRI.distances, TRI.adjacency, "sum")
    np.testing.assert_allclose(a, want, rtol=1e-12)


@pytest.mark.parametrize(
    "name, box, n_trials, lam",
    [("paper-triangle", 10.0, 5, 0.02), ("tetrahedron", 3.0, 3, 0.01)],
)
def test_newton_single_matches_literal_oracle(rng, name, box, n_trials, lam):
    # power-basis (literal) and product-form (batched) interpolation differ in round-off
    f = nf.get_formation(name)
    ctrl = make_law("newton-single", f)
    x = rng.uniform(0, box, size=(n_trials, f.n_robots, f.dim))
    out = ctrl.step(x, np.full((n_trials, f.n_robots), lam))
    for t in range(n_trials):
        a, n_deg = single_directions_literal(x[t], f.distances, f.adjacency)
        np.testing.assert_allclose(out.displacement[t], lam * _unit(a), rtol=1e-6, atol=1e-9)
        assert out.n_degenerate[t] == n_deg


def test_edge_cases_are_finite_and_documented():
    ctrl = make_law("newton-pairwise", TRI, weighting="inverse")
    # robots 0 and 1 coincide; robot 3 sits exactly on its target from robot 0
    x = TRI.template.copy() + 2.0
    x[1] = x[0]
    out = ctrl.step(x[None], np.full((1, 6), 0.01))
    assert np.all(np.isfinite(out.displacement))
    assert out.n_degenerate[0] >= 2  # the pair (0, 1) seen from both sides
    a, n_deg = pairwise_directions_literal(x, TRI.distances, TRI.adjacency, "inverse")
    np.testing.assert_allclose(out.displacement[0], 0.01 * _unit(a), rtol=1e-12, atol=1e-14)
    assert out.min_distance[0] == 0.0


def test_robot_in_formation_does_not_move():
    for weighting in WEIGHTINGS:
        ctrl = make_law("newton-pairwise", TRI, weighting=weighting)
        out = ctrl.step(TRI.template[None] + 1.0, np.full((1, 6), 0.01))
        np.testing.assert_allclose(out.displacement, 0.0, atol=1e-12)
        np.testing.assert_allclose(out.max_error, 0.0, atol=1e-12)


def test_singular_pair_contributes_nothing():
    # two robots, target of robot 1 exactly one unit above it along x2: 1 - e2 = 0
    f = nf.Formation.from_points([[0.0, 0.0], [0.0, 3.0]])
    x = np.array([[[0.0, 0.0], [0.0, 2.0]]])  # delta = 2, d = 3: e for robot 1 = (0, +1)
    out = make_law("newton-pairwise", f, weighting="sum").step(x, np.full((1, 2), 0.1))
    assert out.n_degenerate[0] == 1
    np.testing.assert_allclose(out.displacement[0, 1], 0.0)
    np.testing.assert_allclose(out.displacement[0, 0], [0.0, -0.1])  # robot 0 moves away
    a, n_deg = pairwise_directions_literal(x[0], f.distances, f.adjacency, "sum")
    assert n_deg == 1 and np.all(a[1] == 0)


def test_translation_invariance(rng):
    x = rng.uniform(0, 10, size=(4, 6, 2))
    shift = np.array([37.5, -12.25])
    for weighting in WEIGHTINGS:
        ctrl = make_law("newton-pairwise", TRI, weighting=weighting)
        a = ctrl.step(x, np.full((4, 6), 0.01)).displacement
        b = ctrl.step(x + shift, np.full((4, 6), 0.01)).displacement
        np.testing.assert_allclose(a, b, atol=1e-11)


def test_pair_errors_eq18(rng):
    x = rng.uniform(0, 10, size=(2, 6, 2))
    out = make_law("newton-pairwise", TRI).step(x, np.full((2, 6), 0.01))
    d = np.linalg.norm(x[:, :, None] - x[:, None], axis=-1)
    xi = np.abs(d - TRI.distances)
    np.testing.assert_allclose(out.max_error, xi.max(axis=2), rtol=1e-12)
    off = ~np.eye(6, dtype=bool)
    np.testing.assert_allclose(out.min_distance, d[:, off].min(axis=1), rtol=1e-12)


def test_sparse_graph_uses_only_its_edges(rng):
    pts = nf.get_formation("polygon-4").template
    ring = nf.Formation.from_points(pts, edges=[[0, 1], [1, 2], [2, 3], [3, 0]])
    x = rng.uniform(0, 3, size=(3, 4, 2))
    out = make_law("newton-pairwise", ring).step(x, np.full((3, 4), 0.01))
    for t in range(3):
        a, _ = pairwise_directions_literal(x[t], ring.distances, ring.adjacency, "error")
        np.testing.assert_allclose(out.displacement[t], 0.01 * _unit(a), rtol=1e-12, atol=1e-14)
    d = np.linalg.norm(x[:, :, None] - x[:, None], axis=-1)
    xi = np.where(ring.adjacency, np.abs(d - ring.distances), 0.0)
    np.testing.assert_allclose(out.max_error, xi.max(axis=2), rtol=1e-12)


# -- the contract every registered controller keeps ---------------------------------
@pytest.mark.parametrize("method", sorted(LAWS))
def test_contract(method, rng):
    ctrl = make_law(method, TRI)
    x = rng.uniform(0, 10, size=(7, 6, 2))
    lam = rng.uniform(0.005, 0.05, size=(7, 6))
    out = ctrl.step(x, lam)
    assert out.displacement.shape == (7, 6, 2)
    assert out.max_error.shape == (7, 6)
    assert out.min_distance.shape == (7,)
    assert out.n_degenerate.shape == (7,)
    assert np.all(np.isfinite(out.displacement))
    # no robot moves more than its lambda
    assert np.all(np.linalg.norm(out.displacement, axis=-1) <= lam * (1 + 1e-12))
    # a trial's step does not depend on the batch it is in
    alone = ctrl.step(x[3:4], lam[3:4])
    np.testing.assert_array_equal(alone.displacement[0], out.displacement[3])
    # inputs are not modified
    x2 = x.copy()
    ctrl.step(x2, lam)
    np.testing.assert_array_equal(x2, x)


@pytest.mark.parametrize("method", sorted(LAWS))
def test_every_method_reaches_the_triangle_from_near_it(method, rng):
    f = TRI
    x0 = f.template + rng.normal(scale=0.3, size=f.template.shape)
    traj = nf.simulate(f, x0, n_steps=600, method=method, step_size=0.01, step_rule="adaptive")
    if method == "newton-single":
        # docs/paper-reading.md section 3: approach 1 drives robots to one of their targets,
        # not to the formation
        assert not traj.converged
    else:
        assert traj.converged, traj.message


def test_newton_steps_have_length_exactly_lambda(rng):
    x = rng.uniform(0, 10, size=(5, 6, 2))
    lam = rng.uniform(0.001, 0.1, size=(5, 6))
    for method in ("newton-pairwise", "newton-single"):
        out = make_law(method, TRI).step(x, lam)
        np.testing.assert_allclose(np.linalg.norm(out.displacement, axis=-1), lam, rtol=1e-12)


def test_bad_controller_options():
    with pytest.raises(nf.InputError, match="unknown method 'magic'"):
        make_law("magic", TRI)
    with pytest.raises(nf.InputError, match="'weighting' option of law 'newton-pairwise' must be one of"):
        make_law("newton-pairwise", TRI, weighting="heavy")
    with pytest.raises(nf.InputError, match="takes no option 'weighting'"):
        make_law("consensus", TRI, weighting="sum")
    with pytest.raises(nf.InputError, match="needs dim >= 2"):
        make_law("newton-pairwise", nf.Formation.from_points([[0.0], [1.0]]))
    with pytest.raises(nf.InputError, match="gain"):
        make_law("gradient-squared", TRI, gain=-1.0)
    with pytest.raises(nf.InputError, match="positions must have shape"):
        make_law("consensus", TRI).step(np.zeros((1, 5, 2)), np.ones((1, 5)))


def test_batched_erkmen_step_equals_target_function(rng):
    from newtonform.laws.newton_single import batched_erkmen_step

    z = rng.uniform(-3, 3, size=(6, 4, 3))
    x = rng.uniform(-3, 3, size=(6, 3))
    step, deg = batched_erkmen_step(x, z, 1e-12, 1e-12)
    assert not deg.any()
    for b in range(6):
        np.testing.assert_allclose(step[b], TargetFunction(z[b]).newton_step(x[b]), rtol=1e-8, atol=1e-10)
    # a shared interpolation node is degenerate and gives a zero step
    z[0, 1, 0] = z[0, 2, 0]
    step, deg = batched_erkmen_step(x, z, 1e-12, 1e-12)
    assert deg[0] and not deg[1:].any() and np.all(step[0] == 0)
