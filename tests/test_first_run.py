"""What a new user meets on a first try: figures, messages and files of the command line."""

import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure

import newtonform as nf
from newtonform.cli import main
from newtonform.plotting.trajectory import RUN_FIGURES, plot_final, plot_paths

LINE_1D = "points: [[0], [1], [2]]\n"


@pytest.fixture(scope="module")
def traj_1d():
    f = nf.Formation.from_points([[0.0], [1.0], [2.0]], name="line-1d")
    return nf.simulate(f, np.array([[0.3], [0.9], [2.4]]), n_steps=20, method="consensus")


@pytest.mark.parametrize("kind", ["paths", "final", "distances", "zoom"])
def test_every_figure_draws_a_1d_run(traj_1d, kind):
    artists = traj_1d.plot(kind, ax=Figure().add_subplot())
    assert artists and all(isinstance(a, matplotlib.artist.Artist) for a in artists)


def test_1d_paths_plot_x1_against_step(traj_1d):
    ax = Figure().add_subplot()
    plot_paths(traj_1d, ax=ax)
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("step", "x1")


def test_simulate_1d_formation_file_writes_figures(tmp_path, capsys):
    (tmp_path / "line.yaml").write_text(LINE_1D)
    out = tmp_path / "run"
    argv = ["simulate", "--formation", str(tmp_path / "line.yaml"), "--method", "consensus"]
    assert main([*argv, "--steps", "20", "--output-dir", str(out)]) == 0, capsys.readouterr().err
    for name in RUN_FIGURES.values():
        assert (out / name).stat().st_size > 0


def test_3d_final_plot_says_it_is_a_projection():
    f = nf.get_formation("tetrahedron")
    t = nf.simulate(f, f.template + 0.2, n_steps=5)
    ax = Figure().add_subplot()
    plot_final(t, ax=ax)
    assert "x1-x2 projection" in ax.get_title()
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x1", "x2")


def test_paths_plot_legend_and_title_name_markers_rule_and_seed():
    f = nf.get_formation("paper-triangle")
    t = nf.simulate(
        f, nf.random_initial_positions(f, rng=3), n_steps=5, step_rule="adaptive", meta={"seed": 3}
    )
    ax = Figure().add_subplot()
    plot_paths(t, ax=ax)
    labels = [x.get_text() for x in ax.get_legend().get_texts()]
    assert "start" in labels and "end" in labels
    assert "adaptive step" in ax.get_title() and "seed 3" in ax.get_title()


def test_final_plot_of_unconverged_run_joins_robots_to_their_places():
    f = nf.get_formation("paper-triangle")
    t = nf.simulate(f, nf.random_initial_positions(f, rng=0), n_steps=3)
    assert t.status != "converged"
    ax = Figure().add_subplot()
    plot_final(t, ax=ax)
    assert "to its place" in [x.get_text() for x in ax.get_legend().get_texts()]
