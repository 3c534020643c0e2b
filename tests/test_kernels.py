"""The compiled kernels against the literal oracle and the NumPy reference.

The literal implementation (``controllers.literal``: explicit targets, Erkmen's
target function, a dense Jacobian solve, per pair) is the oracle; the
NumPy-vectorized one (``pairwise_directions_numpy``, ``Law._step_numpy``)
is the second reference. Tolerances are relative to ``max(1, |A_i|)``.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
import tracemalloc
from fractions import Fraction

import numba
import numpy as np
import pytest

import newtonform as nf
from newtonform import kernels
from newtonform._tolerances import COINCIDE_TOL
from newtonform.exceptions import FormationError, InputError
from newtonform.formation import TemplateDistances, pairwise_distances
from newtonform.kernels.engine import LANE_MAX_ROBOTS
from newtonform.laws import GradientSquared, NewtonPairwise
from newtonform.laws.literal import pairwise_directions_literal
from newtonform.laws.newton_pairwise import pairwise_directions_numpy

WEIGHTINGS = ("error", "inverse", "sum")
RTOL = 1e-12


def rel_err(a, ref):
    """Largest ``|a_i - ref_i| / max(1, |ref_i|)`` over robots (last axis = coordinates)."""
    scale = np.maximum(1.0, np.linalg.norm(ref, axis=-1))
    return float((np.linalg.norm(a - ref, axis=-1) / scale).max())


def literal_batch(x, f, weighting):
    out = [pairwise_directions_literal(xt, f.distances, f.adjacency, weighting) for xt in x]
    return np.array([a for a, _ in out]), np.array([n for _, n in out])


def well_conditioned(x, f, low=0.05):
    """Trials where every controlled pair has ``|gap| >= low`` and ``|1 - e_2| >= low``.

    The literal oracle evaluates F in absolute coordinates: its rounding error
    grows like eps |x|^2 / |gap| and eps |x| / |1 - e_2|; away from those it is
    accurate to about 1e-13 and can check the kernel to 1e-12.
    """
    diff = x[:, :, None, :] - x[:, None, :, :]
    delta = np.linalg.norm(diff, axis=-1)
    n = x.shape[1]
    delta[:, np.arange(n), np.arange(n)] = 1.0
    gap = f.distances[None] - delta
    e2 = gap * diff[..., 1] / delta
    adj = f.adjacency[None]
    ok = np.where(adj, (np.abs(gap) >= low) & (np.abs(1 - e2) >= low), True)
    return ok.all(axis=(1, 2))


def random_formation(rng, n, dim, edges=None):
    return nf.Formation.from_points(rng.uniform(0.0, 6.0, (n, dim)), edges=edges)


# -- the kernel against the literal oracle --------------------------------------------
@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("dim", [2, 3])
def test_random_configurations_match_literal(weighting, dim):
    rng = np.random.default_rng(100 + dim)
    f = random_formation(rng, 6, dim)
    x = rng.uniform(-2.0, 8.0, (120, 6, dim))
    x = x[well_conditioned(x, f)][:25]
    assert len(x) >= 20
    a, max_err, min_dist, n_deg = kernels.pairwise_directions(x, f.distances, f.adjacency, weighting)
    a_lit, n_lit = literal_batch(x, f, weighting)
    assert rel_err(a, a_lit) <= RTOL
    np.testing.assert_array_equal(n_deg, n_lit)
    _, e_np, d_np, _ = pairwise_directions_numpy(x, f.distances, f.adjacency, weighting)
    np.testing.assert_allclose(max_err, e_np, rtol=RTOL, atol=RTOL)
    np.testing.assert_allclose(min_dist, d_np, rtol=RTOL, atol=RTOL)


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_sparse_graph_matches_literal(weighting):
    rng = np.random.default_rng(7)
    f = random_formation(rng, 7, 2, edges=[(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 6), (0, 3)])
    x = rng.uniform(0.0, 6.0, (120, 7, 2))
    x = x[well_conditioned(x, f)][:20]
    a, _, _, n_deg = kernels.pairwise_directions(x, f.distances, f.adjacency, weighting)
    a_lit, n_lit = literal_batch(x, f, weighting)
    assert rel_err(a, a_lit) <= RTOL
    np.testing.assert_array_equal(n_deg, n_lit)


def two_robot(d, xj, xi):
    f = nf.Formation.from_distances([[0.0, d], [d, 0.0]], dim=2)
    return f, np.array([[xj, xi]], dtype=float)


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_coincident_robots_match_literal_and_separate_along_e1(weighting):
    rng = np.random.default_rng(3)
    f = random_formation(rng, 5, 2)
    x = rng.uniform(0.0, 6.0, (4, 5, 2))
    x[0, 3] = x[0, 1]  # exactly coincident
    x[1, 4] = x[1, 0] + [3e-13, -2e-13]  # within COINCIDE_TOL
    x[2, 2] = x[2, 0] = x[2, 1]  # three at one point
    a, _, min_dist, n_deg = kernels.pairwise_directions(x, f.distances, f.adjacency, weighting)
    a_lit, n_lit = literal_batch(x, f, weighting)
    assert rel_err(a, a_lit) <= 1e-11
    np.testing.assert_array_equal(n_deg, n_lit)
    assert n_deg[0] == 2 and n_deg[1] == 2 and n_deg[2] == 6 and n_deg[3] == 0
    assert min_dist[0] == 0.0 and min_dist[1] < COINCIDE_TOL
    # Two robots at one point, d = 3: e = (+-3, 0), A = (+-3, 0); robot 1 (> 0) goes +x.
    f2, x2 = two_robot(3.0, [1.0, 1.0], [1.0, 1.0])
    out = kernels.newton_pairwise_step(x2, np.full((1, 2), 0.25), f2, weighting=weighting)
    np.testing.assert_array_equal(out.displacement[0], [[-0.25, 0.0], [0.25, 0.0]])
    assert out.n_degenerate[0] == 2


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_robots_on_target_give_no_move_and_no_nan(weighting):
    # Exactly on target: |X_i - X_j| = d_ij, so every A_ij is 0 and nobody moves.
    f, x = two_robot(3.0, [0.0, 0.0], [3.0, 0.0])
    out = kernels.newton_pairwise_step(x, np.full((1, 2), 0.01), f, weighting=weighting)
    np.testing.assert_array_equal(out.direction, 0.0)
    np.testing.assert_array_equal(out.displacement, 0.0)
    assert out.n_degenerate[0] == 0
    # ||A_ij|| of 1e-13 (below ON_TARGET_TOL): the pair contributes nothing either way.
    f, x = two_robot(3.0, [0.0, 0.0], [0.0, 3.0 + 1e-13])
    a, _, _, _ = kernels.pairwise_directions(x, f.distances, f.adjacency, weighting)
    a_lit, _ = literal_batch(x, f, weighting)
    np.testing.assert_array_equal(a, 0.0)
    np.testing.assert_array_equal(a_lit, 0.0)
    # One robot on target with one neighbour, off target with the other.
    f = nf.Formation.from_points([[0.0, 0.0], [3.0, 0.0], [0.0, 4.0]])
    x = np.array([[[0.0, 0.0], [3.0, 0.0], [0.5, 4.5]]])
    a, *_ = kernels.pairwise_directions(x, f.distances, f.adjacency, weighting)
    a_lit, _ = literal_batch(x, f, weighting)
    assert np.isfinite(a).all() and rel_err(a, a_lit) <= RTOL


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_singular_and_near_singular_vertical_pairs_match_literal(weighting):
    # Robot 1 straight above robot 0: u = (0, 1), e = (0, d - dy) exactly, 1 - e_2 exact.
    cases = [(3.0, 2.0), (3.0, 2.0 + 2.0**-30), (3.0, 2.0 - 2.0**-40), (5.0, 4.0 + 2.0**-20)]
    for d, dy in cases:
        f = nf.Formation.from_points([[0.0, 0.0], [0.0, d], [4.0, 1.0]])
        x = np.array([[[0.0, 0.0], [0.0, dy], [4.5, 1.5]]])
        a, _, _, n_deg = kernels.pairwise_directions(x, f.distances, f.adjacency, weighting)
        a_lit, n_lit = literal_batch(x, f, weighting)
        assert rel_err(a, a_lit) <= RTOL, (d, dy)
        np.testing.assert_array_equal(n_deg, n_lit)
    # d - dy = 1 exactly: the pair (1, 0) is singular, contributes nothing, is counted.
    f = nf.Formation.from_points([[0.0, 0.0], [0.0, 3.0], [4.0, 1.0]])
    x = np.array([[[0.0, 0.0], [0.0, 2.0], [4.5, 1.5]]])
    _, _, _, n_deg = kernels.pairwise_directions(x, f.distances, f.adjacency, weighting)
    assert n_deg[0] == 1


def exact_newton_direction(xj, xi, d, weighting):
    """``A_i`` of one pair in exact rational arithmetic, for ``|X_i - X_j|`` = 5 exactly."""
    diff = [Fraction(a) - Fraction(b) for a, b in zip(xi, xj, strict=True)]
    delta = Fraction(5)
    assert sum(c * c for c in diff) == delta * delta
    gap = Fraction(d) - delta
    e = [gap * c / delta for c in diff]
    a = [e[0] / (1 - e[1]), e[1]]
    norm2 = a[0] ** 2 + a[1] ** 2
    w = {"sum": Fraction(1), "inverse": 1 / norm2, "error": abs(gap) / norm2}[weighting]
    return np.array([float(w * a[0]), float(w * a[1])]), float(abs(1 - e[1]))


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("eps", [2.0**-12, 2.0**-26, 2.0**-34])
def test_near_singular_jacobian_is_accurate(weighting, eps):
    # X_i - X_j = (3, 4), gap = 5/4 - eps: 1 - e_2 = 4 eps / 5, down to 5e-11.
    d = 6.25 - eps
    f, x = two_robot(d, [0.0, 0.0], [3.0, 4.0])
    a, _, _, n_deg = kernels.pairwise_directions(x, f.distances, f.adjacency, weighting)
    exact, cond = exact_newton_direction([0.0, 0.0], [3.0, 4.0], d, weighting)
    assert cond < 1e-3 and n_deg[0] == 0
    assert rel_err(a[0, 1], exact) <= RTOL
    # The oracle itself loses about eps |x| / |1 - e_2| to rounding: agree within that.
    a_lit, _ = literal_batch(x, f, weighting)
    assert rel_err(a[0, 1], a_lit[0, 1]) <= RTOL / cond


# -- the kernels against the NumPy reference -------------------------------------------
LAWS = [
    ("newton-pairwise", {"weighting": "error"}),
    ("newton-pairwise", {"weighting": "inverse"}),
    ("newton-pairwise", {"weighting": "sum"}),
    ("gradient-squared", {}),
    ("gradient-distance", {}),
    ("consensus", {}),
]


GEOMETRIES = [(2, None), (3, None), (2, "ring"), (1, None)]


@pytest.mark.parametrize(
    ("method", "opts", "dim", "edges"),
    [(m, o, d, e) for m, o in LAWS for d, e in GEOMETRIES if d >= 2 or m != "newton-pairwise"],
)
def test_every_law_matches_numpy_reference(method, opts, dim, edges):
    rng = np.random.default_rng(11 * dim + (edges is not None))
    n = 8
    ring = [(i, (i + 1) % n) for i in range(n)] + [(0, 4)] if edges == "ring" else None
    f = random_formation(rng, n, dim, edges=ring)
    ctrl = nf.make_law(method, f, **opts)
    x = rng.uniform(0.0, 6.0, (40, n, dim))
    x[0, 2] = x[0, 5]  # a coincident pair
    lam = rng.uniform(0.005, 0.05, (40, n))
    got, ref = ctrl.step(x, lam), ctrl._step_numpy(x, lam)
    np.testing.assert_allclose(got.displacement, ref.displacement, rtol=0, atol=RTOL * lam.max())
    np.testing.assert_allclose(got.max_error, ref.max_error, rtol=RTOL, atol=RTOL)
    np.testing.assert_allclose(got.min_distance, ref.min_distance, rtol=RTOL, atol=RTOL)
    np.testing.assert_array_equal(got.n_degenerate, ref.n_degenerate)
    assert got.displacement.shape == x.shape and got.displacement.flags.c_contiguous
    norms = np.linalg.norm(got.displacement, axis=-1)
    assert (norms <= lam * (1 + 1e-12)).all()


def test_newton_moves_have_length_lambda():
    f = nf.get_formation("paper-triangle")
    x = nf.random_initial_positions(f, n_trials=50, rng=5)
    lam = np.random.default_rng(5).uniform(0.001, 0.1, (50, 6))
    out = NewtonPairwise(f).step(x, lam)
    np.testing.assert_allclose(np.linalg.norm(out.displacement, axis=-1), lam, rtol=1e-14)


# -- the engine ----------------------------------------------------------------------
class _PythonLoop(NewtonPairwise):
    """A subclass: simulate_batch steps it through the Python loop, not the fused engine."""


class _PythonLoopGradient(GradientSquared):
    pass


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("n", [8, 13, 32])
def test_both_layouts_match_literal_from_8_to_32_robots(n, weighting):
    """From 8 to 32 robots the fused engine (trials in the lanes, each robot's sums in
    index order) and ``Law.step`` (robots in the lanes, SIMD partial sums) may differ in
    the last bits (docs/performance.md): both are within 1e-12 of the literal oracle."""
    rng = np.random.default_rng(n)
    ring = [(i, (i + 1) % n) for i in range(n)] + [(i, (i + 2) % n) for i in range(n)]
    f = random_formation(rng, n, 2, edges=ring)
    x = rng.uniform(0.0, 6.0, (4000, n, 2))
    x = x[well_conditioned(x, f)][:12]
    assert len(x) >= 6
    lam = 0.01
    b = nf.simulate_batch(
        f, x, n_steps=1, weighting=weighting, step_size=lam, record_every=1, check_rigidity=False
    )
    assert n <= LANE_MAX_ROBOTS  # the fused engine runs the trials in the lanes
    fused = (b.positions[:, 1] - b.positions[:, 0]) / lam
    a_lit, _ = literal_batch(x, f, weighting)
    unit_lit = a_lit / np.linalg.norm(a_lit, axis=-1, keepdims=True)
    assert rel_err(fused, unit_lit) <= RTOL
    a, *_ = kernels.pairwise_directions(x, f.distances, f.adjacency, weighting)
    assert rel_err(a, a_lit) <= RTOL
    assert rel_err(a / np.linalg.norm(a, axis=-1, keepdims=True), fused) <= RTOL


@pytest.mark.parametrize("adaptive", [False, True])
@pytest.mark.parametrize("python_cls", [_PythonLoop, _PythonLoopGradient])
def test_fused_engine_matches_python_loop(adaptive, python_cls):
    f = nf.get_formation("paper-parallelogram")
    x0 = nf.random_initial_positions(f, n_trials=12, rng=8)
    x0[3, 1] = x0[3, 4]  # coincident start
    kw = dict(
        n_steps=150, step_rule="adaptive" if adaptive else "fixed", record_every=7, tail=20, step_size=0.02
    )
    fused = nf.simulate_batch(f, x0, method=python_cls.name, **kw)
    loop = nf.simulate_batch(f, x0, method=python_cls(f), **kw)
    for field in (
        "steps",
        "positions",
        "step_sizes",
        "max_error",
        "min_distance",
        "n_degenerate",
        "failed",
        "tail_positions",
    ):
        np.testing.assert_array_equal(getattr(fused, field), getattr(loop, field), err_msg=field)
    np.testing.assert_allclose(fused.path_length, loop.path_length, rtol=1e-13)
    assert fused.method == loop.method and fused.config == loop.config


def test_engine_record_every_none_and_zero_steps():
    f = nf.get_formation("paper-triangle")
    x0 = nf.random_initial_positions(f, n_trials=3, rng=2)
    b = nf.simulate_batch(f, x0, n_steps=40, record_every=None, tail=40)
    np.testing.assert_array_equal(b.steps, [0, 40])
    np.testing.assert_array_equal(b.positions[:, 0], x0)
    np.testing.assert_array_equal(b.tail_positions[:, 0], x0)
    np.testing.assert_array_equal(b.tail_positions[:, -1], b.positions[:, -1])
    b0 = nf.simulate_batch(f, x0, n_steps=0)
    assert b0.max_error.shape == (3, 1) and (b0.n_degenerate == 0).all()
    np.testing.assert_array_equal(b0.final_positions, x0)


def test_a_trial_is_the_same_in_any_batch_and_with_any_thread_count():
    f = nf.get_formation("paper-triangle")
    x0 = nf.random_initial_positions(f, n_trials=40, rng=9)
    kw = dict(n_steps=120, step_rule="adaptive", tail=5)
    full = nf.simulate_batch(f, x0, **kw)
    for t in (0, 17, 39):
        one = nf.simulate_batch(f, x0[t : t + 1], **kw)
        np.testing.assert_array_equal(one.positions[0], full.positions[t])
        np.testing.assert_array_equal(one.max_error[0], full.max_error[t])
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        single = nf.simulate_batch(f, x0, **kw)
    finally:
        numba.set_num_threads(threads)
    np.testing.assert_array_equal(single.positions, full.positions)
    np.testing.assert_array_equal(single.tail_positions, full.tail_positions)


#: Compares, for each case, 4000 trials against the last 160 alone, on one thread: the
#: batch runs in blocks of 512 lanes (256 for newton-robust), the vectorized loops; the
#: 160 in blocks of 40, below those loops' minimum trip count (their scalar versions).
#: Prints the cases whose bits differ, as JSON.
_LANES_CASES_SCRIPT = """
import json
import numba, numpy as np
import newtonform as nf
from newtonform._rng import trial_keys
numba.set_num_threads(1)
conditions = dict(noise_std=0.05, delay_steps=7, loss_prob=0.5, update_prob=0.5, sensing_radius=4.0)
cases = [("newton-pairwise", {"weighting": w}, 2) for w in ("error", "inverse", "sum")]
cases += [(m, {}, 2) for m in ("gradient-squared", "gradient-distance", "consensus", "newton-robust")]
cases += [("newton-pairwise", conditions, 2), ("consensus", conditions, 2)]
cases += [("newton-pairwise", {"vehicle": "unicycle"}, 2), ("consensus", {}, 3), ("newton-robust", {}, 3)]
tri = nf.get_formation("paper-triangle")
f3 = nf.Formation.from_points(np.random.default_rng(3).uniform(0.0, 4.0, (7, 3)))
keys = trial_keys(1, 4000)  # each trial its own random numbers, in any batch
bad = []
for method, opts, dim in cases:
    f = tri if dim == 2 else f3
    x0 = nf.random_initial_positions(f, n_trials=4000, rng=np.random.default_rng(1))
    kw = dict(n_steps=200, method=method, record_every=10, check_rigidity=False, **opts)
    full = nf.simulate_batch(f, x0, seed=keys, **kw)
    part = nf.simulate_batch(f, x0[3840:], seed=keys[3840:], **kw)
    moved = (part.positions != full.positions[3840:]).reshape(160, -1).any(axis=1)
    n = int((moved | (part.path_length != full.path_length[3840:]).any(axis=1)).sum())
    if n:
        bad.append(f"{method} {opts} {dim}-D: {n} of 160 trials differ")
print(json.dumps(bad))
"""


def test_a_trial_is_the_same_in_vector_lanes_and_scalar_lanes():
    # Under fast-math contraction the vectorized loops and their scalar versions once
    # fused consensus's |move|^2 in different orders: 96 of these 160 trials differed in
    # the last bits. Only in a process that loads the kernels from the disk cache: it runs
    # the copy of _lanes_robot compiled into run_lanes, and the process that compiles them
    # calls _lanes_robot's own. So the cases run here, which compiles them or loads them,
    # and again in a new process, which loads them from the cache this one filled.
    buf = io.StringIO()
    threads = numba.get_num_threads()
    try:
        with contextlib.redirect_stdout(buf):
            exec(_LANES_CASES_SCRIPT, {})
    finally:
        numba.set_num_threads(threads)
    out = subprocess.run(
        [sys.executable, "-c", _LANES_CASES_SCRIPT], capture_output=True, text=True, check=True, timeout=600
    )
    runs = {
        where: json.loads(text.strip().splitlines()[-1])
        for where, text in (("this process", buf.getvalue()), ("a new process", out.stdout))
    }
    assert runs == {"this process": [], "a new process": []}


def test_lane_blocks_fit_newton_robust_sums():
    from newtonform.kernels._loops import _RS, _lanes_robust_start
    from newtonform.kernels.engine import LANES_WIDEST, lane_width

    # newton-robust keeps its sums at a row stride of _RS lanes: a wider block would
    # overlap its rows
    assert lane_width(10**6, robust=True) == _RS < LANES_WIDEST == lane_width(10**6)
    assert lane_width(1) == lane_width(1, robust=True) == 8
    assert lane_width(400 * numba.get_num_threads()) == 100  # four blocks per thread
    X = (np.zeros((6, _RS + 1)), np.zeros((6, _RS + 1)))
    robust = (0.1, np.zeros((2, 6)), True, None)
    with pytest.raises(ValueError, match="at most _RS trials"):
        _lanes_robust_start(0, 0, 0, _RS + 1, X, robust, None, np.empty((1, 2, 1, 1)), np.empty((2, 1, 1)))


def test_many_robot_trial_same_split_across_threads_or_whole():
    # 40 robots: a trial alone is split into robot blocks, in a batch of 64 it is one item.
    rng = np.random.default_rng(4)
    f = random_formation(rng, 40, 2)
    x0 = rng.uniform(0.0, 6.0, (64, 40, 2))
    kw = dict(n_steps=25, step_rule="adaptive", record_every=5)
    full = nf.simulate_batch(f, x0, **kw)
    one = nf.simulate_batch(f, x0[5:6], **kw)
    np.testing.assert_array_equal(one.positions[0], full.positions[5])
    ctrl = nf.make_law("newton-pairwise", f)
    manual = x0[5:6].copy()
    lam = np.full((1, 40), 0.01)
    for _ in range(25):
        out = ctrl.step(manual, lam)
        manual = manual + out.displacement
        lam = nf.make_step_rule("adaptive").update(lam, out.max_error)
    np.testing.assert_array_equal(manual[0], full.final_positions[5])


def test_no_nan_or_inf_leaves_the_kernels():
    f = nf.get_formation("paper-triangle")
    x = np.zeros((2, 6, 2))  # everyone at one point
    x[1] = 1e29 * np.random.default_rng(0).uniform(-1, 1, (6, 2))
    for method in ("newton-pairwise", "gradient-squared", "gradient-distance", "consensus"):
        out = nf.make_law(method, f).step(x, np.full((2, 6), 0.01))
        for arr in out.displacement, out.max_error, out.min_distance:
            assert np.isfinite(arr).all(), method
    with pytest.raises(InputError, match=r"positions reach 2e\+30; the compiled kernels"):
        NewtonPairwise(f).step(np.full((1, 6, 2), 2e30), np.full((1, 6), 0.01))
    with pytest.raises(
        InputError, match="plus n_steps times the step size|step_size' parameter of simulate is too large"
    ):
        nf.simulate_batch(f, np.full((1, 6, 2), 1e29), n_steps=10, step_size=1e29)


# -- distances from the template -------------------------------------------------------
def test_template_storage_reads_like_the_matrix_and_gives_the_same_steps():
    rng = np.random.default_rng(12)
    pts = rng.uniform(0.0, 5.0, (9, 2))
    dense = nf.Formation.from_points(pts)
    lazy = nf.Formation.from_points(pts, distance_storage="template", name="lazy")
    assert isinstance(lazy.distances, TemplateDistances)
    assert lazy.distance_storage == "template" and dense.distance_storage == "matrix"
    d = lazy.distances
    np.testing.assert_allclose(np.asarray(d), pairwise_distances(pts), rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(d[3], dense.distances[3], rtol=1e-15)
    assert d[2, 7] == pytest.approx(dense.distances[2, 7], rel=1e-15)
    assert d.shape == (9, 9) and len(d) == 9 and d.max() == pytest.approx(dense.distances.max())
    assert lazy.with_name("again").distance_storage == "template"
    x = rng.uniform(0.0, 5.0, (30, 9, 2))
    lam = np.full((30, 9), 0.02)
    for method in ("newton-pairwise", "gradient-distance", "consensus"):
        a = nf.make_law(method, dense).step(x, lam)
        b = nf.make_law(method, lazy).step(x, lam)
        np.testing.assert_allclose(b.displacement, a.displacement, rtol=0, atol=1e-13)
        np.testing.assert_allclose(b.max_error, a.max_error, rtol=0, atol=1e-13)
    run = nf.simulate_batch(lazy, x[:4], n_steps=30, step_rule="adaptive")
    ref = nf.simulate_batch(dense, x[:4], n_steps=30, step_rule="adaptive")
    np.testing.assert_allclose(run.positions, ref.positions, rtol=0, atol=1e-9)


def test_template_storage_validates_like_the_matrix():
    with pytest.raises(FormationError, match=r"robots 1 and 3 coincide at \[1.0, 2.0\]"):
        nf.Formation.from_points([[0, 0], [1, 2], [5, 5], [1, 2]], distance_storage="template")
    with pytest.raises(FormationError, match="distance_storage must be one of 'matrix', 'template'"):
        nf.Formation.from_points([[0, 0], [1, 2]], distance_storage="float32")
    f = nf.Formation.from_points([[0, 0], [1, 2], [3, 1]], distance_storage="template")
    with pytest.raises(FormationError, match="must use their points as its template"):
        nf.Formation(distances=f.distances, template=f.template + 1.0, adjacency=f.adjacency)


def test_template_step_allocates_no_pair_matrix():
    # 2000 robots: one (n, n) float64 matrix would be 32 MB, (n, n, 2) 64 MB.
    rng = np.random.default_rng(13)
    n = 2000
    f = nf.Formation.from_points(rng.uniform(0.0, 100.0, (n, 2)), distance_storage="template")
    ctrl = nf.make_law("newton-pairwise", f)
    x = rng.uniform(0.0, 100.0, (1, n, 2))
    lam = np.full((1, n), 0.01)
    ctrl.step(x, lam)  # compile, cache the formation's arrays
    tracemalloc.start()
    out = ctrl.step(x, lam)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert np.isfinite(out.displacement).all()
    assert peak < 2e6


# -- compilation cache -----------------------------------------------------------------
def test_compiled_kernels_load_from_the_disk_cache_in_a_new_process():
    f = nf.get_formation("paper-triangle")
    nf.simulate_batch(f, nf.random_initial_positions(f, n_trials=2, rng=0), n_steps=3)
    code = (
        "import json, numpy as np, newtonform as nf\n"
        "from newtonform.kernels import _loops\n"
        "f = nf.get_formation('paper-triangle')\n"
        "nf.simulate_batch(f, nf.random_initial_positions(f, n_trials=2, rng=0), n_steps=3)\n"
        "s = _loops.run_lanes.stats\n"
        "print(json.dumps({'hits': sum(s.cache_hits.values()), "
        "'misses': sum(s.cache_misses.values())}))\n"
    )
    env = dict(os.environ)
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True, timeout=120
    )
    stats = json.loads(out.stdout.strip().splitlines()[-1])
    assert stats == {"hits": 1, "misses": 0}


def test_small_steps_run_on_one_thread_with_the_same_bits(monkeypatch):
    import numba

    from newtonform.kernels import step as kstep

    f = nf.get_formation("paper-triangle")
    x0 = nf.random_initial_positions(f, n_trials=3, rng=5)
    lam = np.full((3, f.n_robots), 0.01)
    before = numba.get_num_threads()
    small = kstep.newton_pairwise_step(x0, lam, f)
    assert numba.get_num_threads() == before
    seen = []
    kstep.few_threads(lambda: seen.append(numba.get_num_threads()), 1)()
    assert seen == [1] and numba.get_num_threads() == before
    monkeypatch.setattr(kstep, "FEW_THREADS_WORK", 0)  # every step on all threads
    wide = kstep.newton_pairwise_step(x0, lam, f)
    assert np.array_equal(small.displacement, wide.displacement)
    assert np.array_equal(small.max_error, wide.max_error)
