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
