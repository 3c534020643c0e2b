"""Large formations: template distance storage everywhere, memory checks, thinned figures, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import newtonform as nf
from newtonform import metrics
from newtonform.cli import main
from newtonform.cli.simulate import RECORD_BUDGET, default_record_every
from newtonform.exceptions import FormationError, InputError
from newtonform.formation import TemplateDistances, resolve_storage
from newtonform.laws import LAWS, Consensus, GradientDistance, GradientSquared
from newtonform.laws._graph_sums import consensus_offset, max_degree, max_neighbour_distance, row_blocks


def _sparse_points(n=30, seed=0):
    pts = np.random.default_rng(seed).uniform(0.0, 5.0, (n, 2))
    edges = [(i, (i + 1) % n) for i in range(n)] + [(i, (i + 7) % n) for i in range(0, n, 3)]
    return pts, edges


# -- the laws' setup without (n, n) float arrays --------------------------------------------------


@pytest.mark.parametrize("storage", ["matrix", "template"])
def test_graph_sums_match_dense_references(storage, monkeypatch):
    import newtonform.laws._graph_sums as gs

    monkeypatch.setattr(gs, "ROW_BLOCK_BYTES", 8 * 30 * 4)  # blocks of a few rows
    pts, edges = _sparse_points()
    f = nf.Formation.from_points(pts, edges=edges, distance_storage=storage)
    adj = f.adjacency
    dense = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(-1))
    assert max_degree(f) == int(adj.sum(axis=1).max())
    assert max_neighbour_distance(f) == pytest.approx(dense[adj].max(), rel=1e-15)
    lap = np.diag(adj.sum(axis=1)) - adj.astype(float)
    np.testing.assert_allclose(consensus_offset(f), lap @ pts, rtol=0, atol=1e-12)
    complete = nf.Formation.from_points(pts, distance_storage=storage)
    assert max_degree(complete) == 29
    assert max_neighbour_distance(complete) == pytest.approx(dense.max(), rel=1e-15)


def test_row_blocks_cover_every_row_once():
    blocks = list(row_blocks(10_000, 10_000))
    assert blocks[0][0] == 0 and blocks[-1][1] == 10_000
    assert all(a[1] == b[0] for a, b in zip(blocks, blocks[1:], strict=False))


@pytest.mark.parametrize("cls", [GradientSquared, GradientDistance, Consensus])
def test_baseline_gains_and_offsets_do_not_depend_on_storage(cls):
    pts, edges = _sparse_points(seed=3)
    a = cls(nf.Formation.from_points(pts, edges=edges))
    b = cls(nf.Formation.from_points(pts, edges=edges, distance_storage="template"))
    assert a.gain == b.gain
    if cls is Consensus:
        assert np.array_equal(a.offset, b.offset)


def test_law_numpy_step_bytes_scales_with_the_pairs():
    f = nf.get_formation("polygon-10")
    small = LAWS["newton-pairwise"](f).numpy_step_bytes(1)
    assert small == 8.0 * 100 * (4 * 2 + 8)
    assert LAWS["newton-pairwise"](f).numpy_step_bytes(3) == 3 * small
    single = LAWS["newton-single"](f).numpy_step_bytes(1)
    assert single == small + 25.0 * 9**3


def test_newton_single_at_large_n_is_refused_up_front():
    f = nf.get_formation("polygon-3000", distance_storage="template")
    x0 = nf.random_initial_positions(f, rng=0)
    with pytest.raises(InputError, match=r"newton-single with 3000 robots runs in NumPy .* needs about"):
        nf.simulate(f, x0, n_steps=1, method="newton-single")


# -- choosing the storage ---------------------------------------------------------------------------


def test_storage_choices_resolve():
    assert resolve_storage("auto") == "template"
    assert resolve_storage("auto", from_points=False) == "matrix"
    assert resolve_storage("matrix") == "matrix"
    with pytest.raises(FormationError, match="needs a formation given by points"):
        resolve_storage("template", from_points=False)
    with pytest.raises(FormationError, match="distance_storage must be one of 'auto', 'matrix'"):
        resolve_storage("dense")


@pytest.mark.parametrize("name", ["polygon-7", "grid-2x3", "line-4", "helix-5", "paper-triangle"])
def test_get_formation_storage(name):
    m = nf.get_formation(name)
    t = nf.get_formation(name, distance_storage="auto")
    assert (m.distance_storage, t.distance_storage) == ("matrix", "template")
    assert isinstance(t.distances, TemplateDistances) and t.name == m.name
    np.testing.assert_allclose(np.asarray(t.distances), m.distances, rtol=0, atol=1e-12)


def test_formation_file_storage(tmp_path):
    pts = tmp_path / "pts.yaml"
    pts.write_text("points: [[0, 0], [3, 0], [0, 4]]\n")
    dist = tmp_path / "dist.yaml"
    dist.write_text("distances: [[0, 3, 4], [3, 0, 5], [4, 5, 0]]\n")
    assert nf.Formation.from_file(pts, distance_storage="auto").distance_storage == "template"
    assert nf.Formation.from_file(dist, distance_storage="auto").distance_storage == "matrix"
    with pytest.raises(FormationError, match="key 'distances': template distance storage needs"):
        nf.Formation.from_file(dist, distance_storage="template")


def test_cli_refuses_template_storage_of_a_distance_file(tmp_path, capsys):
    dist = tmp_path / "dist.yaml"
    dist.write_text("distances: [[0, 3, 4], [3, 0, 5], [4, 5, 0]]\n")
    out = tmp_path / "out"
    rc = main(
        ["simulate", "--formation", str(dist), "--distance-storage", "template", "--output-dir", str(out)]
    )
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "template distance storage" in err
    assert not out.exists()


def test_default_record_every():
    assert default_record_every(1400, 6) == 1
    assert default_record_every(RECORD_BUDGET, 1) == 1
    assert default_record_every(RECORD_BUDGET + 1, 1) == 2
    k = default_record_every(1400, 20_000)
    assert (1400 // k) * 20_000 <= RECORD_BUDGET < (1400 // (k - 1)) * 20_000


# -- results of a template-storage run --------------------------------------------------------------


def test_mean_edge_error_in_blocks_matches_the_dense_mean(monkeypatch):
    pts, edges = _sparse_points(seed=5)
    f = nf.Formation.from_points(pts, edges=edges, distance_storage="template")
    x = np.random.default_rng(1).uniform(0.0, 5.0, (3, 30, 2))
    mask = np.triu(f.adjacency)
    dense = np.sqrt(((x[:, :, None] - x[:, None]) ** 2).sum(-1))
    ref = np.abs(dense - np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(-1)))[:, mask].mean(axis=1)
    np.testing.assert_allclose(metrics.mean_edge_error(x, f), ref, rtol=1e-13)
    monkeypatch.setattr(metrics, "_DENSE_PAIRS", 100)  # blocks of a few rows
    np.testing.assert_allclose(metrics.mean_edge_error(x, f), ref, rtol=1e-13)
    np.testing.assert_allclose(metrics.mean_edge_error(x[0], f), ref[0], rtol=1e-13)


def test_template_run_saves_without_the_matrix(tmp_path):
    f = nf.get_formation("polygon-40", distance_storage="template")
    traj = nf.simulate(f, nf.random_initial_positions(f, rng=0), n_steps=5, method="consensus")
    path = traj.save(tmp_path / "run.npz")
    with np.load(path) as z:
        assert z["distances"].size == 0
    back = nf.Trajectory.load(path)
    assert back.formation.distance_storage == "template"
    assert np.array_equal(back.formation.template, f.template)
    assert back.final_mean_error == traj.final_mean_error


# -- thinned figures --------------------------------------------------------------------------------


def test_drawn_indices():
    from newtonform.plotting.trajectory import drawn_pairs, drawn_records, drawn_robots

    assert np.array_equal(drawn_robots(50), np.arange(50))
    r = drawn_robots(20_000)
    assert len(r) == 200 and r[0] == 0 and r[-1] == 19_999 and np.all(np.diff(r) > 0)
    # records are thinned by the points of all curves together (MAX_DRAWN_POINTS = 100,000)
    assert np.array_equal(drawn_records(1401, 6), np.arange(1401))  # six robots: every record
    r = drawn_records(1401, 200)  # 200 curves x 1401 records: 500 records each
    assert len(r) == 500 and r[0] == 0 and r[-1] == 1400 and np.all(np.diff(r) > 0)
    assert len(drawn_records(50_001, 6)) == 100_000 // 6
    small = nf.get_formation("polygon-6")
    i, j = drawn_pairs(small)
    assert list(zip(i.tolist(), j.tolist(), strict=True)) == small.edges
    big = nf.get_formation("polygon-1000", distance_storage="template")
    i, j = drawn_pairs(big)
    assert len(i) == 300 and np.all(i < j) and set(i) | set(j) <= set(drawn_robots(1000).tolist())


def test_thinned_figures_say_so():
    from newtonform.plotting.trajectory import new_axes, plot_distances, plot_final, plot_paths

    f = nf.get_formation("polygon-250", distance_storage="template")
    traj = nf.simulate(f, nf.random_initial_positions(f, rng=0), n_steps=600, method="gradient-distance")
    ax = new_axes()
    plot_paths(traj, ax=ax)
    assert "200 of 250 robots" in ax.get_title() and "500 of 601 recorded steps" in ax.get_title()
    assert len(ax.get_lines()) == 200
    ax = new_axes()
    plot_final(traj, ax=ax)
    assert "edges not drawn above 200 robots" in ax.get_title()
    ax = new_axes()
    plot_distances(traj, ax=ax)
    assert "300 of many pairs" in ax.get_title()
    assert len([ln for ln in ax.get_lines() if ln.get_linestyle() == "-"]) == 300


@pytest.mark.slow
def test_cli_large_n_run_fits_a_memory_limit(tmp_path):
    """3000 robots through the CLI with figures: the default template storage, figures thinned."""
    # the same run here first, figures included: numba compiles (or loads) every kernel the run
    # uses in this process, and the limit is on the run in the child, not on the compiler
    args = ["simulate", "--method", "gradient-distance", "--steps", "3"]
    big = [*args, "--formation", "polygon-3000"]
    assert main([*big, "--output-dir", str(tmp_path / "warm")]) == 0
    out = tmp_path / "out"
    child = (
        "import json, resource, sys\n"
        "from newtonform.cli import main\n"
        "rc = main(sys.argv[1:])\n"
        "print(json.dumps([rc, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss]))\n"
    )

    def peak_kb(argv):
        proc = subprocess.run([sys.executable, "-c", child, *argv], capture_output=True, text=True)
        rc, maxrss_kb = json.loads(proc.stdout.strip().splitlines()[-1])
        assert rc == 0, proc.stderr
        return maxrss_kb

    # the same command at 40 robots (the same engine) holds the interpreter, the libraries and
    # whatever the compiler needs; the 3000-robot run may add less than one (3000, 3000) float
    # array (72 MB): measured 12 MB with template storage, 100 MB with the matrix
    small = peak_kb([*args, "--formation", "polygon-40", "--output-dir", str(tmp_path / "small")])
    extra_kb = peak_kb([*big, "--output-dir", str(out)]) - small
    assert extra_kb < 60_000, (small, extra_kb)
    for name in ("paths.png", "final.png", "distances.png", "distances_zoom.png", "trajectory.csv"):
        assert (out / name).stat().st_size > 0
    traj = nf.Trajectory.load(out / "trajectory.npz")
    assert traj.formation.distance_storage == "template" and traj.n_robots == 3000
    from newtonform.plotting.trajectory import new_axes, plot_paths

    ax = new_axes()
    plot_paths(traj, ax=ax)
    assert "200 of 3000 robots" in ax.get_title()


def test_animation_frames_of_a_large_run_are_thinned():
    from newtonform.animation.frames import FormationFrames

    f = nf.get_formation("polygon-250", distance_storage="template")
    traj = nf.simulate(f, nf.random_initial_positions(f, rng=0), n_steps=4, method="consensus")
    frames = FormationFrames(traj)
    assert len(frames.ii) == 0 and len(frames.trails) == 200
    assert "no edges above 200 robots; trails of 200 of 250 robots" in frames.ax.get_title()
    frames.update(2)
    small = FormationFrames(nf.simulate("polygon-5", traj.positions[0, :5], n_steps=2))
    assert len(small.ii) == 10 and len(small.trails) == 5 and "no edges" not in small.ax.get_title()


def test_compiled_pair_sums_match_numpy():
    from newtonform._points import neighbour_sums, pair_error_sums

    rng = np.random.default_rng(2)
    pts, edges = _sparse_points(seed=2)
    adj = nf.Formation.from_points(pts, edges=edges).adjacency
    vals = rng.normal(size=(30, 3))
    ref = np.stack([vals[adj[i]].sum(axis=0) for i in range(30)])
    np.testing.assert_allclose(neighbour_sums(adj, vals), ref, rtol=1e-14, atol=1e-14)
    x = rng.uniform(0.0, 5.0, (2, 30, 2))
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(-1))
    err = np.abs(np.sqrt(((x[:, :, None] - x[:, None]) ** 2).sum(-1)) - d)[:, np.triu(adj)].sum(axis=1)
    np.testing.assert_allclose(pair_error_sums(x, pts, None, adj), err, rtol=1e-13)
    np.testing.assert_allclose(pair_error_sums(x, pts, d, adj), err, rtol=1e-13)
