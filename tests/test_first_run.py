"""What a new user meets on a first try: figures, messages and files of the command line."""

import json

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


# -- messages name what the user typed ------------------------------------------------


def _error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep") / "sweep-1"
    argv = ["sweep", "--methods", "newton-pairwise", "--formations", "paper-triangle", "--trials", "2"]
    assert main([*argv, "--steps", "5", "--workers", "0", "--results", str(d)]) == 0
    return d


@pytest.mark.parametrize(
    ("flags", "flag"),
    [(["--confidence", "2"], "--confidence"), (["--failed-examples", "-1"], "--failed-examples")],
)
def test_report_errors_name_the_flag(sweep_dir, tmp_path, capsys, flags, flag):
    err = _error(capsys, ["report", str(sweep_dir), "--output", str(tmp_path / "r"), *flags])
    assert f"error: {flag} must be" in err
    assert not any(word in err for word in ("write_report", "normal_quantile", "parameter of"))


@pytest.mark.parametrize(
    ("flags", "flag"),
    [
        (["--trials", "0"], "--trials"),
        (["--workers", "-1"], "--workers"),
        (["--noise-std", "-1"], "--noise-std"),
    ],
)
def test_sweep_errors_name_the_flag(tmp_path, capsys, flags, flag):
    argv = ["sweep", "--methods", "newton-pairwise", "--formations", "paper-triangle", "--steps", "5"]
    err = _error(capsys, [*argv, "--results", str(tmp_path / "s"), *flags])
    assert f"error: {flag} must be" in err
    assert not any(word in err for word in ("SweepSpec", "run_sweep", "parameter of", "option of"))


def test_simulate_option_errors_name_the_flag(tmp_path, capsys):
    argv = ["simulate", "--formation", "paper-triangle", "--output-dir", str(tmp_path), "--noise-std", "-1"]
    assert "error: --noise-std must be a number in [0, 1e+30]" in _error(capsys, argv)


def test_unknown_formation_lists_families_with_their_sizes(capsys):
    with pytest.raises(nf.FormationError) as info:
        nf.get_formation("polygon-N")
    text = str(info.value)
    assert "polygon-<N> (N >= 3)" in text and "grid-<R>x<C>" in text and "polygon-6" in text
    assert ", polygon-N," not in text


@pytest.mark.parametrize("rule", sorted(nf.step_size.STEP_RULES.names()))
def test_not_converged_advice_fits_the_step_rule(rule):
    f = nf.get_formation("paper-triangle")
    t = nf.simulate(f, nf.random_initial_positions(f, rng=0), n_steps=3, step_rule=rule)
    assert t.status == "not_converged"
    assert ("adaptive step size" in t.message) == (rule != "adaptive")


def test_navigate_numbers_targets_from_1_like_the_paper(tmp_path, capsys):
    assert main(["navigate", "--output-dir", str(tmp_path)]) == 0
    assert "reached target Z_2 [2.0, 3.0]" in capsys.readouterr().out
    nav = json.loads((tmp_path / "navigation.json").read_text())
    assert nav["target"] == "Z_2" and nav["target_number"] == 2
    res = nf.navigate([[1, 1], [2, 3], [3, 8]], [2.5, 2.0])
    assert res.target_index == 1 and res.target_label == "Z_2"


# -- quiet terminal -------------------------------------------------------------------


def test_interrupted_sweep_shuts_dask_down_quietly(tmp_path, capfd, monkeypatch):
    from newtonform.sweep.store import SweepStore

    def interrupt(self, name, table):  # Ctrl-C: SIGINT to every process of the terminal's group
        import signal

        psutil = pytest.importorskip("psutil")

        for child in psutil.Process().children(recursive=True):
            child.send_signal(signal.SIGINT)
        raise KeyboardInterrupt

    monkeypatch.setattr(SweepStore, "write_chunk", interrupt)
    argv = ["sweep", "--methods", "newton-pairwise", "--formations", "paper-triangle", "--trials", "4"]
    argv += ["--chunk-size", "1", "--steps", "5", "--workers", "1", "--no-progress"]
    assert main([*argv, "--results", str(tmp_path / "s")]) == 130
    err = capfd.readouterr().err
    assert err == "newtonform: interrupted\n", err


def test_trajectory_and_batch_print_one_short_line():
    f = nf.get_formation("paper-triangle")
    t = nf.simulate(f, nf.random_initial_positions(f, rng=0), n_steps=30)
    text = repr(t)
    assert "\n" not in text and len(text) < 250 and "paper-triangle" in text and "n_steps=30" in text
    x0 = np.stack([nf.random_initial_positions(f, rng=s) for s in range(3)])
    b = nf.simulate_batch(f, x0, n_steps=30)
    text = repr(b)
    assert "\n" not in text and len(text) < 250 and "n_trials=3" in text and "converged=" in text


def test_zero_steps_figures_without_warnings(tmp_path, capsys):
    # filterwarnings = error: a matplotlib warning would fail the run
    argv = ["simulate", "--formation", "paper-triangle", "--steps", "0", "--output-dir", str(tmp_path)]
    assert main(argv) == 0
    assert "Warning" not in capsys.readouterr().err
    # a run of 0 steps has no last steps to zoom on: no zoom figure, the distances as dots
    assert (tmp_path / "distances.png").exists() and not (tmp_path / "distances_zoom.png").exists()


@pytest.mark.parametrize("flag", [[], ["--no-progress"]])
def test_no_progress_bars_when_stderr_is_not_a_terminal(tmp_path, capsys, flag):
    argv = ["simulate", "--formation", "paper-triangle", "--steps", "20", "--no-figures"]
    assert main([*argv, *flag, "--output-dir", str(tmp_path)]) == 0
    assert capsys.readouterr().err == ""


def test_progress_flag_forces_bars(tmp_path, capsys):
    argv = ["simulate", "--formation", "paper-triangle", "--steps", "20", "--no-figures", "--progress"]
    assert main([*argv, "--output-dir", str(tmp_path)]) == 0
    assert "newton-pairwise paper-triangle" in capsys.readouterr().err


def test_reproduce_bars_name_the_run(monkeypatch, tmp_path):
    import newtonform.reproduce as rp

    labels = []

    def fake_batch(run, x0, n_steps, step_size, progress):
        labels.append(progress)
        raise KeyboardInterrupt  # enough: the label of the first bar is known

    monkeypatch.setattr(rp, "_batch", fake_batch)
    with pytest.raises(KeyboardInterrupt):
        rp.run_paper_scenario(rp.PAPER_RUNS[1], n_trials=2, progress=True)
    assert labels == [f"{rp.PAPER_RUNS[1].key}: 2 starts"]


@pytest.mark.parametrize("command", ["simulate", "reproduce", "animate", "sweep"])
def test_commands_with_bars_take_progress_flags(command):
    from newtonform.cli import build_parser

    sub = build_parser()._subparsers._group_actions[0].choices[command]
    flags = {s for a in sub._actions for s in a.option_strings}
    assert {"--progress", "--no-progress"} <= flags


def test_no_figures_run_removes_the_old_figures(tmp_path):
    argv = ["simulate", "--formation", "paper-triangle", "--steps", "5", "--output-dir", str(tmp_path)]
    assert main(argv) == 0
    assert all((tmp_path / name).exists() for name in RUN_FIGURES.values())
    (tmp_path / "mine.png").write_bytes(b"")
    assert main([*argv, "--no-figures"]) == 0
    assert not any((tmp_path / name).exists() for name in RUN_FIGURES.values())
    assert (tmp_path / "mine.png").exists()


def test_final_positions_csv_continues_a_run(tmp_path):
    from newtonform.io import read_trajectory_csv

    first, second = tmp_path / "a", tmp_path / "b"
    argv = ["simulate", "--formation", "paper-triangle", "--steps", "30", "--no-figures"]
    assert main([*argv, "--output-dir", str(first)]) == 0
    t1 = nf.Trajectory.load(first / "trajectory.npz")
    assert main([*argv, "--init", str(first / "final_positions.csv"), "--output-dir", str(second)]) == 0
    _, positions = read_trajectory_csv(second / "trajectory.csv")
    np.testing.assert_array_equal(positions[0], t1.final_positions)  # exact floats


def test_1d_run_animates(traj_1d, tmp_path):
    from newtonform.animation import save_animation

    assert save_animation(traj_1d, tmp_path / "run.html").stat().st_size > 0
