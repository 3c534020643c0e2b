"""simulate and simulate_batch warn, once per call, for a formation whose graph is not rigid."""

import warnings

import numpy as np
import pytest

import newtonform as nf
from newtonform import rigidity
from newtonform.exceptions import NonRigidFormationWarning

SQUARE = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
#: the four sides of a square and no diagonal: the quadrilateral flexes into any rhombus
FLEXIBLE = nf.Formation.from_points(SQUARE, edges=[(0, 1), (1, 2), (2, 3), (3, 0)], name="flexible-quad")
BRACED = nf.Formation.from_points(SQUARE, edges=[(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)], name="braced-quad")


def _start(n_trials=2):
    return np.random.default_rng(0).uniform(0, 5, size=(n_trials, 4, 2))


def test_a_flexible_quadrilateral_warns_once_per_call():
    for run in (
        lambda: nf.simulate(FLEXIBLE, _start(1)[0], n_steps=5),
        lambda: nf.simulate_batch(FLEXIBLE, _start(), n_steps=5),
    ):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            run()
        got = [w for w in caught if issubclass(w.category, NonRigidFormationWarning)]
        assert len(got) == 1
        assert "'flexible-quad' is not rigid" in str(got[0].message)
        assert "1 internal degree(s) of freedom" in str(got[0].message)
        assert issubclass(NonRigidFormationWarning, UserWarning)


def test_rigid_graphs_do_not_warn_and_the_check_can_be_skipped():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        nf.simulate_batch(BRACED, _start(), n_steps=5)
        nf.simulate_batch("paper-triangle", np.zeros((1, 6, 2)) + np.arange(6)[:, None], n_steps=2)
        nf.simulate_batch(FLEXIBLE, _start(), n_steps=5, check_rigidity=False)


def test_the_warning_agrees_with_the_rigidity_report_and_is_cached(monkeypatch):
    assert rigidity.analyze_rigidity(FLEXIBLE).infinitesimally_rigid is False
    assert rigidity.rigidity_warning(BRACED) is None
    # K4 minus an edge is generically rigid; with robots 1, 2, 3 collinear its triangle 1-2-3 flexes
    pts = [[0.0, 1.0], [0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]
    special = nf.Formation.from_points(pts, edges=[(0, 1), (0, 3), (1, 3), (1, 2), (2, 3)], name="special")
    assert not rigidity.analyze_rigidity(special).infinitesimally_rigid
    assert "special position" in rigidity.rigidity_warning(special)
    # a complete graph on collinear robots is not rigid at the template, but its distances fix the shape
    assert rigidity.rigidity_warning(nf.get_formation("line-4")) is None
    assert not rigidity.analyze_rigidity(nf.get_formation("line-4")).infinitesimally_rigid
    calls = []
    real = rigidity.analyze_rigidity
    monkeypatch.setattr(rigidity, "analyze_rigidity", lambda *a, **k: calls.append(1) or real(*a, **k))
    monkeypatch.setattr(rigidity, "_WARNINGS", {})
    same = nf.Formation.from_points(SQUARE, edges=[(0, 1), (1, 2), (2, 3), (3, 0)], name="flexible-quad")
    for f in (FLEXIBLE, same, FLEXIBLE):
        with pytest.warns(NonRigidFormationWarning):
            nf.simulate_batch(f, _start(), n_steps=1)
    assert len(calls) == 1  # analysed once for the same template and graph


def test_a_sweep_reports_it_once_not_per_chunk(tmp_path):
    from newtonform.sweep import SweepSpec, run_sweep

    path = tmp_path / "flex.yaml"
    path.write_text(
        "name: flexible-quad\ndim: 2\npoints: [[0, 0], [2, 0], [2, 2], [0, 2]]\n"
        "edges: [[0, 1], [1, 2], [2, 3], [3, 0]]\n"
    )
    spec = SweepSpec(formations=[str(path)], methods=["gradient-squared"], trials=4, chunk_size=1, n_steps=5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_sweep(spec, tmp_path / "res", workers=0, progress=False)
    assert len([w for w in caught if issubclass(w.category, NonRigidFormationWarning)]) == 1
