"""Rigidity of formation graphs: hand-worked graphs, numerical properties, generators, CLI.

Notation: n robots in d dimensions, m edges, S = expected rank = d n - d (d + 1) / 2
(n >= d + 1) or n (n - 1) / 2 (n <= d + 1). A graph is globally rigid (n >= d + 2) iff a
generic realization has an equilibrium stress whose stress matrix has rank n - d - 1
(Connelly 2005; Gortler, Healy, Thurston 2010). In 2-D that is equivalent to 3-connected
and redundantly rigid (Jackson and Jordan 2005), which the comments use to derive answers.
"""

import ast
import dataclasses
import itertools
from pathlib import Path

import numpy as np
import pytest

import newtonform.rigidity as rig
from newtonform import Formation, InputError, get_formation
from newtonform.cli import main
from newtonform.rigidity import (
    RigidityReport,
    analyze_rigidity,
    expected_rank,
    henneberg_graph,
    knn_graph,
    rigidity_matrix,
    separating_pairs,
    stress_matrix,
    trivial_motions,
)

# -- the hand-worked frameworks -------------------------------------------------------------------
TRIANGLE = np.array([[0.0, 0.0], [4.0, 0.0], [1.0, 3.0]])
SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
CYCLE4 = [(0, 1), (1, 2), (2, 3), (0, 3)]
# Regular hexagon: its six vertices lie on a circle, which is a conic.
HEXAGON = np.array([[np.cos(a), np.sin(a)] for a in np.arange(6) * np.pi / 3])
# The same hexagon moved off every conic (checked by _conic_det below).
HEXAGON_GENERIC = HEXAGON + np.array([[0.1, 0], [0, 0.2], [0, 0], [-0.1, 0.05], [0, 0], [0.03, 0]])
K33 = [(i, j) for i in (0, 2, 4) for j in (1, 3, 5)]  # parts {0, 2, 4} and {1, 3, 5}
# 2 x 3 grid, row-major:  3 - 4 - 5
#                         |   |   |
#                         0 - 1 - 2
GRID = np.array([[0, 0], [1, 0], [2, 0], [0, 1], [1, 1], [2, 1]], dtype=float)
GRID7 = [(0, 1), (1, 2), (3, 4), (4, 5), (0, 3), (1, 4), (2, 5)]
GRID9 = [*GRID7, (0, 4), (1, 5)]  # one diagonal in each square
OCTA = np.vstack([np.eye(3), -np.eye(3)])  # robot k and k + 3 are antipodal
OCTA_EDGES = [(i, j) for i in range(6) for j in range(i + 1, 6) if j != i + 3]
GENERIC3 = np.random.default_rng(7).standard_normal((6, 3))
TREE_PTS = np.array([[0.0, 0.0], [1.0, 0.2], [2.1, 0.0], [1.3, 1.1], [1.9, 2.0]])
TREE = [(0, 1), (1, 2), (1, 3), (3, 4)]


def _complete(n):
    return list(itertools.combinations(range(n), 2))


def _conic_det(p):
    """det of [x^2, xy, y^2, x, y, 1] over six points: 0 iff they lie on one conic."""
    x, y = p[:, 0], p[:, 1]
    return np.linalg.det(np.column_stack([x * x, x * y, y * y, x, y, np.ones(6)]))


# Each row: rank at the template, generic rank, S, rigid (template), minimally, redundantly, globally,
# degrees of freedom at the template. Derivations:
CASES = {
    # K3, 2-D: n = 3 = d + 1, S = 3; the three rows of a non-degenerate triangle are independent, so
    # rank 3: rigid, and m = 3 = S: minimally. Globally rigid: n <= d + 1 and complete. Removing an
    # edge leaves a path (rank 2): not redundantly rigid.
    "K3": (TRIANGLE, None, (3, 3, 3, True, True, False, True, 0)),
    # K4, 2-D: S = 2*4 - 3 = 5, m = 6, rank 5 (it contains the rigid K4 - e), one stress. Redundantly
    # rigid: K4 - e is two triangles on a common edge (Laman). 3-connected + redundantly rigid:
    # globally rigid; the one stress has stress-matrix rank n - d - 1 = 1.
    "K4": (SQUARE, None, (5, 5, 5, True, False, True, True, 0)),
    # K3,3 on the off-conic hexagon: m = 9 = 2n - 3 and Laman, so generically minimally rigid; off a
    # conic the framework is infinitesimally rigid (Bolker and Roth 1980), rank 9. Minimally rigid
    # means no stress, so the stress matrix is 0 (rank 0 < 3): not globally rigid.
    "K33 generic": (HEXAGON_GENERIC, K33, (9, 9, 9, True, True, False, False, 0)),
    # K3,3 on the regular hexagon (a circle): on a conic K3,3 has a non-zero stress (Bolker and
    # Roth), so with m = 9 the rank drops to 8: one infinitesimal flex at the template although the
    # graph is generically rigid. (Infinitesimally flexible, not claimed to be finitely flexible.)
    "K33 conic": (HEXAGON, K33, (8, 9, 9, False, True, False, False, 1)),
    # Grid, 7 edges: horizontal rows (0-1, 1-2, 3-4, 4-5) only touch x, rank 4 (two paths); vertical
    # rows (0-3, 1-4, 2-5) only touch y, rank 3: rank 7 < S = 9, two flexes (each square shears).
    "grid 7": (GRID, GRID7, (7, 7, 9, False, False, False, False, 2)),
    # Grid, 9 edges: Henneberg type-1 build: triangle 0-1-4, then 3 on (0, 4), 5 on (1, 4), 2 on
    # (1, 5), never collinear with its two anchors, so rank 9 = S = m: minimally rigid, no stress, not
    # globally rigid ({1, 4} separates {0, 3} from {2, 5}: reflect one side across line 1-4).
    "grid 9": (GRID, GRID9, (9, 9, 9, True, True, False, False, 0)),
    # Grid 9 + edge 1-3: the left square becomes K4 (the only stress lives there, stress-matrix rank
    # 1 < 3). Vertex 2 still has degree 2, so removing 1-2 frees it: not redundantly rigid, and {1, 4}
    # still separates: not globally rigid.
    "grid 9 + (1,3)": (GRID, [*GRID9, (1, 3)], (9, 9, 9, True, False, False, False, 0)),
    # Grid 9 + edge 2-3 (10 edges): removing any edge leaves a rigid graph. The map i -> 5 - i is an
    # automorphism; by orbits: without 1-4 it is the triangular prism (triangles 0-3-4 and 1-2-5, matching
    # 0-1, 2-3, 4-5), rigid; without 2-3 it is "grid 9"; without 0-1, 1-2, 0-3 or 0-4 a degree-2
    # vertex can be peeled (reverse type-1) twice down to a rigid K4 - e. So redundantly rigid; it
    # contains the prism, which is 3-connected. Jackson-Jordan: globally rigid (stress rank 3).
    "grid 9 + (2,3)": (GRID, [*GRID9, (2, 3)], (9, 9, 9, True, False, True, True, 0)),
    # 4-cycle on the unit square: rows 0-1, 2-3 touch x, rows 1-2, 0-3 touch y, each pair on disjoint
    # robots: rank 4 < S = 5, one flex (the square shears into a rhombus).
    "4-cycle": (SQUARE, CYCLE4, (4, 4, 5, False, False, False, False, 1)),
    # Octahedron, 3-D: n = 6, m = 12 = 3n - 6 = S. A convex polyhedron with triangular faces is
    # infinitesimally rigid (Cauchy, Dehn), so rank 12 at the regular template and m = S: minimally
    # rigid. Then rank = m, the left null space of R is {0}: the only equilibrium stress is 0 and its
    # stress matrix has rank 0 < n - d - 1 = 2, so NOT globally rigid (also: globally rigid graphs
    # with n >= d + 2 are redundantly rigid, Hendrickson 1992, which a minimally rigid graph is not).
    "octahedron": (OCTA, OCTA_EDGES, (12, 12, 12, True, True, False, False, 0)),
    # K5, 3-D: S = 15 - 6 = 9, m = 10: one stress, stress-matrix rank n - d - 1 = 1, globally rigid.
    "K5 3-D": (GENERIC3[:5], None, (9, 9, 9, True, False, True, True, 0)),
    # K6, 3-D: S = 18 - 6 = 12, m = 15: three stresses; a generic combination has rank 6 - 3 - 1 = 2.
    "K6 3-D": (GENERIC3, None, (12, 12, 12, True, False, True, True, 0)),
    # A tree on 5 robots in 2-D: m = 4 independent rows (no cycles), S = 7, 3 flexes (each edge beyond
    # a first one can rotate about its parent).
    "tree": (TREE_PTS, TREE, (4, 4, 7, False, False, False, False, 3)),
    # K3 on three collinear points: the rows are (+-1, 0)-type, all in x, rank 2 < 3, one flex (the
    # middle robot moves perpendicular) but generic triangles are rigid: a special position.
    "K3 collinear": (np.array([[0.0, 0], [1, 0], [3, 0]]), None, (2, 3, 3, False, True, False, True, 1)),
    # Same in 3-D: rank 2, S = 3; the middle robot can move in 2 perpendicular directions, and the
    # rotation about the line moves nothing, so 9 - 2 - 5 rigid motions = 2 flexes (not S - rank = 1).
    "K3 collinear 3-D": (
        np.array([[0.0, 0, 0], [1, 0, 0], [3, 0, 0]]),
        None,
        (2, 3, 3, False, True, False, True, 2),
    ),
    # K2: one edge, n = 2 <= d + 1, S = 1: rigid, minimally, globally; not redundantly.
    "K2": (np.array([[0.0, 0], [3, 4]]), None, (1, 1, 1, True, True, False, True, 0)),
}


@pytest.mark.parametrize("name", list(CASES))
def test_hand_worked_graphs(name):
    points, edges, want = CASES[name]
    r = analyze_rigidity(points, edges)
    got = (
        r.rank,
        r.generic_rank,
        r.expected_rank,
        r.infinitesimally_rigid,
        r.minimally_rigid,
        r.redundantly_rigid,
        r.globally_rigid,
        r.degrees_of_freedom,
    )
    assert got == want
    assert r.generically_rigid == (r.generic_rank == r.expected_rank)
    assert (r.degrees_of_freedom == 0) == r.infinitesimally_rigid
    assert (r.flip_warning is not None) == (r.generically_rigid and not r.globally_rigid)


def test_stress_counts_and_ranks():
    # Stress-space dimension m - rank and the stress-matrix rank of a random stress.
    assert (analyze_rigidity(SQUARE).n_stresses, analyze_rigidity(SQUARE).stress_rank) == (1, 1)
    r = analyze_rigidity(GENERIC3)
    assert (r.n_stresses, r.stress_rank, r.needed_stress_rank) == (3, 2, 2)
    r = analyze_rigidity(GRID, [*GRID9, (1, 3)])
    assert (r.n_stresses, r.stress_rank, r.needed_stress_rank) == (1, 1, 3)
    r = analyze_rigidity(GRID, [*GRID9, (2, 3)])
    assert (r.n_stresses, r.stress_rank) == (1, 3)
    assert analyze_rigidity(OCTA, OCTA_EDGES).n_stresses == 0


def test_k33_conic_condition():
    # The regular hexagon lies on a circle; the perturbed one on no conic.
    assert abs(_conic_det(HEXAGON)) < 1e-12
    assert abs(_conic_det(HEXAGON_GENERIC)) > 1e-3
    # The template flex: a null vector of R outside the rigid motions, changing no edge length at
    # first order.
    r = rigidity_matrix(HEXAGON, K33)
    _, s, vt = np.linalg.svd(r)
    kernel = vt[np.sum(s > 1e-8 * s[0]) :]
    assert kernel.shape[0] == 4  # 3 rigid motions + 1 flex
    t = trivial_motions(HEXAGON)
    assert np.linalg.matrix_rank(np.vstack([t, kernel]), tol=1e-8) == 4


def test_rigidity_matrix_by_hand():
    # Edge (0, 1) from (0, 0) to (3, 4): p0 - p1 = (-3, -4) in block 0, (3, 4) in block 1.
    r = rigidity_matrix([[0.0, 0.0], [3.0, 4.0], [0.0, 1.0]], [(0, 1), (2, 0)])
    np.testing.assert_array_equal(r, [[-3, -4, 3, 4, 0, 0], [0, -1, 0, 0, 0, 1]])
    assert rigidity_matrix(GRID, []).shape == (0, 12)


@pytest.mark.parametrize("dim", [1, 2, 3, 4])
def test_rigid_motions_are_in_the_kernel(dim):
    rng = np.random.default_rng(dim)
    p = rng.standard_normal((7, dim))
    r = rigidity_matrix(p, _complete(7))
    t = trivial_motions(p)
    assert t.shape == (dim * (dim + 1) // 2, 7 * dim)
    np.testing.assert_allclose(r @ t.T, 0.0, atol=1e-12)
    assert np.linalg.matrix_rank(t) == dim * (dim + 1) // 2
    if dim == 3:  # an explicit rotation w x p_i about an arbitrary axis, plus a translation
        w, c = rng.standard_normal(3), rng.standard_normal(3)
        v = np.cross(w, p) + c
        np.testing.assert_allclose(r @ v.ravel(), 0.0, atol=1e-12)


def _length_jacobian_fd(p, edges, h=1e-6):
    """Central differences of the edge lengths |p_i - p_j|, shape (m, n d)."""
    flat = p.ravel()

    def lengths(x):
        q = x.reshape(p.shape)
        return np.array([np.linalg.norm(q[i] - q[j]) for i, j in edges])

    cols = []
    for k in range(flat.size):
        e = np.zeros_like(flat)
        e[k] = h
        cols.append((lengths(flat + e) - lengths(flat - e)) / (2 * h))
    return np.column_stack(cols)


@pytest.mark.parametrize("name", ["K4", "K33 conic", "grid 7", "grid 9", "octahedron", "tree"])
def test_rank_matches_finite_differences_of_edge_lengths(name):
    points, edges, want = CASES[name]
    edges = _complete(len(points)) if edges is None else edges
    fd = _length_jacobian_fd(points, edges)
    r = rigidity_matrix(points, edges)
    lengths = np.linalg.norm(points[[i for i, _ in edges]] - points[[j for _, j in edges]], axis=1)
    # d|p_i - p_j| / dp = R_e / |p_i - p_j|
    np.testing.assert_allclose(fd, r / lengths[:, None], atol=1e-8)
    s = np.linalg.svd(fd, compute_uv=False)
    assert np.sum(s > rig.RANK_RTOL * s[0]) == want[0]


@pytest.mark.parametrize("name", list(CASES))
def test_redundancy_agrees_with_removing_each_edge(name):
    points, edges, _ = CASES[name]
    edges = _complete(len(points)) if edges is None else edges
    r = analyze_rigidity(points, edges)
    still_rigid = [
        analyze_rigidity(points, [e for e in edges if e != drop]).generically_rigid for drop in edges
    ]
    assert r.redundantly_rigid == (r.generically_rigid and all(still_rigid))
    if r.generically_rigid:
        assert set(r.critical_edges) == {
            tuple(sorted(e)) for e, ok in zip(edges, still_rigid, strict=True) if not ok
        }


def test_scaling_and_seed_do_not_change_the_answer():
    a = analyze_rigidity(GRID, GRID9)
    b = analyze_rigidity(1000.0 * GRID, GRID9, rng=np.random.default_rng(99))
    assert (a.rank, a.globally_rigid, a.minimally_rigid) == (b.rank, b.globally_rigid, b.minimally_rigid)
    assert b.relative_margin == pytest.approx(a.relative_margin)
    assert b.margin == pytest.approx(1000.0 * a.margin)
    assert analyze_rigidity(GRID, GRID9) == a  # seeded by default: reproducible
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.rank = 0


def test_expected_rank_counts():
    assert [expected_rank(n, 2) for n in (1, 2, 3, 4, 6)] == [0, 1, 3, 5, 9]
    assert [expected_rank(n, 3) for n in (2, 3, 4, 5, 6)] == [1, 3, 6, 9, 12]


def test_stress_matrix_of_k4():
    # An equilibrium stress of the unit square's K4: +1 on the sides, -1 on the diagonals; check
    # Omega p = 0 and rows summing to 0.
    edges = _complete(4)  # (0,1) (0,2) (0,3) (1,2) (1,3) (2,3); diagonals are (0,2) and (1,3)
    w = np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0])
    np.testing.assert_allclose(rigidity_matrix(SQUARE, edges).T @ w, 0.0, atol=1e-15)
    om = stress_matrix(w, edges, 4)
    np.testing.assert_allclose(om @ SQUARE, 0.0, atol=1e-15)
    np.testing.assert_allclose(om.sum(axis=1), 0.0)
    assert np.linalg.matrix_rank(om) == 1


# -- flips and separating pairs -------------------------------------------------------------------
def test_flip_warning_names_the_separator():
    r = analyze_rigidity(GRID, GRID9)
    assert (1, 4) in r.separating_pairs
    assert "possible flip" in r.flip_warning and "robots 0 and 4" in r.flip_warning
    r = analyze_rigidity(HEXAGON_GENERIC, K33)  # 3-connected: no separator, but no stress either
    assert r.separating_pairs == () and "without edge" in r.flip_warning
    assert analyze_rigidity(SQUARE).flip_warning is None
    assert analyze_rigidity(SQUARE, CYCLE4).flip_warning is None  # flexible: no flip talk


def _disconnects(n, edges, drop):
    keep = [v for v in range(n) if v not in drop]
    seen, todo = {keep[0]}, [keep[0]]
    while todo:
        u = todo.pop()
        for a, b in edges:
            for x, y in ((a, b), (b, a)):
                if x == u and y not in drop and y not in seen:
                    seen.add(y)
                    todo.append(y)
    return len(seen) < len(keep)


@pytest.mark.parametrize("seed", range(8))
def test_separating_pairs_match_brute_force(seed):
    n = 7
    edges = henneberg_graph(n, 2, rng=seed)  # rigid, hence 2-connected
    brute = [pair for pair in itertools.combinations(range(n), 2) if _disconnects(n, edges, pair)]
    assert separating_pairs(n, edges) == brute


# -- generators -----------------------------------------------------------------------------------
@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("seed", range(6))
def test_henneberg_graphs_are_minimally_rigid(dim, seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 16))
    edges = henneberg_graph(n, dim, rng=rng, split_probability=float(rng.uniform()))
    assert len(edges) == expected_rank(n, dim)
    assert edges == sorted(set(edges)) and all(i < j for i, j in edges)
    pts = np.random.default_rng(100 + seed).standard_normal((n, dim))
    r = analyze_rigidity(pts, edges)
    assert r.infinitesimally_rigid and r.minimally_rigid


@pytest.mark.parametrize("p", [0.0, 1.0])
def test_henneberg_extremes(p):
    edges = henneberg_graph(12, 2, rng=3, split_probability=p)
    assert analyze_rigidity(np.random.default_rng(0).standard_normal((12, 2)), edges).minimally_rigid
    assert henneberg_graph(12, 2, rng=3, split_probability=p) == edges  # seeded


@pytest.mark.parametrize(
    ("seed", "n", "k", "dim"), [(0, 10, 1, 2), (1, 20, 3, 2), (2, 15, 4, 3), (3, 6, 5, 2)]
)
def test_knn_graph_properties(seed, n, k, dim):
    pts = np.random.default_rng(seed).uniform(0, 10, size=(n, dim))
    edges = knn_graph(pts, k)
    assert edges == sorted(set(edges))
    assert all(i < j for i, j in edges)  # no self loops, one orientation
    adj = np.zeros((n, n), dtype=bool)
    for i, j in edges:
        adj[i, j] = adj[j, i] = True
    assert (adj == adj.T).all() and not adj.diagonal().any()
    assert (adj.sum(axis=1) >= k).all()
    # each robot's k nearest are among its neighbours
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.diag(np.full(n, np.inf))
    for i in range(n):
        assert adj[i, np.argsort(d[i])[:k]].all()
    Formation.from_points(pts, edges=edges)  # usable as a formation's graph


def test_knn_graph_by_hand():
    # Four robots on a line at 0, 1, 3, 7; k = 1: nearest of 0 is 1, of 1 is 0, of 3 is 1 (distance
    # 2 < 4), of 7 is 3. Symmetrized: (0, 1), (1, 2), (2, 3).
    assert knn_graph([[0.0], [1.0], [3.0], [7.0]], 1) == [(0, 1), (1, 2), (2, 3)]


def test_knn_formation_analysis():
    pts = np.random.default_rng(1).uniform(0, 10, size=(12, 2))
    f = Formation.from_points(pts, edges=knn_graph(pts, 3))
    r = analyze_rigidity(f)
    assert isinstance(r, RigidityReport) and r.n_edges == len(f.edges) and r.n_robots == 12


# -- inputs ---------------------------------------------------------------------------------------
def test_formation_input_uses_template_and_edges():
    f = Formation.from_points(GRID, edges=GRID9, name="grid9")
    r = analyze_rigidity(f)
    assert (r.name, r.n_edges, r.minimally_rigid, r.globally_rigid) == ("grid9", 9, True, False)
    r = analyze_rigidity(get_formation("octahedron"))  # complete graph K6 in 3-D
    assert r.globally_rigid and r.n_edges == 15
    # Duplicated and reversed pairs count once, as in a Formation.
    assert analyze_rigidity(GRID, [*GRID9, (4, 0), (0, 4)]).n_edges == 9


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: analyze_rigidity(GRID, [(0, 6)]), r"edge \[0, 6\] must join two different robots .* 0\.\.5"),
        (lambda: analyze_rigidity(GRID, [(2, 2)]), r"edge \[2, 2\]"),
        (lambda: analyze_rigidity(GRID, [(0, 1, 2)]), r"shape \(n_edges, 2\)"),
        (lambda: analyze_rigidity(GRID, [(0, 1.5)]), "whole robot indices"),
        (lambda: analyze_rigidity([[0, 0], [np.nan, 1]]), "robot 1 is not finite"),
        (lambda: analyze_rigidity([0, 1, 2]), r"shape \(n_robots, dim\)"),
        (lambda: analyze_rigidity(get_formation("cube"), GRID9), "edges come from the formation"),
        (lambda: analyze_rigidity(GRID, rtol=2.0), "rtol must be a number in"),
        (lambda: knn_graph(GRID, 6), r"k must be an int in 1\.\.5"),
        (lambda: knn_graph(GRID, 0), r"k must be an int in 1\.\.5"),
        (lambda: henneberg_graph(1), "n must be an int >= 2"),
        (lambda: henneberg_graph(5, split_probability=1.5), r"in \[0, 1\]"),
        (lambda: stress_matrix([1.0], GRID9, 6), r"one weight per edge, shape \(9,\)"),
    ],
)
def test_bad_input_messages(call, match):
    with pytest.raises(InputError, match=match):
        call()


def test_too_large_matrix_is_refused(monkeypatch):
    monkeypatch.setattr(rig, "MAX_MATRIX_ENTRIES", 100)
    with pytest.raises(InputError, match=r"has 108 entries, more than the 100 .* knn_graph"):
        analyze_rigidity(GRID, GRID9)


def test_module_imports_numpy_only():
    tree = ast.parse(Path(rig.__file__).read_text(encoding="utf-8"))
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            imported.add(node.module.split(".")[0])
        elif isinstance(node, ast.ImportFrom):
            assert node.module in ("exceptions", "formation")
    assert imported <= {"__future__", "bisect", "dataclasses", "collections", "numpy"}


# -- summary and CLI ------------------------------------------------------------------------------
def test_summary_lines():
    text = analyze_rigidity(HEXAGON, K33).summary()
    assert "infinitesimal flex" in text and "K3,3 on a conic" in text and "warning: possible flip" in text
    text = analyze_rigidity(GRID, GRID7).summary()
    assert "2 internal degree(s) of freedom" in text and "flexible at every position" in text
    text = analyze_rigidity(SQUARE).summary()
    assert "rigid at the template: yes" in text and "globally rigid: yes" in text and "warning" not in text


def test_cli_check_builtin(capsys):
    assert main(["formations", "--check", "paper-triangle"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("formation 'paper-triangle': 6 robots in 2-D, 15 edges")
    assert "globally rigid: yes" in out


def test_cli_check_file(tmp_path, capsys):
    f = tmp_path / "grid9.yaml"
    f.write_text(f"points: {GRID.tolist()}\nedges: {[list(e) for e in GRID9]}\n", encoding="utf-8")
    assert main(["formations", "--check", str(f)]) == 0
    out = capsys.readouterr().out
    assert "formation 'grid9'" in out and "minimally rigid: yes" in out and "possible flip" in out


def test_cli_check_unknown_and_listing(capsys):
    assert main(["formations", "--check", "hexagon"]) == 2
    assert "unknown formation 'hexagon'" in capsys.readouterr().err
    assert main(["formations"]) == 0
    assert "paper-triangle" in capsys.readouterr().out
