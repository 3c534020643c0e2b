"""Per-robot initial headings of unicycles: in the API, in the CLI's init file and in sweeps."""

from __future__ import annotations

import numpy as np
import pytest

import newtonform as nf
from newtonform.cli import main
from newtonform.io import read_initial_state_csv
from newtonform.sweep import SweepSpec, run_trials
from newtonform.vehicles.unicycle import wrap_angle

TRI = nf.get_formation("paper-triangle")
X0 = nf.random_initial_positions(TRI, rng=0)
H = np.array([-3.0, -1.8, -0.6, 0.6, 1.8, 4.0])  # the last one wraps to 4 - 2 pi


def test_each_robot_starts_with_its_own_heading():
    t = nf.simulate(TRI, X0, n_steps=30, vehicle="unicycle", initial_headings=H)
    np.testing.assert_allclose(t.headings[0], wrap_angle(H))
    np.testing.assert_array_equal(t.positions[0], X0)  # the recorded positions are the centres
    assert np.abs(wrap_angle(H)[5] - (4.0 - 2 * np.pi)) < 1e-12


def test_equal_headings_give_the_run_of_the_one_heading_option():
    a = nf.simulate(TRI, X0, n_steps=40, vehicle="unicycle", initial_headings=np.full(6, 0.3))
    b = nf.simulate(TRI, X0, n_steps=40, vehicle="unicycle", initial_heading=0.3)
    np.testing.assert_array_equal(a.positions, b.positions)


def test_compiled_and_numpy_loops_agree_with_headings():
    a = nf.simulate(TRI, X0, n_steps=40, vehicle="unicycle", initial_headings=H, method="gradient-squared")
    b = nf.simulate(TRI, X0, n_steps=40, vehicle="unicycle", initial_headings=H, method="newton-single")
    np.testing.assert_array_equal(a.headings[0], b.headings[0])
    np.testing.assert_allclose(a.positions[0], b.positions[0])


def test_a_batch_takes_one_row_per_trial():
    hs = np.stack([H, -H])
    b = nf.simulate_batch(TRI, np.stack([X0, X0]), n_steps=5, vehicle="unicycle", initial_headings=hs)
    np.testing.assert_allclose(b.headings[:, 0], wrap_angle(hs))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(initial_headings=H), "needs a vehicle with headings"),
        (dict(vehicle="unicycle", initial_headings=H[:5]), r"shape \(6,\) or \(1, 6\); got shape \(5,\)"),
        (dict(vehicle="unicycle", initial_headings=np.r_[H[:5], np.nan]), "not finite"),
        (dict(vehicle="unicycle", initial_headings=H, initial_heading=0.1), "not both"),
    ],
)
def test_bad_headings_are_named(kwargs, match):
    with pytest.raises(nf.InputError, match=match):
        nf.simulate(TRI, X0, n_steps=5, **kwargs)


def _init_file(path, headings=True):
    rows = ["x1,x2" + (",heading" if headings else "")]
    for p, h in zip(X0, H, strict=True):
        rows.append(f"{float(p[0])!r},{float(p[1])!r}" + (f",{float(h)!r}" if headings else ""))
    path.write_text("\n".join(rows) + "\n")
    return path


def test_the_init_file_may_give_headings(tmp_path):
    x, h = read_initial_state_csv(_init_file(tmp_path / "a.csv"), n_robots=6, dim=2)
    np.testing.assert_array_equal(x, X0)
    np.testing.assert_array_equal(h, H)
    x, h = read_initial_state_csv(_init_file(tmp_path / "b.csv", headings=False), n_robots=6, dim=2)
    np.testing.assert_array_equal(x, X0)
    assert h is None
    (tmp_path / "c.csv").write_text("x1,x2,theta\n0,0,1\n")
    with pytest.raises(nf.InputError, match=r"header must be x1,x2,x3\[,heading\]; got x1,x2,theta"):
        read_initial_state_csv(tmp_path / "c.csv")


def test_cli_simulate_reads_the_headings_of_the_init_file(tmp_path, capsys):
    init = _init_file(tmp_path / "init.csv")
    out = tmp_path / "run"
    args = ["simulate", "--formation", "paper-triangle", "--init", str(init), "--steps", "10"]
    assert main([*args, "--vehicle", "unicycle", "--output-dir", str(out), "--no-figures"]) == 0
    t = nf.Trajectory.load(out / "trajectory.npz")
    np.testing.assert_allclose(t.headings[0], wrap_angle(H))
    # the run's scenario.yaml holds the headings (inline rows ending in the heading): same bits again
    init.unlink()
    again = tmp_path / "again"
    assert main(["simulate", "--scenario", str(out / "scenario.yaml"), "--output-dir", str(again)]) == 0
    u = nf.Trajectory.load(again / "trajectory.npz")
    np.testing.assert_array_equal(u.positions, t.positions)
    np.testing.assert_array_equal(u.headings, t.headings)
    init = _init_file(tmp_path / "init.csv")
    assert main([*args, "--output-dir", str(tmp_path / "si"), "--no-figures"]) == 2
    assert "needs a vehicle with headings" in capsys.readouterr().err
    assert not (tmp_path / "si").exists()


def test_a_sweep_starts_every_trial_with_the_headings():
    spec = SweepSpec(
        methods=["gradient-squared"],
        formations=["paper-triangle"],
        trials=2,
        n_steps=5,
        initial_headings=list(H),
        grid={"vehicle": "unicycle"},
    )
    assert spec.to_dict()["initial_headings"] == list(H)
    assert SweepSpec.from_dict(spec.to_dict()) == spec
    rows = run_trials(spec, 0, [0, 1])
    assert len(rows) == 2
    plain = spec.replace(initial_headings=())
    assert run_trials(plain, 0, [0, 1])["final_max_error"].tolist() != rows["final_max_error"].tolist()
    with pytest.raises(nf.InputError, match="needs vehicle: unicycle"):
        SweepSpec(methods=["gradient-squared"], formations=["paper-triangle"], initial_headings=list(H))
    with pytest.raises(nf.InputError, match="has 6 headings; formation 'polygon-4' has 4 robots"):
        SweepSpec(
            methods=["gradient-squared"],
            formations=["polygon-4"],
            initial_headings=list(H),
            grid={"vehicle": "unicycle"},
        )
