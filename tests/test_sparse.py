"""Sparse formations: edge-list adjacency, neighbour lists in the compiled engine, exact minimum distance.

The reference of every kernel result here is the dense path on the same graph (the
adjacency as an ``(n, n)`` matrix), itself tested against the NumPy laws in
test_kernels.py, or a brute-force NumPy computation.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

import newtonform as nf
import newtonform.formation as formation_module
from newtonform import InputError
from newtonform.adjacency import EdgeAdjacency, csr_from_edges
from newtonform.cli import main
from newtonform.kernels import LawSpec, kernel_step, run_batch
from newtonform.kernels import _formation as kform
from newtonform.rigidity import henneberg_graph, knn_graph

N = 64  # more than LANE_MAX_ROBOTS: the j-lane engine


def grid_points(rows: int, cols: int) -> np.ndarray:
    r, c = np.divmod(np.arange(rows * cols), cols)
    return np.column_stack([c, r]).astype(float)


PTS = grid_points(8, 8)
EDGES = knn_graph(PTS, 4)


@pytest.fixture
def dense_kernels(monkeypatch):
    """Make the engine run every graph on the dense rows (formations built afterwards)."""
    monkeypatch.setattr(kform, "SPARSE_MAX_DENSITY", -1.0)


def fresh(storage="matrix", pts=PTS, edges=EDGES):
    return nf.Formation.from_points(pts, edges=edges, distance_storage=storage)


def brute_min_distance(x):
    """Smallest distance between two robots of each trial, ``(n_trials,)``, by NumPy."""
    diff = x[:, :, None, :] - x[:, None, :, :]
    d = np.sqrt(np.einsum("tijk,tijk->tij", diff, diff))
    n = x.shape[1]
    d[:, np.arange(n), np.arange(n)] = np.inf
    return d.min(axis=(1, 2))


# -- the graph held as edges ------------------------------------------------------------------------
def test_csr_lists_the_rows_of_the_dense_matrix():
    rng = np.random.default_rng(1)
    e = np.unique(np.sort(rng.integers(0, 30, (80, 2)), axis=1), axis=0)
    e = e[e[:, 0] != e[:, 1]]
    dense = np.zeros((30, 30), bool)
    dense[e[:, 0], e[:, 1]] = dense[e[:, 1], e[:, 0]] = True
    indptr, indices = csr_from_edges(30, e)
    for i in range(30):
        np.testing.assert_array_equal(indices[indptr[i] : indptr[i + 1]], np.flatnonzero(dense[i]))


def test_edge_adjacency_reads_like_the_matrix():
    e = np.array(EDGES)
    a = EdgeAdjacency(N, e)
    dense = np.zeros((N, N), bool)
    dense[e[:, 0], e[:, 1]] = dense[e[:, 1], e[:, 0]] = True
    np.testing.assert_array_equal(np.asarray(a), dense)
    assert a.shape == (N, N) and len(a) == N and a.sum() == dense.sum()
    np.testing.assert_array_equal(a.sum(axis=1), dense.sum(axis=1))
    np.testing.assert_array_equal(a[5], dense[5])
    assert a[0, 1] == dense[0, 1] and a[0, 9] == dense[0, 9] and a[-1, -2] == dense[-1, -2]
    np.testing.assert_array_equal(a[:, 3], dense[:, 3])
    np.testing.assert_array_equal(a.astype(float), dense.astype(float))
    with pytest.raises(ValueError, match="axis"):
        a.sum(axis=2)


def test_large_formation_keeps_its_edges_without_a_matrix(monkeypatch):
    monkeypatch.setattr(formation_module, "DENSE_ADJACENCY_MAX", 10)
    f = fresh("template")
    g = nf.Formation.from_points(PTS, edges=EDGES)  # the same, small limit too: compare with dense
    monkeypatch.setattr(formation_module, "DENSE_ADJACENCY_MAX", 10_000)
    d = nf.Formation.from_points(PTS, edges=EDGES)
    assert isinstance(f.adjacency, EdgeAdjacency) and isinstance(g.adjacency, EdgeAdjacency)
    assert isinstance(d.adjacency, np.ndarray)
    assert f.edges == d.edges == sorted(EDGES) and not f.is_complete
    np.testing.assert_array_equal(f.edge_array(), d.edge_array())
    np.testing.assert_allclose(f.edge_distances(), d.distances[tuple(d.edge_array().T)], rtol=1e-15)
    np.testing.assert_array_equal(f.distinct_distances(), d.distinct_distances())
    np.testing.assert_array_equal(np.asarray(f.adjacency), d.adjacency)
    assert "edges" in repr(f)


def test_edges_are_validated_with_the_same_messages(monkeypatch):
    monkeypatch.setattr(formation_module, "DENSE_ADJACENCY_MAX", 10)
    with pytest.raises(nf.FormationError, match="robot 63 has no edge"):
        nf.Formation.from_points(PTS, edges=[(i, i + 1) for i in range(62)])
    with pytest.raises(nf.FormationError, match=r"edge \[3, 3\] joins robot 3 to itself"):
        nf.Formation.from_points(PTS, edges=[(3, 3)])
    with pytest.raises(nf.FormationError, match=r"must be in 0\.\.63"):
        nf.Formation.from_points(PTS, edges=[(0, 64)])


def test_with_edges_keeps_the_distances():
    f = nf.get_formation("grid-3x4")
    g = f.with_edges([(0, 1), (1, 2), (2, 3)] + [(i, i + 4) for i in range(8)])
    np.testing.assert_array_equal(g.distances, f.distances)
    assert len(g.edges) == 11
    assert g.with_edges(None).is_complete


def test_consensus_offset_from_edges_equals_the_laplacian(monkeypatch):
    monkeypatch.setattr(formation_module, "DENSE_ADJACENCY_MAX", 10)
    f = fresh("template")
    law = nf.make_law("consensus", f)
    adj = np.asarray(f.adjacency).astype(float)
    lap = np.diag(adj.sum(axis=1)) - adj
    np.testing.assert_allclose(law.offset, lap @ f.template, atol=1e-12)
    np.testing.assert_array_equal(law._laplacian, lap)


# -- named graphs ------------------------------------------------------------------------------------
def test_knn_graph_is_the_stable_sort_of_each_row():
    """The partition in knn_graph against a full stable sort (ties to the lower index)."""
    rng = np.random.default_rng(3)
    for pts in (PTS, rng.uniform(0, 4, (50, 3)), np.round(rng.uniform(0, 3, (40, 2)))):
        pts = np.unique(pts, axis=0)
        for k in (1, 3, 6):
            d2 = ((pts[:, None] - pts[None]) ** 2).sum(-1)
            np.fill_diagonal(d2, np.inf)
            near = np.argsort(d2, axis=1, kind="stable")[:, :k]
            ref = np.unique(
                np.sort(np.column_stack([np.repeat(np.arange(len(pts)), k), near.ravel()]), 1), axis=0
            )
            assert knn_graph(pts, k) == [tuple(map(int, e)) for e in ref]


def test_with_graph_names():
    f = nf.get_formation("grid-6x6")
    assert nf.with_graph(f, "complete").is_complete
    k = nf.with_graph(f, "knn-3")
    assert k.name == "grid-6x6+knn-3" and k.edges == knn_graph(f.template, 3)
    h = nf.with_graph(f, "henneberg", seed=4)
    assert h.edges == henneberg_graph(36, 2, rng=4) and len(h.edges) == 2 * 36 - 3
    with pytest.raises(InputError, match="unknown graph 'ring'"):
        nf.with_graph(f, "ring")
    with pytest.raises(InputError, match=r"K must be in 1\.\.35"):
        nf.with_graph(f, "knn-36")


def test_with_graph_of_a_large_formation_holds_no_matrix(monkeypatch):
    import newtonform.graphs as graphs

    monkeypatch.setattr(graphs, "DENSE_ADJACENCY_MAX", 10)
    monkeypatch.setattr(formation_module, "DENSE_ADJACENCY_MAX", 10)
    f = graphs.with_graph(nf.Formation.from_points(PTS).with_robot_radius(0.2), "knn-4")
    assert isinstance(f.adjacency, EdgeAdjacency) and f.distance_storage == "template"
    assert f.robot_radius == 0.2 and f.edges == EDGES


# -- the kernels on neighbour lists ----------------------------------------------------------------
SPECS = [
    LawSpec.newton("error"),
    LawSpec.newton("inverse"),
    LawSpec.newton("sum"),
    LawSpec.gradient("gradient-squared", 0.01),
    LawSpec.gradient("gradient-distance", 0.1),
]


def _x0(n_trials, pts=PTS, spread=0.3, seed=0):
    return pts[None] + np.random.default_rng(seed).normal(0.0, spread, (n_trials, *pts.shape))


def _consensus_spec(f):
    return nf.make_law("consensus", f).kernel()


@pytest.mark.parametrize("storage", ["matrix", "template"])
@pytest.mark.parametrize("spec", [*SPECS, "consensus"], ids=lambda s: getattr(s, "law", s) and str(s)[:40])
def test_one_step_matches_the_dense_rows(spec, storage, monkeypatch):
    x0 = _x0(3)
    x0[0, 5] = x0[0, 6]  # coincident neighbours: the coincident-robot rule
    x0[1, 0] = x0[1, 63] + 1e-3  # a close pair that is not an edge
    sparse_f = fresh(storage)
    assert kform.formation_arrays(sparse_f).sparse
    monkeypatch.setattr(kform, "SPARSE_MAX_DENSITY", -1.0)
    dense_f = fresh(storage)
    assert not kform.formation_arrays(dense_f).sparse
    # the pair statistics are bit for bit those of the dense rows, except consensus, whose
    # dense loop the compiler contracts differently (an FMA in ||X_i - X_j||^2: 1 ulp)
    exact = spec != "consensus"
    if spec == "consensus":
        spec = _consensus_spec(dense_f)
    a = kernel_step(spec, x0, 0.05, sparse_f)
    b = kernel_step(spec, x0, 0.05, dense_f)
    # same pair terms, summed in another order (the dense rows' SIMD partial sums)
    np.testing.assert_allclose(a.direction, b.direction, rtol=1e-12, atol=1e-12 * np.abs(b.direction).max())
    np.testing.assert_allclose(a.displacement, b.displacement, rtol=1e-12, atol=1e-14)
    if exact:
        np.testing.assert_array_equal(a.max_error, b.max_error)
        np.testing.assert_array_equal(a.min_distance, b.min_distance)
    np.testing.assert_allclose(a.max_error, b.max_error, rtol=1e-15, atol=0)
    np.testing.assert_allclose(a.min_distance, b.min_distance, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(a.n_degenerate, b.n_degenerate)
    np.testing.assert_allclose(a.min_distance, brute_min_distance(x0), rtol=1e-15)


CONDITIONS = [
    None,
    (0.02, 0.0, 0, 0.0, np.inf),  # noise
    (0.0, 0.05, 0, 0.0, np.inf),  # range noise
    (0.0, 0.0, 3, 0.0, np.inf),  # delay
    (0.0, 0.0, 0, 0.3, np.inf),  # loss
    (0.0, 0.0, 0, 0.0, 1.3**2),  # sensing radius
    (0.01, 0.0, 2, 0.2, 1.5**2),  # all at once
]


@pytest.mark.parametrize("sensing", CONDITIONS, ids=lambda s: "ideal" if s is None else str(s))
@pytest.mark.parametrize("n_trials", [2, 40], ids=["run_blocks", "run_trials"])
def test_engine_matches_the_dense_rows_under_every_condition(sensing, n_trials, monkeypatch):
    x0 = _x0(n_trials, seed=2)
    lam = np.full((n_trials, N), 0.05)
    keys = np.arange(n_trials, dtype=np.uint64) * 7 + 3
    out = []
    for density in (kform.SPARSE_MAX_DENSITY, -1.0):
        monkeypatch.setattr(kform, "SPARSE_MAX_DENSITY", density)
        f = fresh()
        specs = (LawSpec.newton("error"), LawSpec.gradient("gradient-distance", 0.1), _consensus_spec(f))
        for spec in specs[: 3 if n_trials == 2 else 1]:  # run_trials: one law (each law compiles anew)
            out.append(
                run_batch(
                    spec, f, x0, lam, n_steps=4, rule=1, record_steps=[0, 1, 4], sensing=sensing,
                    update_prob=0.7 if sensing is not None else None, keys=keys,
                )
            )  # fmt: skip
    half = len(out) // 2
    for a, b in zip(out[:half], out[half:], strict=True):
        np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-11)
        # step 0, same positions: the same statistics up to the compiler's FMA contraction (1 ulp)
        np.testing.assert_allclose(a.max_error[:, 0], b.max_error[:, 0], rtol=1e-15, atol=0)
        np.testing.assert_allclose(a.max_error, b.max_error, rtol=0, atol=1e-11)
        np.testing.assert_allclose(a.min_distance, b.min_distance, rtol=1e-12)
        np.testing.assert_array_equal(a.step_sizes, b.step_sizes)
        np.testing.assert_array_equal(a.n_degenerate, b.n_degenerate)
        np.testing.assert_array_equal(a.failed, b.failed)


def test_min_distance_is_exact_over_all_pairs():
    """The cell-grid minimum against brute force: clustered, coincident, 3-D, spread-out robots."""
    rng = np.random.default_rng(5)
    pts3 = rng.uniform(0, 5, (N, 3))
    f3 = nf.Formation.from_points(pts3, edges=knn_graph(pts3, 3))
    for f, x in (
        (fresh(), rng.uniform(0, 2, (4, N, 2))),
        (fresh(), rng.normal(0, 1e-3, (4, N, 2))),
        (fresh(), np.concatenate([rng.uniform(0, 1e6, (2, N, 2)), rng.uniform(0, 1, (2, N, 2))])),
        (fresh(), np.repeat(rng.uniform(0, 3, (2, N // 2, 2)), 2, axis=1)),  # coincident pairs
        (f3, rng.uniform(0, 3, (3, N, 3))),
    ):
        got = kernel_step(LawSpec.newton(), x, 0.01, f).min_distance
        np.testing.assert_allclose(got, brute_min_distance(x), rtol=1e-15, atol=0)
        if f.dim == 2:  # the engine: the running minimum over steps 0 and 1 (no move)
            r = run_batch(LawSpec.newton(), f, x, np.zeros(x.shape[:2]), n_steps=1, record_steps=[0, 1])
            np.testing.assert_allclose(r.min_distance, brute_min_distance(x), rtol=1e-15, atol=0)


def test_every_law_runs_sparse_through_simulate_batch():
    f = nf.with_graph(nf.Formation.from_points(PTS), "knn-4")
    x0 = _x0(2, seed=4)
    for method in nf.LAWS.names():
        r = nf.simulate_batch(f, x0, n_steps=3, method=method, record_every=None, seed=1, noise_std=0.01)
        assert np.isfinite(r.positions).all(), method


def test_knn_grid_formation_forms():
    """A 10 x 10 grid on its 6-nearest-neighbour graph forms from a perturbed start (the sparse engine)."""
    pts = grid_points(10, 10)
    f = nf.with_graph(nf.Formation.from_points(pts), "knn-6")
    assert kform.formation_arrays(f).sparse
    x0 = _x0(4, pts, spread=0.15, seed=7)
    r = nf.simulate_batch(f, x0, n_steps=600, step_rule="adaptive", record_every=None)
    assert (r.max_error[:, -1] < 0.05).all(), r.max_error[:, -1]
    assert (r.max_error[:, 0] > 0.2).all()  # it did start away from the formation


@pytest.mark.parametrize(
    "sensing", [{}, dict(noise_std=0.01, delay_steps=2, loss_prob=0.1, sensing_radius=3.0)]
)
def test_a_sparse_step_allocates_no_n_by_n_array(sensing):
    n = 3000
    pts = grid_points(50, 60)
    f = nf.with_graph(nf.Formation.from_points(pts, distance_storage="template"), "knn-6")
    assert isinstance(f.adjacency, EdgeAdjacency)
    x0 = pts[None] + np.random.default_rng(0).normal(0.0, 0.1, (1, n, 2))
    nf.simulate_batch(f, x0, n_steps=2, record_every=None, seed=1, **sensing)  # compile
    tracemalloc.start()
    try:
        nf.simulate_batch(f, x0, n_steps=2, record_every=None, seed=1, **sensing)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < n * n * 8 / 20, peak  # 72 MB would be one (n, n) float64 array


def test_cli_simulate_graph(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(
        ["simulate", "--formation", "grid-6x6", "--graph", "knn-4", "--steps", "5", "--no-figures",
         "--output-dir", str(out)]
    )  # fmt: skip
    assert rc == 0 and (out / "summary.json").exists()
    assert main(["simulate", "--formation", "grid-6x6", "--graph", "knn-99", "--output-dir", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "K must be in 1..35" in err[0]


def test_metrics_of_an_edge_list_equal_the_dense_ones(monkeypatch):
    monkeypatch.setattr(formation_module, "DENSE_ADJACENCY_MAX", 10)
    sparse_f = fresh()
    monkeypatch.setattr(formation_module, "DENSE_ADJACENCY_MAX", 10_000)
    dense_f = fresh()
    assert isinstance(sparse_f.adjacency, EdgeAdjacency) and isinstance(dense_f.adjacency, np.ndarray)
    x = _x0(3, seed=9)[:, None] + np.random.default_rng(1).normal(0, 0.01, (3, 5, N, 2))  # (3, 5, N, 2)
    from newtonform import metrics

    for fn in (metrics.controlled_pair_distances, metrics.controlled_pair_errors):
        np.testing.assert_array_equal(fn(x, sparse_f), fn(x, dense_f))
    a, b = metrics.error_stats(x, sparse_f), metrics.error_stats(x, dense_f)
    for key in ("max", "mean", "rms"):
        np.testing.assert_array_equal(a[key], b[key])
    np.testing.assert_array_equal(
        metrics.oscillation_amplitude(x, sparse_f), metrics.oscillation_amplitude(x, dense_f)
    )


def test_a_saved_edge_list_formation_loads_back(tmp_path, monkeypatch):
    monkeypatch.setattr(formation_module, "DENSE_ADJACENCY_MAX", 10)
    f = fresh("template")
    traj = nf.simulate(f, _x0(1, seed=3)[0], n_steps=3)
    path = traj.save(tmp_path / "t.npz")
    with np.load(path) as z:
        assert "edges" in z and "adjacency" not in z and z["distances"].size == 0
    back = nf.Trajectory.load(path)
    assert isinstance(back.formation.adjacency, EdgeAdjacency) and back.formation.edges == f.edges
    assert back.formation.distance_storage == "template"
    np.testing.assert_array_equal(back.positions, traj.positions)
