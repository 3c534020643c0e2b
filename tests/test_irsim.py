"""The IR-SIM backend: IR-SIM's omni robots, driven by newtonform, follow newtonform's own run.

IR-SIM integrates an omni robot as ``p + R(theta) v dt`` with ``v`` the commanded body-frame
velocity; the backend commands ``v = R(theta)^T (waypoint - p) / dt``. Without clipping the
robot lands on its waypoint except for rounding: ``(d / dt) dt`` and the rotation there and
back each cost a few units in the last place of the coordinates. Per step that is below
``4 eps max|x|``; the tolerance is that bound times the number of steps (no amplification is
assumed beyond linear growth; the runs measured here stay near ``1e-15``).
"""

import importlib.util

import numpy as np
import pytest

import newtonform as nf
from newtonform.backends import irsim as backend

if importlib.util.find_spec("irsim") is None or importlib.util.find_spec("pyrvo") is None:
    # not importorskip: importing IR-SIM here would switch matplotlib's backend for the session
    pytest.skip("needs the 'irsim' extra (ir-sim, pyrvo)", allow_module_level=True)

TRI = nf.get_formation("paper-triangle")
EPS = np.finfo(float).eps


def _tolerance(traj, n_steps):
    return n_steps * 4 * EPS * float(np.abs(traj.positions).max())


@pytest.mark.parametrize(
    ("mode", "headings"),
    [("actions", None), ("behavior", None), ("actions", "random")],
    ids=["actions", "group-behavior", "rotated-bodies"],
)
def test_omni_robots_follow_newtonforms_own_trajectory(mode, headings, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # IR-SIM must write nothing, wherever it runs
    x0 = nf.random_initial_positions(TRI, rng=0)
    n_steps = 200
    th = None if headings is None else np.random.default_rng(1).uniform(-np.pi, np.pi, 6)
    kw = dict(step_rule="adaptive", weighting="error")
    ref = nf.simulate(TRI, x0, n_steps=n_steps, **kw)
    run = backend.run_irsim(TRI, initial_positions=x0, n_steps=n_steps, mode=mode, headings=th, **kw)
    assert run.positions.shape == ref.positions.shape
    assert run.meta["n_clipped"] == 0 and run.meta["backend"] == "irsim"
    np.testing.assert_allclose(run.positions, ref.positions, rtol=0, atol=_tolerance(ref, n_steps))
    np.testing.assert_allclose(run.max_error, ref.max_error, rtol=0, atol=2 * _tolerance(ref, n_steps))
    assert list(tmp_path.iterdir()) == []


def test_a_world_file_and_clipped_velocities(tmp_path):
    x0 = nf.random_initial_positions(TRI, rng=2)
    world = tmp_path / "world.yaml"
    # robots slower than the law asks (0.05 m/s < 0.01 / 0.1 s): clipped, they lag behind
    world.write_text(backend.world_yaml(x0 + 1.0, max_speed=0.05), encoding="utf-8")
    run = backend.run_irsim(TRI, world, initial_positions=x0, n_steps=100, step_size=0.01)
    np.testing.assert_array_equal(run.positions[0], x0)  # moved to the starts given
    assert run.meta["n_clipped"] > 0
    moves = np.abs(np.diff(run.positions, axis=0))
    assert moves.max() <= 0.05 * 0.1 * (1 + 1e-9)  # each body component at most vel_max dt
    ref = nf.simulate(TRI, x0, n_steps=100)
    assert run.path_length.sum() < ref.path_length.sum()


def test_stop_when_converged_and_the_world_text():
    text = backend.world_yaml(TRI.template + 0.5, step_time=0.05, robot_radius=0.3, max_speed=2.0)
    import yaml

    w = yaml.safe_load(text)
    assert w["world"]["step_time"] == 0.05 and w["world"]["collision_mode"] == "unobstructed"
    r = w["robot"][0]
    assert r["number"] == 6 and r["kinematics"]["name"] == "omni" and r["shape"]["radius"] == 0.3
    np.testing.assert_allclose(np.array(r["state"])[:, :2], TRI.template + 0.5)
    run = backend.run_irsim(TRI, initial_positions=TRI.template, n_steps=50, stop_when_converged=True)
    assert run.n_steps == 0 and run.converged  # already in formation: no step taken


def test_irsims_orca_reaches_its_goals():
    x0 = nf.random_initial_positions(TRI, rng=3)
    goals = nf.metrics.fit_template(x0, TRI.template)
    run = backend.run_orca(TRI, x0, goals, n_steps=600, max_speed=0.2, stop_when_converged=True)
    assert run.method == "irsim-orca"
    # IR-SIM's ORCA stops within 0.1 m of each goal: pair errors below 0.2 plus one step
    assert run.max_error[-1] <= 0.2 + 0.2 * 0.1
    end = run.positions[-1]
    assert np.linalg.norm(end - goals, axis=1).max() <= 0.1 + 0.2 * 0.1
    assert np.abs(np.diff(run.positions, axis=0)).max() <= 0.2 * 0.1 * (1 + 1e-9)


def test_bad_input_is_refused():
    with pytest.raises(nf.InputError, match="formation has 6"):
        backend.run_irsim(TRI, backend.world_yaml(np.zeros((3, 2)) + np.arange(3)[:, None]), n_steps=1)
    with pytest.raises(nf.InputError, match="mode"):
        backend.run_irsim(TRI, initial_positions=TRI.template, n_steps=1, mode="teleport")
    with pytest.raises(nf.InputError, match="does not exist"):
        backend.run_irsim(TRI, "no-such-world.yaml", n_steps=1)
    with pytest.raises(nf.InputError, match="world file or initial_positions"):
        backend.run_irsim(TRI, n_steps=1)
    with pytest.raises(nf.InputError, match="initial_positions"):
        backend.world_yaml(np.zeros((6, 3)))
    x = TRI.template
    with pytest.raises(nf.InputError, match="group behaviour"):
        backend.run_irsim(TRI, backend.world_yaml(x), n_steps=1, mode="behavior")
    no_formation = backend.world_yaml(x, group_behavior={"name": "newtonform"})
    with pytest.raises(nf.InputError, match="needs 'formation'"):
        backend.run_irsim(TRI, no_formation, n_steps=1, mode="behavior")
    wrong = backend.world_yaml(x, group_behavior={"name": "newtonform", "formation": "paper-parallelogram"})
    with pytest.raises(nf.InputError, match="drives formation 'paper-parallelogram'"):
        backend.run_irsim(TRI, wrong, n_steps=1, mode="behavior")


def test_importing_the_backend_leaves_matplotlib_alone():
    import subprocess
    import sys

    code = (
        "import matplotlib; matplotlib.use('pdf')\n"
        "from newtonform.backends.irsim import import_irsim\n"
        "import_irsim()\n"
        "print(matplotlib.get_backend())\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines() == ["pdf"]  # nothing printed, the backend kept


def test_a_pure_yaml_world_selects_the_newtonform_group_behavior(tmp_path):
    x0 = nf.random_initial_positions(TRI, rng=4)
    behavior = {
        "name": "newtonform",
        "formation": "paper-triangle",
        "step_size": 0.02,
        "step_rule": "adaptive",
    }
    world = tmp_path / "world.yaml"
    world.write_text(backend.world_yaml(x0, max_speed=0.5, group_behavior=behavior), encoding="utf-8")
    run = backend.run_irsim(TRI, world, n_steps=80, mode="behavior")
    ref = nf.simulate(TRI, x0, n_steps=80, step_size=0.02, step_rule="adaptive")
    np.testing.assert_allclose(run.positions, ref.positions, rtol=0, atol=_tolerance(ref, 80))
    assert run.params["step_rule"] == "adaptive"


def test_orca_comparison_example_runs():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "irsim_orca_comparison.py"
    spec = importlib.util.spec_from_file_location("irsim_orca_comparison", path)
    ex = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ex)
    rows = ex.compare(n_starts=2, n_steps=40, seed=1)
    assert [len(r) for r in rows.values()] == [2, 2]
    s = ex.summary(rows["orca"])
    assert s["starts"] == 2 and 0 <= s["success_0.2"] <= 1
    # 40 steps at 0.1 m/s: no robot travels more than 0.4 m (ORCA) or 40 lambda (newtonform)
    assert max(r["path_length"] for r in rows["orca"]) <= 6 * 0.4 * (1 + 1e-9)
    assert max(r["path_length"] for r in rows["newtonform"]) <= 6 * 40 * 0.01 * (1 + 1e-9)


@pytest.mark.parametrize("mode", ["actions", "behavior"])
def test_diff_robots_move_their_look_ahead_points_to_the_waypoints(mode):
    # IR-SIM's diff step is Euler: p += v e(theta) dt, theta += omega dt. The look-ahead
    # point p + l e(theta) then misses p~ + u dt by l |e^(i a) - 1 - i a| <= l a^2 / 2 with
    # a = omega dt <= |u| dt / l <= lambda / l: at most lambda^2 / (2 l) per step.
    from newtonform.laws import make_law

    x0 = nf.random_initial_positions(TRI, rng=5)
    th = np.random.default_rng(6).uniform(-np.pi, np.pi, 6)
    look = 0.1
    run = backend.run_irsim(
        TRI,
        initial_positions=x0,
        n_steps=120,
        step_size=0.02,
        kinematics="diff",
        headings=th,
        look_ahead=look,
        mode=mode,
    )
    assert run.meta["n_clipped"] == 0
    np.testing.assert_allclose(run.positions[0], x0, rtol=0, atol=1e-12)
    law = make_law("newton-pairwise", TRI)
    x, lam = run.positions, run.step_sizes
    want = x[:-1] + law.step(x[:-1], lam[:-1]).displacement
    miss = np.linalg.norm(x[1:] - want, axis=-1)
    bound = lam[:-1] ** 2 / (2 * look)
    assert (miss <= bound * (1 + 1e-6) + 1e-12).all()
    assert miss.max() > 1e-6  # the unicycle is not a single integrator: the bound is not empty


def test_the_code_and_world_of_docs_backends_run(tmp_path, monkeypatch):
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "backends.md").read_text(encoding="utf-8")
    text = text.split("\n## MuJoCo")[0]  # the streaming API and IR-SIM; tests/test_mujoco.py runs the rest
    monkeypatch.chdir(tmp_path)
    for code in re.findall(r"```python\n(.*?)```", text, re.S):
        code = code.replace("n_steps=1400", "n_steps=100").replace("ctrl.k < 2000", "ctrl.k < 100")
        exec(compile(code, "docs/backends.md", "exec"), {})
    (world,) = re.findall(r"```yaml\n(.*?)```", text, re.S)
    (tmp_path / "world.yaml").write_text(world, encoding="utf-8")
    run = backend.run_irsim(TRI, "world.yaml", n_steps=100, mode="behavior")
    ref = nf.simulate(TRI, run.positions[0], n_steps=100, step_rule="adaptive")
    np.testing.assert_allclose(run.positions, ref.positions, rtol=0, atol=_tolerance(ref, 100))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["world.yaml"]
