"""Formation specs: construction, validation and the built-in shapes."""

import numpy as np
import pytest

import newtonform as nf
from newtonform import Formation, FormationError
from newtonform.shapes import list_formations

SQ3 = np.sqrt(3.0)


def test_paper_triangle_matches_notes_section_4():
    f = nf.get_formation("paper-triangle")
    want = [[0, 0], [6, 0], [3, 3 * SQ3], [3, 0], [4.5, 1.5 * SQ3], [1.5, 1.5 * SQ3]]
    np.testing.assert_allclose(f.template, want, atol=1e-15)
    np.testing.assert_allclose(f.distinct_distances(), [3, 3 * SQ3, 6])
    assert f.is_complete and f.n_robots == 6 and f.dim == 2


def test_paper_parallelogram_matches_notes_section_4():
    f = nf.get_formation("paper-parallelogram")
    np.testing.assert_array_equal(f.template, [[0, 0], [3, 0], [6, 0], [0, 3], [3, 3], [6, 3]])
    np.testing.assert_allclose(f.distinct_distances(), np.sort([3, 6, 3 * np.sqrt(2), 3 * np.sqrt(5)]))


def test_arrays_are_read_only():
    f = nf.get_formation("paper-triangle")
    with pytest.raises(ValueError):
        f.distances[0, 1] = 1.0
    with pytest.raises(ValueError):
        f.template[0, 0] = 1.0


@pytest.mark.parametrize("entry", list_formations(), ids=lambda e: e.pattern)
def test_every_builtin_builds(entry):
    name = entry.pattern.replace("RxC", "2x3").replace("-N", "-5")
    f = nf.get_formation(name)
    assert f.name == name
    assert f.n_robots >= 2
    # distances are those of the template
    diff = f.template[:, None] - f.template[None]
    np.testing.assert_allclose(f.distances, np.linalg.norm(diff, axis=-1), atol=1e-12)


def test_parametric_shapes():
    f = nf.get_formation("polygon-5")
    d = f.distances
    np.testing.assert_allclose([d[k, (k + 1) % 5] for k in range(5)], 1.0)
    assert nf.get_formation("grid-3x4").n_robots == 12
    assert nf.get_formation("line-4").distances[0, 3] == pytest.approx(3.0)
    assert nf.get_formation("tetrahedron").dim == 3
    np.testing.assert_allclose(nf.get_formation("tetrahedron").distinct_distances(), [1.0])
    np.testing.assert_allclose(nf.get_formation("cube").distinct_distances(), [1, np.sqrt(2), np.sqrt(3)])


def test_unknown_name_lists_builtins():
    with pytest.raises(FormationError, match="unknown formation 'hexagon'.*paper-triangle"):
        nf.get_formation("hexagon")
    with pytest.raises(FormationError, match="polygon size must be an int >= 3"):
        nf.get_formation("polygon-2")


def test_from_distances_recovers_a_realization():
    f0 = nf.get_formation("paper-parallelogram")
    f = Formation.from_distances(f0.distances, dim=2)
    np.testing.assert_allclose(f.distances, f0.distances, atol=1e-12)
    diff = f.template[:, None] - f.template[None]
    np.testing.assert_allclose(np.linalg.norm(diff, axis=-1), f0.distances, atol=1e-9)


def test_triangle_inequality_violation_names_the_robots():
    d = [[0, 1, 5], [1, 0, 1], [5, 1, 0]]
    with pytest.raises(FormationError, match=r"triangle inequality for robots 0, 1, 2: d\[0\]\[2\] = 5"):
        Formation.from_distances(d)


def test_not_realizable_in_2d_but_in_3d():
    d = nf.get_formation("tetrahedron").distances
    with pytest.raises(FormationError, match="not realizable in 2 dimensions"):
        Formation.from_distances(d, dim=2)
    assert Formation.from_distances(d, dim=3).dim == 3


@pytest.mark.parametrize(
    "d, match",
    [
        ([[0, 1], [1, 0], [1, 1]], "square"),
        ([[0, 1], [2, 0]], r"symmetric: d\[0\]\[1\] = 1.0 but d\[1\]\[0\] = 2.0"),
        ([[1, 1], [1, 0]], r"d\[0\]\[0\] must be 0"),
        ([[0, np.nan], [np.nan, 0]], "not finite"),
        ([[0, -1], [-1, 0]], "must be positive"),
        ([[0, 0], [0, 0]], "must be positive"),
        ([[0]], "at least 2 robots"),
        ([["a", 1], [1, 0]], "numbers"),
    ],
)
def test_bad_distance_matrices(d, match):
    with pytest.raises(FormationError, match=match):
        Formation.from_distances(d)


def test_bad_points():
    with pytest.raises(FormationError, match="coincide"):
        Formation.from_points([[0, 0], [1, 1], [0, 0]])
    with pytest.raises(FormationError, match="not finite"):
        Formation.from_points([[0, 0], [1, np.inf]])
    with pytest.raises(FormationError, match="shape"):
        Formation.from_points([1, 2, 3])


def test_edges():
    f = Formation.from_points([[0, 0], [1, 0], [2, 0]], edges=[[0, 1], [1, 2]])
    assert f.edges == [(0, 1), (1, 2)] and not f.is_complete
    with pytest.raises(FormationError, match="no edge"):
        Formation.from_points([[0, 0], [1, 0], [2, 0]], edges=[[0, 1]])
    with pytest.raises(FormationError, match="joins robot 0 to itself"):
        Formation.from_points([[0, 0], [1, 0]], edges=[[0, 0]])
    with pytest.raises(FormationError, match="must be in 0..1"):
        Formation.from_points([[0, 0], [1, 0]], edges=[[0, 5]])


@pytest.mark.parametrize("entry", list_formations(), ids=lambda e: e.pattern)
def test_every_builtin_runs_to_completion(entry):
    name = entry.pattern.replace("RxC", "2x2").replace("-N", "-4")
    f = nf.get_formation(name)
    traj = nf.simulate(f, f.template * 1.2 + 0.1, n_steps=30, step_rule="adaptive")
    assert np.all(np.isfinite(traj.positions))
    assert traj.max_error[-1] < traj.max_error[0]


def test_classical_mds_recovers_distances_and_rank():
    from newtonform.formation import classical_mds, pairwise_distances

    t = nf.get_formation("octahedron").template
    d = pairwise_distances(t)
    pts, w = classical_mds(d, 3)
    np.testing.assert_allclose(pairwise_distances(pts), d, atol=1e-12)
    assert w[3:].max() < 1e-12 * w[0]  # rank 3
    pts2, _ = classical_mds(d, 2)
    assert pts2.shape == (6, 2)
