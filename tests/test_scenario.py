"""Scenario files: ``simulate --scenario``, the run directory's scenario.yaml, sweeps of the same file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

import newtonform as nf
from newtonform.cli import build_parser, main
from newtonform.scenario import SCENARIO_FILE, scenario_keys
from newtonform.scenario_schema import render_page
from newtonform.sweep import SweepSpec, load_results

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _run(args, capsys) -> str:
    code = main(["simulate", *args, "--no-figures"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return out


def _error(args, capsys) -> str:
    code = main(args)
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert len(err.strip().splitlines()) == 1, err
    return err.strip()


def _arrays(run_dir: Path) -> dict:
    with np.load(run_dir / "trajectory.npz", allow_pickle=False) as z:
        return {k: z[k] for k in z.files if z[k].dtype.kind in "fiub"}


def _assert_same_arrays(a: Path, b: Path) -> None:
    x, y = _arrays(a), _arrays(b)
    assert x.keys() == y.keys() and "positions" in x
    for k in x:
        assert x[k].dtype == y[k].dtype and np.array_equal(x[k], y[k], equal_nan=True), k


CASES = {
    "plain": ["--formation", "paper-triangle", "--steps", "25", "--seed", "4"],
    "conditions": [
        "--formation",
        "paper-triangle",
        "--steps",
        "25",
        "--seed",
        "7",
        "--noise-std",
        "0.02",
        "--delay-steps",
        "2",
        "--loss-prob",
        "0.2",
        "--update-prob",
        "0.7",
    ],
    "world-vehicle": [
        "--formation",
        str(EXAMPLES / "triangle-of-3.yaml"),
        "--world",
        str(EXAMPLES / "obstacle-field" / "world.yaml"),
        "--robot-radius",
        "0.2",
        "--vehicle",
        "unicycle",
        "--box",
        "4",
        "--steps",
        "20",
        "--seed",
        "2",
    ],
    "3d": ["--formation", "tetrahedron", "--steps", "20", "--seed", "1", "--step-rule", "adaptive"],
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_run_directory_scenario_gives_the_same_bits(case, tmp_path, capsys):
    first, again = tmp_path / "first", tmp_path / "again"
    _run([*CASES[case], "--output-dir", str(first)], capsys)
    _run(["--scenario", str(first / SCENARIO_FILE), "--output-dir", str(again)], capsys)
    _assert_same_arrays(first, again)
    # the resolved file resolves to itself
    assert (again / SCENARIO_FILE).read_text() == (first / SCENARIO_FILE).read_text()
    resolved = yaml.safe_load((first / SCENARIO_FILE).read_text())
    assert resolved["steps"] == int(CASES[case][CASES[case].index("--steps") + 1])
    if case == "conditions":
        assert (resolved["noise_std"], resolved["delay_steps"], resolved["loss_prob"]) == (0.02, 2, 0.2)
        assert resolved["update_prob"] == 0.7 and resolved["seed"] == 7
    if case == "world-vehicle":  # the files are inlined: the scenario needs no other file
        assert resolved["formation"]["name"] == "triangle-of-3"
        assert resolved["world"] == yaml.safe_load((EXAMPLES / "obstacle-field" / "world.yaml").read_text())
        assert resolved["vehicle"] == "unicycle" and resolved["robot_radius"] == 0.2


def test_scenario_file_equals_the_python_call_it_describes(tmp_path, monkeypatch, capsys):
    """Relative paths are relative to the file; flags override it; the reference is nf.simulate."""
    sub = tmp_path / "case"
    sub.mkdir()
    (sub / "world.yaml").write_text("dim: 2\nobstacles:\n  - {type: circle, center: [30, 30], radius: 1}\n")
    x0 = np.array([[0.0, 0.0], [2.0, 0.5], [0.5, 2.0], [3.0, 3.0], [4.0, 1.0], [1.0, 4.5]])
    nf.io.write_positions_csv(x0, sub / "start.csv")
    (sub / "run.yaml").write_text(
        "formation: paper-triangle\ninit: start.csv\nworld: world.yaml\nrobot_radius: 0.1\n"
        "method: gradient-distance\ngain: 0.05\nsteps: 40\nstep_size: 1e-2\nseed: 3\n"
        "noise_std: 0.01\nwindow: 10\n"
    )
    monkeypatch.chdir(tmp_path)  # not the file's folder
    _run(["--scenario", "case/run.yaml", "--steps", "15", "--output-dir", "out"], capsys)
    ref = nf.simulate(
        nf.get_formation("paper-triangle", distance_storage="auto"),
        x0,
        n_steps=15,
        step_size=0.01,
        method="gradient-distance",
        gain=0.05,
        seed=3,
        noise_std=0.01,
        window=10,
        world=str(sub / "world.yaml"),
        robot_radius=0.1,
    )
    got = nf.Trajectory.load(tmp_path / "out" / "trajectory.npz")
    assert got.positions.shape == (16, 6, 2)
    assert np.array_equal(got.positions, ref.positions)
    # the Python entry point runs the same scenario
    api = nf.load_scenario(sub / "run.yaml", steps=15).simulate()
    assert np.array_equal(api.positions, ref.positions)


def test_init_flag_replaces_the_file_box_and_inline_values(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text(
        "formation:\n  points: [[0, 0], [3, 0], [0, 4]]\n  name: right\nbox: 5\nsteps: 5\n"
        "world:\n  dim: 2\n  obstacles: [{type: circle, center: [50, 50], radius: 1}]\n"
        "path:\n  waypoints: [[0, 0], [10, 0]]\nformation_speed: 0.001\n"
    )
    x0 = np.array([[1.0, 1.0], [4.0, 1.0], [1.0, 5.0]])
    sc = nf.load_scenario(path, init=x0)
    assert sc.formation.name == "right" and "box" not in sc.values
    traj = sc.simulate()
    np.testing.assert_array_equal(traj.positions[0], x0)
    out = tmp_path / "out"
    _run(["--scenario", str(path), "--output-dir", str(out)], capsys)
    resolved = yaml.safe_load((out / SCENARIO_FILE).read_text())
    assert resolved["path"] == {"waypoints": [[0, 0], [10, 0]]} and resolved["box"] == 5.0


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        (
            "formation: paper-triangle\nnois_std: 0.1\n",
            ["unknown key 'nois_std'", "nearest valid key is 'noise_std'"],
        ),
        ("formation: paper-triangle\nstep: 10\n", ["unknown key 'step'", "nearest valid key is 'steps'"]),
        ("formation: paper-triangle\nnoise_std: [0, 0.1]\n", ["key 'noise_std'", "sweep"]),
        ("formation: paper-triangle\ntrials: 10\n", ["key 'trials'", "sweep key"]),
        ("formations: paper-triangle\nmethods: [consensus, gradient-distance]\n", ["key 'methods'", "sweep"]),
        ("formation: paper-triangle\ngain: 0.1\n", ["key 'gain'", "gradient-distance", "'newton-pairwise'"]),
        ("formation: paper-triangle\nsteps: -1\n", ["key 'steps'", "an integer in [0, 2147483647]", "-1"]),
        ("formation: paper-triangle\ninit: [[0, 0]]\nbox: 3\n", ["key 'box'", "alternatives"]),
        ("formation: paper-triangle\ninit: [[0, 0], [1, 1]]\n", ["key 'init'", "6 robots"]),
        ("formation: nope.yaml\n", ["nope.yaml", "does not exist"]),
        ("steps: 3\n", ["no formation"]),
        ("- formation\n", ["must be a mapping"]),
    ],
)
def test_bad_scenarios_are_refused_in_one_line(text, fragments, tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    err = _error(["simulate", "--scenario", str(path), "--output-dir", str(out)], capsys)
    for fragment in fragments:
        assert fragment in err, err
    assert not out.exists()


def test_a_bad_flag_over_a_scenario_names_the_flag(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text("formation: paper-triangle\nsteps: 5\n")
    err = _error(
        ["simulate", "--scenario", str(path), "--noise-std", "-1", "--output-dir", str(tmp_path)], capsys
    )
    assert err.startswith("newtonform: error: --noise-std must be a number in [0, 1e+30]"), err
    err = _error(["simulate", "--output-dir", str(tmp_path)], capsys)
    assert "--formation" in err and "--scenario" in err


def test_every_simulate_flag_is_a_scenario_key_and_back():
    sub = next(a for a in build_parser()._subparsers._group_actions if "simulate" in a.choices)
    dests = {a.dest for a in sub.choices["simulate"]._actions if a.option_strings}
    outputs = {"help", "output_dir", "no_figures", "animation", "progress", "scenario"}
    from newtonform.cli._mujoco import _MUJOCO_FLAGS

    engine = {"backend", *_MUJOCO_FLAGS}  # which engine runs the scenario, not the scenario
    assert dests - outputs - engine == set(scenario_keys())
    for name, key in scenario_keys().items():  # and each key's flag is the flag of that name
        assert key.option.flag == "--" + name.replace("_", "-")


def test_sweep_reads_a_scenario_file_as_one_cell(tmp_path, capsys):
    path = tmp_path / "one.yaml"
    path.write_text(
        "formation: paper-triangle\nmethod: gradient-distance\nsteps: 30\nstep_size: 0.02\nbox: 5\n"
        "seed: 9\nnoise_std: 0.01\nwindow: 10\ntolerance: 0.1\n"
    )
    spec = SweepSpec.from_yaml(path)
    assert spec == SweepSpec(
        methods=["gradient-distance"],
        formations=["paper-triangle"],
        n_steps=30,
        step_sizes=[0.02],
        boxes=[5.0],
        seed=9,
        oscillation_window=10,
        tolerance=0.1,
        grid={"noise_std": [0.01]},
    )
    res = tmp_path / "res"
    code = main(["sweep", "--config", str(path), "--trials", "3", "--results", str(res), "--workers", "0"])
    assert code == 0, capsys.readouterr().err
    assert "(1 cell x 3 trials)" in capsys.readouterr().out
    df = load_results(res)
    assert len(df) == 3 and set(df.n_steps) == {30} and set(df.noise_std) == {0.01}


def test_sweep_config_spellings_lists_and_refusals(tmp_path):
    path = tmp_path / "grid.yaml"
    (tmp_path / "w.yaml").write_text("dim: 2\nobstacles: []\n")
    path.write_text("formation: paper-triangle\nmethods: [consensus, gradient-distance]\nworld: w.yaml\n")
    spec = SweepSpec.from_yaml(path)
    assert len(spec.cells()) == 2 and spec.grid["world"] == (str(tmp_path / "w.yaml"),)
    for text, fragment in [
        ("formation: paper-triangle\nmethod: consensus\nsteps: 5\nn_steps: 6\n", "same field"),
        ("formation: paper-triangle\nmethod: consensus\ninit: start.csv\n", "key 'init' belongs to one run"),
        ("formation: {points: [[0, 0], [1, 0]]}\nmethod: consensus\n", "not inline"),
    ]:
        path.write_text(text)
        with pytest.raises(nf.InputError, match=fragment):
            SweepSpec.from_yaml(path)
    path.write_text("formation: paper-triangle\nstep_rule: [fixed, adaptive]\n")  # no method: the default
    assert SweepSpec.from_yaml(path).methods == ("newton-pairwise",)
    paper = SweepSpec.from_yaml(EXAMPLES / "sweep-paper.yaml")  # the sweep's own keys stay
    assert paper.trials == 1000 and len(paper.methods) == 5


def test_resolved_scenario_is_self_sufficient(tmp_path, capsys):
    """A run from a formation file and an init CSV: its scenario.yaml still runs once they are gone."""
    shape = tmp_path / "shape.yaml"
    shape.write_text((EXAMPLES / "triangle-of-3.yaml").read_text())
    start = tmp_path / "start.csv"
    nf.io.write_positions_csv(np.array([[0.0, 0.0], [1.0, 0.2], [0.3, 1.0]]), start)
    first, again = tmp_path / "first", tmp_path / "again"
    _run(
        ["--formation", str(shape), "--init", str(start), "--steps", "10", "--output-dir", str(first)], capsys
    )
    shape.unlink()
    start.unlink()
    _run(["--scenario", str(first / SCENARIO_FILE), "--output-dir", str(again)], capsys)
    _assert_same_arrays(first, again)
    summary = json.loads((again / "summary.json").read_text())
    assert summary["formation"] == "triangle-of-3"


def test_docs_page_lists_exactly_the_declared_keys():
    page = (ROOT / "docs" / "scenarios.md").read_text(encoding="utf-8")
    assert render_page(page) == page, "rewrite it: python -m newtonform.scenario_schema docs/scenarios.md"
    for name in scenario_keys():
        assert f"| `{name}` |" in page
