"""Animations: frame thinning, the three formats, the frame artists and the ``animate`` command."""

from __future__ import annotations

import re
import sys
from types import SimpleNamespace

import matplotlib
import numpy as np
import pytest
from PIL import Image

import newtonform as nf
from newtonform.animation import (
    DEFAULT_RADIUS_FRACTION,
    FormationFrames,
    MissingDependencyError,
    animation_figure,
    check_animation_path,
    draw_obstacles,
    frame_indices,
    load_run,
    offline_html,
    robot_radius,
    save_animation,
)
from newtonform.cli import main
from newtonform.exceptions import InputError
from newtonform.world import Box, Circle, Polygon, World


@pytest.fixture(scope="module")
def traj():
    f = nf.get_formation("paper-triangle")
    return nf.simulate(f, nf.random_initial_positions(f, rng=0), n_steps=60, step_size=0.05)


def _one_line_error(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("newtonform: error: ") and "Traceback" not in err
    return err


# -- thinning -----------------------------------------------------------------------
@pytest.mark.parametrize("n_records, budget", [(1, 200), (2, 2), (5, 200), (61, 20), (1401, 200), (3001, 7)])
def test_frame_indices_keep_first_and_last_and_fit_the_budget(n_records, budget):
    idx = frame_indices(n_records, budget)
    assert idx[0] == 0 and idx[-1] == n_records - 1
    assert len(idx) == min(n_records, budget)
    assert np.all(np.diff(idx) >= 1)  # strictly increasing: no record drawn twice


def test_frame_indices_without_budget_and_bad_budgets():
    assert np.array_equal(frame_indices(10, None), np.arange(10))
    with pytest.raises(InputError, match="max_frames"):
        frame_indices(10, 1)
    with pytest.raises(InputError, match="n_records"):
        frame_indices(0, 10)


# -- formats ------------------------------------------------------------------------
def test_gif_has_the_requested_number_of_frames(traj, tmp_path):
    path = save_animation(traj, tmp_path / "run.gif", max_frames=20, dpi=40, fps=10)
    with Image.open(path) as im:
        assert im.n_frames == 20
        # 6.4 inches wide at 40 dpi, as tall as the nearly square arena needs (3.2 to 7.2 inches)
        assert im.size[0] == 256 and 3.2 * 40 <= im.size[1] <= 7.2 * 40
        first = np.asarray(im.convert("RGB"))
        im.seek(19)
        last = np.asarray(im.convert("RGB"))
    assert np.any(first != last)
    assert not list(tmp_path.glob(".*partial*"))  # written through a temporary name


@pytest.mark.parametrize("dpi", [40, 33])  # 6.4 x 5.6 in at 33 dpi is 211 x 185 px: made even for H.264
def test_mp4_frame_count(traj, tmp_path, dpi):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    path = save_animation(traj, tmp_path / "run.mp4", max_frames=20, dpi=dpi, fps=10)
    n_frames, secs = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert n_frames == 20
    assert secs == pytest.approx(2.0, abs=0.11)


def test_mp4_without_the_extra_names_it(traj, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import raises ImportError
    with pytest.raises(MissingDependencyError, match=r"'video' extra.*newtonform\[video\]"):
        save_animation(traj, tmp_path / "run.mp4")
    assert isinstance(MissingDependencyError("x"), ImportError)
    assert not (tmp_path / "run.mp4").exists()


def test_html_player_is_self_contained(traj, tmp_path):
    path = save_animation(traj, tmp_path / "run.html", max_frames=12, dpi=40)
    text = path.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    assert "http://" not in text and "https://" not in text
    assert not re.search(r"<(script|link|img)\b[^>]*\b(src|href)\s*=\s*[\"']?(?!data:)[^\"'\s>]+", text)
    assert len(re.findall(r"data:image/png;base64,", text)) == 12
    assert 'title="Next frame"' in text and "anim-slider" in text
    assert "fa fa-" not in text  # icon font replaced by characters


def test_offline_html_refuses_an_unknown_external_resource():
    with pytest.raises(nf.NewtonformError, match="still loads"):
        offline_html('<script src="https://cdn.example.org/x.js"></script>')


def test_unknown_extension(traj, tmp_path):
    with pytest.raises(InputError, match=r"\.gif, \.mp4 or \.html.*'\.avi'"):
        save_animation(traj, tmp_path / "run.avi")
    with pytest.raises(InputError, match="no extension"):
        check_animation_path(tmp_path / "run")


# -- frame artists ------------------------------------------------------------------
def test_frames_draw_discs_edges_trails_counter(traj):
    fig, ax = animation_figure()
    fr = FormationFrames(traj, ax)
    n, n_edges = traj.n_robots, len(traj.formation.edges)
    assert fr.discs.get_offsets().shape == (n, 2)
    assert len(fr.edges.get_segments()) == n_edges
    assert len(fr.trails) == n
    assert fr.arrows is None  # a Trajectory has no headings
    last = traj.positions.shape[0] - 1
    fr.update(last)
    assert np.allclose(fr.discs.get_offsets(), traj.positions[-1])
    assert f"step {traj.n_steps} / {traj.n_steps}" in fr.counter.get_text()
    desired = traj.formation.distances[fr.ii, fr.jj]
    dist = np.linalg.norm(traj.positions[-1][fr.ii] - traj.positions[-1][fr.jj], axis=1)
    assert np.allclose(fr.edge_errors(last), np.abs(dist - desired))
    assert fr.colorbar is not None
    fig.canvas.draw()


def test_frames_headings_obstacles_and_3d_projection(tmp_path):
    f = nf.get_formation("tetrahedron")
    pos = np.random.default_rng(0).uniform(0, 2, size=(5, 4, 3))
    run = SimpleNamespace(
        positions=pos,
        steps=np.arange(5),
        formation=f,
        max_error=np.ones(5),
        tolerance=0.05,
        method="demo",
        headings=np.linspace(0, np.pi, 20).reshape(5, 4),
        world=World(3, (Box(np.zeros(3), np.ones(3)),)),
    )
    fig, ax = animation_figure()
    fr = FormationFrames(run, ax, trail=2)
    assert fr.arrows is not None and len(fr.obstacles) == 1
    assert "projected on x1-x2" in ax.get_title()
    fr.update(4)
    assert np.allclose(fr.arrows.U, 1.6 * fr.radius * np.cos(run.headings[4]))
    assert len(fr.trails[0].get_xdata()) == 3  # records 2..4
    fig.canvas.draw()
    run.headings = np.zeros((5, 3))
    with pytest.raises(InputError, match="headings"):
        FormationFrames(run, animation_figure()[1])


def test_frames_over_the_frozen_background_equal_full_redraws(traj):
    from newtonform.animation import freeze_static

    world = World(2, (Circle(np.array([5.0, 5.0]), 1.0),))
    full_fig, full_ax = animation_figure()
    full = FormationFrames(traj, full_ax, world=world)
    full_fig.draw_without_rendering()  # the settling layout pass freeze_static makes too
    full_fig.canvas.draw()
    with matplotlib.rc_context({"figure.constrained_layout.use": False}):
        full_fig.set_layout_engine(None)
    fast_fig, fast_ax = animation_figure()
    fast = FormationFrames(traj, fast_ax, world=world)
    freeze_static(fast_fig, fast.artists, dpi=int(full_fig.dpi))
    for r in (0, 30, traj.positions.shape[0] - 1):
        images = []
        for fig, fr in ((full_fig, full), (fast_fig, fast)):
            fr.update(r)
            fig.canvas.draw()
            images.append(np.asarray(fig.canvas.buffer_rgba()).copy())
        assert images[0].shape == images[1].shape
        assert np.array_equal(images[0], images[1])  # pixel for pixel


def test_draw_obstacles_protocol():
    _, ax = animation_figure()
    assert draw_obstacles(ax, None) == []
    world = World(
        2,
        (
            Circle(np.array([1.0, 1.0]), 0.5),
            Polygon(np.array([[3.0, 0.0], [4.0, 0.0], [3.5, 1.0]])),
            Box(np.array([0.0, 3.0]), np.array([1.0, 4.0])),
        ),
    )
    patches = draw_obstacles(ax, world)
    assert [type(p).__name__ for p in patches] == ["Circle", "Polygon", "Rectangle"]

    class Custom:
        def draw(self, ax):
            return ax.plot([0, 1], [0, 1])

    assert len(draw_obstacles(ax, SimpleNamespace(obstacles=[Custom()]))) == 1
    with pytest.raises(InputError, match="cannot draw obstacle 0"):
        draw_obstacles(ax, SimpleNamespace(obstacles=[object()]))


def test_robot_radius_sources(traj):
    assert robot_radius(traj) == pytest.approx(DEFAULT_RADIUS_FRACTION * 6.0)  # largest distance 6
    assert robot_radius(traj, default=0.3) == 0.3
    assert robot_radius(SimpleNamespace(robot_radius=0.2, formation=traj.formation)) == 0.2
    run = SimpleNamespace(params={"robot_radius": 0.15}, formation=traj.formation)
    assert robot_radius(run) == 0.15


# -- run directories and the CLI ------------------------------------------------------
@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    argv = ["simulate", "--formation", "paper-triangle", "--steps", "40", "--no-figures"]
    assert main([*argv, "--output-dir", str(out)]) == 0
    return out


def test_simulate_writes_what_animate_reads(run_dir):
    traj = load_run(run_dir)
    csv_steps, csv_pos = nf.io.read_trajectory_csv(run_dir / "trajectory.csv")
    assert np.array_equal(traj.positions, csv_pos) and np.array_equal(traj.steps, csv_steps)
    assert traj.formation.name == "paper-triangle"


def test_animate_cli_gif_and_html(run_dir, tmp_path, capsys):
    out = tmp_path / "a.gif"
    assert main(["animate", str(run_dir), "--output", str(out), "--max-frames", "10", "--dpi", "30"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    with Image.open(out) as im:
        assert im.n_frames == 10
    html = tmp_path / "sub" / "a.html"
    assert main(["animate", str(run_dir), "--output", str(html), "--max-frames", "5", "--dpi", "30"]) == 0
    assert html.read_text(encoding="utf-8").count("data:image/png;base64,") == 5


def test_animate_defaults_to_run_dir_gif_and_draws_world_yaml(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["simulate", "--formation", "polygon-3", "--steps", "5", "--no-figures", "--output-dir", str(out)]
    assert main(argv) == 0
    (out / "world.yaml").write_text("dim: 2\nobstacles:\n  - {type: circle, center: [5, 5], radius: 1}\n")
    assert nf.animation.load_world(out).n_obstacles == 1
    assert main(["animate", str(out), "--dpi", "30"]) == 0
    with Image.open(out / "animation.gif") as im:
        assert im.n_frames == 6


def test_animate_falls_back_to_csv_and_summary(run_dir, tmp_path):
    import shutil

    d = tmp_path / "old"
    d.mkdir()
    for name in ("trajectory.csv", "summary.json"):
        shutil.copy(run_dir / name, d / name)
    traj = load_run(d)
    full = load_run(run_dir)
    assert np.array_equal(traj.positions, full.positions)
    assert np.allclose(traj.max_error, full.max_error)
    assert (
        main(["animate", str(d), "--output", str(tmp_path / "o.gif"), "--max-frames", "3", "--dpi", "30"])
        == 0
    )


def test_simulate_animation_option(tmp_path, capsys):
    out, gif = tmp_path / "run", tmp_path / "movie.gif"
    argv = ["simulate", "--formation", "paper-triangle", "--steps", "12", "--no-figures"]
    assert main([*argv, "--output-dir", str(out), "--animation", str(gif)]) == 0
    assert f"wrote {gif}" in capsys.readouterr().out
    with Image.open(gif) as im:
        assert im.n_frames == 13
    # a bad extension is refused before the run writes anything
    err = _one_line_error(capsys, [*argv, "--output-dir", str(tmp_path / "no"), "--animation", "x.avi"])
    assert ".gif, .mp4 or .html" in err
    assert not (tmp_path / "no").exists()


def test_animate_cli_errors(run_dir, tmp_path, capsys):
    err = _one_line_error(capsys, ["animate", str(tmp_path / "missing")])
    assert "does not exist" in err
    err = _one_line_error(capsys, ["animate", str(run_dir), "--output", str(tmp_path / "a.webm")])
    assert "'.webm'" in err
    (tmp_path / "empty").mkdir()
    err = _one_line_error(capsys, ["animate", str(tmp_path / "empty")])
    assert "holds no trajectory" in err and "newtonform simulate" in err
    (tmp_path / "file").write_text("x")
    assert "is not a directory" in _one_line_error(capsys, ["animate", str(tmp_path / "file")])
    d = tmp_path / "custom"
    d.mkdir()
    (d / "trajectory.csv").write_text((run_dir / "trajectory.csv").read_text())
    (d / "summary.json").write_text('{"formation": "my-shape"}')
    assert "not a built-in" in _one_line_error(capsys, ["animate", str(d)])
    assert main(["animate", str(run_dir), "--max-frames", "1"]) == 2
    assert "--max-frames: must be an integer in [2, " in capsys.readouterr().err


def test_animate_mp4_without_the_extra(run_dir, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    err = _one_line_error(capsys, ["animate", str(run_dir), "--output", str(tmp_path / "a.mp4")])
    assert "pip install 'newtonform[video]'" in err


# -- the paper's explanatory figures and the navigation animation ---------------------
def test_shape_and_moving_target_figures():
    from newtonform.laws.literal import moving_target
    from newtonform.plotting.paper import moving_targets_figure, plot_formation_shape, plot_moving_targets
    from newtonform.plotting.trajectory import new_axes

    f = nf.get_formation("paper-triangle")
    assert plot_formation_shape(f, ax=new_axes())
    x = nf.random_initial_positions(f, rng=0)
    ax = new_axes()
    artists = plot_moving_targets(x, f, 2, ax=ax)
    stars = [a for a in artists if getattr(a, "get_label", lambda: "")() == "targets of robot 2"][0]
    z = stars.get_offsets()
    assert z.shape == (5, 2)
    for k, j in enumerate([0, 1, 3, 4, 5]):
        assert np.allclose(z[k], moving_target(x[2], x[j], f.distances[2, j], 2, j)[0])
        assert np.linalg.norm(z[k] - x[j]) == pytest.approx(f.distances[2, j])
    fig = moving_targets_figure(x, f, step=0)
    assert len([a for a in fig.axes if a.axison]) == 6


def test_navigation_animation(tmp_path):
    from newtonform.animation.navigation import save_navigation_animation

    res = nf.navigate([[1, 1], [2, 3], [3, 8]], [2.5, 2])
    path = save_navigation_animation(res, tmp_path / "nav.gif", dpi=30, hold=2)
    with Image.open(path) as im:
        # Pillow merges the identical held frames at the end into one longer frame
        assert im.n_frames == len(res.path)


# -- robot numbers, titles, layout, runs of 0 steps -------------------------------------
def test_each_robot_has_its_number_beside_its_disc(traj):
    from matplotlib.text import Text

    fig, ax = animation_figure()
    fr = FormationFrames(traj, ax)
    for r in (0, traj.positions.shape[0] - 1):
        fr.update(r)
        labels = [t for t in ax.texts if t.get_text().isdigit()]
        assert len(labels) == traj.n_robots and all(isinstance(t, Text) for t in labels)
        for t in labels:
            i = int(t.get_text())
            gap = np.asarray(t.get_position()) - traj.positions[r, i]
            assert np.all(gap > 0) and np.linalg.norm(gap) <= 1.5 * fr.radius  # up and right of robot i
        assert sorted(int(t.get_text()) for t in labels) == list(range(traj.n_robots))
    assert all(t in fr.artists for t in labels)  # redrawn with every frame
    f = nf.get_formation("polygon-30")
    many = SimpleNamespace(
        positions=np.random.default_rng(1).uniform(0, 9, (2, 30, 2)),
        steps=np.arange(2),
        formation=f,
        max_error=np.ones(2),
        tolerance=0.05,
    )
    _, ax = animation_figure()
    assert FormationFrames(many, ax).labels == [] and not [t for t in ax.texts if t.get_text().isdigit()]


def test_the_title_names_the_step_rule_vehicle_and_seed(traj):
    _, ax = animation_figure()
    FormationFrames(traj, ax)
    assert f"{traj.params['step_rule']} step" in ax.get_title() and traj.method in ax.get_title()
    run = SimpleNamespace(
        positions=traj.positions[:2], steps=np.arange(2), formation=traj.formation, max_error=np.ones(2),
        tolerance=0.05, method="newton-pairwise", params={"step_rule": "adaptive", "vehicle": "unicycle"},
        meta={"seed": 7},
    )  # fmt: skip
    _, ax = animation_figure()
    FormationFrames(run, ax)
    assert ax.get_title().splitlines()[1] == "unicycle, adaptive step, seed 7"


def _laid_out(run, dpi=40, **kw):
    """The figure, axes and frames of ``run`` as save_animation lays them out."""
    from newtonform.animation import fit_frame, freeze_static

    fig, ax = animation_figure()
    fr = FormationFrames(run, ax, **kw)
    fit_frame(fig, fr)
    freeze_static(fig, fr.artists, dpi=dpi, settle=False)
    return fig, ax, fr


def test_no_axis_label_is_clipped_with_negative_ticks_and_headings():
    f = nf.get_formation("paper-triangle")
    pos = np.random.default_rng(0).uniform([0.5, -2.5], [8.5, 6.0], (4, 6, 2))  # ticks -2 .. 6
    run = SimpleNamespace(
        positions=pos, steps=np.arange(4), formation=f, max_error=np.ones(4), tolerance=0.05,
        headings=np.zeros((4, 6)),
    )  # fmt: skip
    # at 100 dpi a single layout pass put the x2 label 0.5 pixel outside the frame
    for fig, ax in (_laid_out(run, dpi=100)[:2], _frozen_without_fit(run)):
        r = fig.canvas.get_renderer()
        box = fig.bbox
        for text in (ax.xaxis.label, ax.yaxis.label, ax.title):
            e = text.get_window_extent(r)
            assert e.x0 >= box.x0 and e.x1 <= box.x1 and e.y0 >= box.y0 and e.y1 <= box.y1, text.get_text()


def _frozen_without_fit(run):
    from newtonform.animation import freeze_static

    fig, ax = animation_figure()
    fr = FormationFrames(run, ax)
    freeze_static(fig, fr.artists, dpi=100)  # as the navigation animation: a settled layout
    return fig, ax


def test_a_wide_world_fills_the_frame_at_equal_scales():
    world = World(2, (Box(np.array([0.0, 0.0]), np.array([1.0, 4.0])), Circle(np.array([29.0, 2.0]), 1.0)))
    f = nf.get_formation("paper-triangle")
    pos = np.random.default_rng(0).uniform([0.0, 0.0], [4.0, 4.0], (3, 6, 2))
    run = SimpleNamespace(positions=pos, steps=np.arange(3), formation=f, max_error=np.ones(3), tolerance=0.1)
    fig, ax, fr = _laid_out(run, world=world)
    w, h = fig.get_size_inches()
    box = ax.get_position()
    assert w > 6.4 and h < 5.6  # wider and lower than the frame of a square arena
    assert box.width * box.height > 0.4  # half the frame (12 % in a fixed 6.4 x 5.6 inch frame)
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    scale_x, scale_y = box.width * w / (x1 - x0), box.height * h / (y1 - y0)
    assert scale_x == pytest.approx(scale_y, rel=0.02)  # equal scales
    assert x0 <= -0.5 and x1 >= 30.0 and y0 <= 0.0 and y1 >= 4.0  # the whole arena


def test_frames_draw_the_world_file_named_in_the_runs_parameters(tmp_path):
    (tmp_path / "w.yaml").write_text("dim: 2\nobstacles:\n  - {type: circle, center: [5, 5], radius: 1}\n")
    f = nf.get_formation("paper-triangle")
    x0 = nf.random_initial_positions(f, rng=0, world=str(tmp_path / "w.yaml"))
    run = nf.simulate(f, x0, n_steps=2, world=str(tmp_path / "w.yaml"), safety="cbf")
    _, ax = animation_figure()
    fr = FormationFrames(run, ax)
    assert len(fr.obstacles) == 1 and fr.obstacles[0].center == (5.0, 5.0)


def test_a_run_of_zero_steps_has_no_zoom_figure_and_shows_its_distances(tmp_path):
    from newtonform.plotting.trajectory import RUN_FIGURES, save_run_figures

    f = nf.get_formation("paper-triangle")
    run = nf.simulate(f, nf.random_initial_positions(f, rng=0), n_steps=0)
    (tmp_path / RUN_FIGURES["zoom"]).write_bytes(b"an earlier run's figure")
    written = save_run_figures(run, tmp_path, {"distances": "d.png", "zoom": RUN_FIGURES["zoom"]})
    assert set(written) == {"distances"} and not (tmp_path / RUN_FIGURES["zoom"]).exists()
    from newtonform.plotting.trajectory import new_axes, plot_distances

    ax = new_axes()
    plot_distances(run, ax=ax)
    points = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 1]
    assert len(points) == len(f.edges) and all(ln.get_marker() == "o" for ln in points)
    d = np.linalg.norm(run.positions[0][:, None] - run.positions[0][None], axis=-1)[np.triu(f.adjacency)]
    assert np.allclose(sorted(ln.get_ydata()[0] for ln in points), np.sort(d))
