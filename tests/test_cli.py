"""The command line, through ``newtonform.cli.main``."""

import json

import numpy as np
import pytest

import newtonform as nf
from newtonform.cli import main
from newtonform.io import read_trajectory_csv

SUMMARY_KEYS = {
    "formation",
    "n_robots",
    "dim",
    "method",
    "weighting",
    "step_size",
    "step_rule",
    "n_steps",
    "seed",
    "converged",
    "convergence_step",
    "final_max_error",
    "final_mean_error",
    "version",
}


def _one_line_error(capsys, argv):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.count("\n") == 0, err
    assert "Traceback" not in err
    return err


def test_simulate_writes_everything(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(
        [
            "simulate",
            "--formation",
            "paper-triangle",
            "--seed",
            "0",
            "--steps",
            "300",
            "--output-dir",
            str(out),
        ]
    )
    assert code == 0
    for name in (
        "trajectory.csv",
        "summary.json",
        "paths.png",
        "final.png",
        "distances.png",
        "distances_zoom.png",
    ):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary["seed"] == 0 and summary["n_steps"] == 300 and summary["weighting"] == "error"
    steps, pos = read_trajectory_csv(out / "trajectory.csv")
    f = nf.get_formation("paper-triangle")
    traj = nf.simulate(f, nf.random_initial_positions(f, rng=0), n_steps=300)
    np.testing.assert_array_equal(pos, traj.positions)
    assert summary["final_max_error"] == traj.final_max_error


def test_simulate_with_init_file_and_options(tmp_path):
    init = tmp_path / "init.csv"
    init.write_text("x1,x2\n" + "\n".join(f"{i},{i * i % 7}" for i in range(6)) + "\n")
    out = tmp_path / "run"
    code = main(
        [
            "simulate",
            "--formation",
            "paper-parallelogram",
            "--init",
            str(init),
            "--method",
            "newton-pairwise",
            "--weighting",
            "inverse",
            "--step-rule",
            "adaptive",
            "--step-size",
            "0.02",
            "--steps",
            "50",
            "--output-dir",
            str(out),
            "--no-figures",
        ]
    )
    assert code == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["weighting"] == "inverse" and s["step_rule"] == "adaptive" and s["init"] == str(init)
    _, pos = read_trajectory_csv(out / "trajectory.csv")
    np.testing.assert_array_equal(pos[0], [[i, i * i % 7] for i in range(6)])


def test_simulate_formation_file(tmp_path):
    f = tmp_path / "sq.yaml"
    f.write_text("points: [[0, 0], [2, 0], [2, 2], [0, 2]]\n")
    out = tmp_path / "run"
    assert (
        main(
            [
                "simulate",
                "--formation",
                str(f),
                "--steps",
                "20",
                "--output-dir",
                str(out),
                "--no-figures",
                "--method",
                "gradient-distance",
            ]
        )
        == 0
    )
    s = json.loads((out / "summary.json").read_text())
    assert s["formation"] == "sq" and s["n_robots"] == 4 and s["weighting"] is None


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--formation", "hexagon"], "unknown formation 'hexagon'"),
        (
            ["--formation", "paper-triangle", "--step-size", "0"],
            "--step-size: must be a number in (0, 1e+30]. Got '0' instead",
        ),
        (["--formation", "paper-triangle", "--step-size", "inf"], "--step-size"),
        (
            ["--formation", "paper-triangle", "--steps", "-5"],
            "--steps: must be an integer in [0, 2147483647]. Got '-5'",
        ),
        (["--formation", "paper-triangle", "--method", "magic"], "invalid choice: 'magic'"),
        (["--formation", "paper-triangle", "--seed", "x"], "--seed: must be an integer in [0, "),
        (
            ["--formation", "paper-triangle", "--method", "consensus", "--weighting", "sum"],
            "law 'consensus' takes no option --weighting; its options are: --gain",
        ),
        (["--formation", "missing.yaml"], "does not exist"),
    ],
)
def test_simulate_bad_input(tmp_path, capsys, extra, fragment):
    err = _one_line_error(capsys, ["simulate", *extra, "--output-dir", str(tmp_path / "o")])
    assert fragment in err


@pytest.mark.parametrize(
    "content, fragment",
    [
        ("x1,x2\n1,2\n", "has 1 robot row(s); the formation has 6 robots"),
        ("x1,x2,x3\n" + "1,2,3\n" * 6, "3 coordinate column(s); the formation is 2-D"),
        ("x1,x2\n" + "1,2\n" * 5 + "1,nan\n", "line 7: 'nan' is not finite"),
        ("x1,x2\n" + "1,2\n" * 5 + "1,two\n", "line 7: 'two' is not a number"),
    ],
)
def test_simulate_bad_init_csv(tmp_path, capsys, content, fragment):
    init = tmp_path / "init.csv"
    init.write_text(content)
    err = _one_line_error(
        capsys,
        [
            "simulate",
            "--formation",
            "paper-triangle",
            "--init",
            str(init),
            "--output-dir",
            str(tmp_path / "o"),
        ],
    )
    assert fragment in err


def test_unrealizable_formation_file(tmp_path, capsys):
    f = tmp_path / "bad.yaml"
    f.write_text("distances: [[0, 1, 5], [1, 0, 1], [5, 1, 0]]\n")
    err = _one_line_error(capsys, ["simulate", "--formation", str(f), "--output-dir", str(tmp_path / "o")])
    assert "triangle inequality" in err and "bad.yaml" in err


def test_unwritable_output_dir(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    err = _one_line_error(
        capsys, ["simulate", "--formation", "paper-triangle", "--output-dir", str(blocker / "sub")]
    )
    assert "not writable" in err


def test_debug_shows_traceback(tmp_path):
    with pytest.raises(nf.FormationError):
        main(["--debug", "simulate", "--formation", "hexagon", "--output-dir", str(tmp_path)])


def test_formations_lists_builtins(capsys):
    assert main(["formations"]) == 0
    out = capsys.readouterr().out
    assert "paper-triangle" in out and "grid-RxC" in out


def test_navigate(tmp_path, capsys):
    assert main(["navigate", "--output-dir", str(tmp_path)]) == 0
    assert "reached target" in capsys.readouterr().out
    assert (tmp_path / "navigation.png").stat().st_size > 0
    nav = json.loads((tmp_path / "navigation.json").read_text())
    assert nav["status"] == "reached"
    err = _one_line_error(capsys, ["navigate", "--targets", "1,1;1,3", "--output-dir", str(tmp_path)])
    assert "share coordinate" in err


def test_reproduce_small(tmp_path, capsys):
    assert main(["reproduce", "--output-dir", str(tmp_path), "--trials", "3"]) == 0
    report = (tmp_path / "report.md").read_text()
    assert "about 400 steps" in report and "about 1800 steps" in report
    for fig in (
        "fig3_triangle-fixed_paths.png",
        "fig6_triangle-fixed_zoom.png",
        "fig8_triangle-adaptive_zoom.png",
        "fig11_parallelogram-adaptive_distances.png",
        "fig1_paper-triangle_shape.png",
        "fig2_paper-triangle_moving_targets.png",
        "navigation_eq9-10.png",
        "navigation_eq9-10.gif",
        "triangle-fixed_animation.gif",
        "triangle-adaptive_animation.gif",
        "parallelogram-adaptive_animation.gif",
    ):
        assert (tmp_path / "figures" / fig).stat().st_size > 0
        assert f"figures/{fig}" in report
    assert (tmp_path / "runs" / "triangle-fixed" / "trajectory.csv").exists()
    assert (tmp_path / "runs" / "triangle-fixed" / "trajectory.npz").exists()  # for newtonform animate


def test_no_command(capsys):
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().err


@pytest.mark.parametrize("method", sorted(nf.LAWS))
def test_every_registered_method_runs_from_the_cli(tmp_path, method):
    out = tmp_path / method
    assert (
        main(
            [
                "simulate",
                "--formation",
                "paper-triangle",
                "--method",
                method,
                "--steps",
                "20",
                "--output-dir",
                str(out),
                "--no-figures",
            ]
        )
        == 0
    )
    assert json.loads((out / "summary.json").read_text())["method"] == method


def test_negative_seed_is_bad_input(tmp_path, capsys):
    err = _one_line_error(
        capsys, ["simulate", "--formation", "paper-triangle", "--seed", "-1", "--output-dir", str(tmp_path)]
    )
    assert "--seed: must be an integer in [0, 9223372036854775807]. Got '-1' instead." in err


def test_too_many_steps_to_record_is_refused_before_any_work(tmp_path, capsys):
    err = _one_line_error(
        capsys,
        [
            "simulate",
            "--formation",
            "paper-triangle",
            "--steps",
            "2000000000",
            "--record-every",
            "1",
            "--no-figures",
            "--output-dir",
            str(tmp_path),
        ],
    )
    assert "GB" in err and "record_every" in err


def test_overflowing_step_size_is_one_clean_line(tmp_path, capsys):
    err = _one_line_error(
        capsys,
        [
            "simulate",
            "--formation",
            "paper-triangle",
            "--step-size",
            "1e308",
            "--steps",
            "3",
            "--output-dir",
            str(tmp_path),
        ],
    )
    # refused as the flag is read: beyond the bound of every number option
    assert "--step-size: must be a number in (0, 1e+30]" in err and "\r" not in err
    argv = ["simulate", "--formation", "paper-triangle", "--step-size", "1e29", "--steps", "100"]
    err = _one_line_error(capsys, [*argv, "--output-dir", str(tmp_path)])
    # refused before the run: the step size times the steps would leave the coordinate range
    assert "--step-size is too large" in err and "1e+30" in err and "'step_size'" not in err


def test_navigate_divergence_writes_valid_json(tmp_path, capsys):
    targets = ";".join(f"{i},{(7 * i) % 5}" for i in range(16))
    args = ["navigate", "--targets", targets, "--start", "1e25,1e25", "--output-dir", str(tmp_path)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "diverged" in out and "no figure" in out
    nav = json.loads((tmp_path / "navigation.json").read_text())
    assert nav["status"] == "diverged" and nav["distance"] > 1e24


def test_internal_errors_are_one_line_with_exit_1(tmp_path, capsys, monkeypatch):
    import newtonform.cli.formations as cmd

    def boom(args):
        raise RuntimeError("unexpected")

    monkeypatch.setattr(cmd, "run", boom)
    assert main(["formations"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "internal error: RuntimeError: unexpected" in err
    assert "--debug" in err


def _subparsers():
    import argparse

    from newtonform.cli import build_parser

    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return [("newtonform", parser), *sub.choices.items()]


@pytest.mark.parametrize(("name", "parser"), _subparsers(), ids=lambda v: v if isinstance(v, str) else "")
def test_every_option_has_help_and_a_real_default(name, parser):
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            continue
        flags = "/".join(action.option_strings) or action.dest
        assert action.help and action.help is not argparse.SUPPRESS, f"{name} {flags} has no help"
        assert action.help.strip(), f"{name} {flags} has an empty help"
    text = " ".join(parser.format_help().split())  # argparse wraps the lines
    for vague in ("default: computed", "default: None"):
        assert vague not in text, f"'{name} --help' says {vague!r}"
    if parser.description:  # a grid named axis by axis names each axis once
        axes = [a.strip() for a in parser.description.split(".")[0].split(" x ")[1:]]
        assert len(axes) == len(set(axes)), f"{name}: {axes}"
