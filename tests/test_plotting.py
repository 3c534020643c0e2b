"""Figures: each plotting function draws on the given axes and returns its artists."""

import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure

import newtonform as nf
from newtonform.plotting.navigation import plot_navigation
from newtonform.plotting.trajectory import plot_final

TRI = nf.get_formation("paper-triangle")


@pytest.fixture(scope="module")
def traj():
    return nf.simulate(TRI, nf.random_initial_positions(TRI, rng=0), n_steps=200)


@pytest.mark.parametrize("kind", ["paths", "final", "distances", "zoom"])
def test_trajectory_plot_kinds(traj, kind):
    ax = Figure().add_subplot()
    artists = traj.plot(kind, ax=ax)
    assert artists and all(isinstance(a, matplotlib.artist.Artist) for a in artists)
    assert artists[0].axes is ax or artists[0] in ax.get_children()


def test_plot_without_axes_makes_its_own_figure(traj):
    artists = traj.plot("paths")
    assert artists[0].axes is not None


def test_final_plot_overlays_fitted_template(traj):
    ax = Figure().add_subplot()
    plot_final(traj, ax=ax)
    # the circles of the fitted template sit on the robots when the run is exact
    exact = nf.simulate(TRI, TRI.template + 3.0, n_steps=2)
    ax2 = Figure().add_subplot()
    arts = plot_final(exact, ax=ax2)
    circles = [a for a in arts if isinstance(a, matplotlib.collections.PathCollection)][0]
    np.testing.assert_allclose(
        np.sort(circles.get_offsets(), axis=0), np.sort(exact.final_positions, axis=0), atol=1e-9
    )


def test_3d_paths():
    f = nf.get_formation("tetrahedron")
    t = nf.simulate(f, f.template + 0.2, n_steps=10)
    ax = Figure().add_subplot(projection="3d")
    assert t.plot("paths", ax=ax)


def test_unknown_plot_kind(traj):
    with pytest.raises(nf.InputError, match="plot kind"):
        traj.plot("pie")


def test_navigation_plot():
    res = nf.navigate([[1, 1], [2, 3], [3, 8]], [2.5, 2.0])
    assert plot_navigation(res, ax=Figure().add_subplot())
    res3 = nf.navigate([[0.0, 1.0, 2.0], [1.0, 3.0, -1.0]], [0.2, 1.3, 1.5])
    with pytest.raises(nf.InputError, match="2-D"):
        plot_navigation(res3)


def test_titles_name_the_vehicle_unless_it_is_the_papers():
    from newtonform.plotting.trajectory import _run_label

    f = nf.get_formation("paper-triangle")
    x0 = nf.random_initial_positions(f, rng=2)
    assert "unicycle" in _run_label(nf.simulate(f, x0, n_steps=5, vehicle="unicycle", seed=2))
    assert "single-integrator" not in _run_label(nf.simulate(f, x0, n_steps=5))


def test_a_six_robot_run_draws_every_recorded_step():
    # 6 robots x 1401 records and 15 pairs x 1401 records are far below MAX_DRAWN_POINTS
    run = nf.simulate(TRI, nf.random_initial_positions(TRI, rng=0), n_steps=1400)
    for kind in ("paths", "distances"):
        ax = Figure().add_subplot()
        run.plot(kind, ax=ax)
        assert "showing" not in ax.get_title()
        curves = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-" and len(ln.get_xdata()) > 2]
        assert curves and all(len(ln.get_xdata()) == len(run.steps) == 1401 for ln in curves)
