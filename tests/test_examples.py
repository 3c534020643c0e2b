"""The files under examples/ stay valid."""

from pathlib import Path

import pytest

import newtonform as nf
from newtonform.sweep.run import SweepSpec

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_sweep_example_is_the_documented_comparison():
    spec = SweepSpec.from_yaml(EXAMPLES / "sweep-paper.yaml")
    assert len(spec.cells()) == 14  # (3 weightings + 4 other methods) x 2 formations
    assert spec.trials == 1000 and spec.n_steps == 3000


@pytest.mark.parametrize("path", sorted(p for p in EXAMPLES.glob("*.yaml") if "sweep" not in p.name))
def test_formation_examples_load(path):
    f = nf.Formation.from_file(path)
    assert f.n_robots >= 2


def test_triangle_crossing_example_runs_without_collisions():
    import importlib.util

    spec = importlib.util.spec_from_file_location("triangle_crossing", EXAMPLES / "triangle_crossing.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    traj = mod.run()
    assert traj.n_collisions == 0 and traj.n_obstacle_collisions == 0
    assert traj.min_clearance >= 0 and traj.min_obstacle_clearance >= 0
    assert traj.n_filter_active > 0 and traj.n_filter_stops == 0
    assert traj.converged and traj.tracking_error[-1] < 0.05
