"""The MuJoCo backend: servoed planar robots against their kinematic models, contacts, formations.

References are independent of MuJoCo: the first-order servo recurrence under an implicit
step (written out here), the unicycle's circle of radius v / omega, the formation's desired
distances, and the single-integrator engine :func:`newtonform.simulate`.
"""

import importlib.util
import subprocess
import sys

import numpy as np
import pytest

import newtonform as nf
from newtonform.exceptions import InputError
from newtonform.world import World

H = 0.01  # the default physics step
TAU = 0.02  # the default servo time constant


@pytest.fixture(scope="module")
def mj():
    if importlib.util.find_spec("mujoco") is None:
        pytest.importorskip("mujoco")
    from newtonform.backends.mujoco import import_mujoco

    return import_mujoco()  # before any plain "import mujoco": it picks EGL for offscreen frames


def _lagged(u, n, h=H, tau=TAU):
    """Position after n implicit steps of m dv/dt = kv (u - v) from rest (tau = m / kv)."""
    v = x = 0.0
    for _ in range(n):
        v = (tau * v + h * u) / (tau + h)  # (m + h kv) v' = m v + h kv u
        x += h * v
    return x


def test_servo_lag_is_the_gap_of_the_implicit_servo_recurrence():
    from newtonform.backends.mujoco import servo_lag

    for u, n in [(0.1, 1), (0.1, 10), (-0.3, 50), (1.0, 400)]:
        assert servo_lag(u, n) == pytest.approx(u * n * H - _lagged(u, n), rel=1e-9)
    assert servo_lag(0.5, 10_000) == pytest.approx(0.5 * TAU)


def test_model_xml_compiles_to_three_joints_and_three_servos_per_robot(mj):
    from newtonform.backends.mujoco import model_xml

    w = World.from_dict(
        {
            "dim": 2,
            "obstacles": [
                {"type": "circle", "center": [5, 5], "radius": 1},
                {"type": "polygon", "vertices": [[8, 0], [9, 0], [8.5, 1]]},
                {"type": "box", "min": [0, 8], "max": [1, 9]},
            ],
        }
    )
    for base in ("holonomic", "unicycle"):
        m = mj.MjModel.from_xml_string(
            model_xml(np.zeros((4, 2)) + np.arange(4)[:, None], robot_radius=0.2, base=base, world=w)
        )
        assert (m.njnt, m.nu, m.nbody) == (12, 12, 5)
        assert np.allclose(m.opt.gravity, 0.0)
        names = [mj.mj_id2name(m, mj.mjtObj.mjOBJ_GEOM, g) for g in range(m.ngeom)]
        assert {"obstacle0", "obstacle1", "obstacle2", "geom3"} <= set(names)
        assert m.body_mass[1] == pytest.approx(1.0)


def test_a_holonomic_robot_under_a_constant_command_is_the_lagged_kinematic_model(mj):
    from newtonform.backends.mujoco import MujocoScene

    # a heading does not turn the slides: they are the world axes
    s = MujocoScene(np.array([[0.0, 0.0], [5.0, 5.0]]), robot_radius=0.25, headings=[1.0, -2.0])
    u = np.array([[0.1, 0.0], [0.05, -0.2]])
    s.command_velocities(u)
    s.step(60)
    expected = np.array([[0.0, 0.0], [5.0, 5.0]]) + np.vectorize(_lagged)(u, 60)
    assert np.allclose(s.positions, expected, atol=1e-10)
    gap = np.abs(u * 60 * H + [[0, 0], [5, 5]] - s.positions)
    assert np.all(gap <= np.abs(u) * TAU + 1e-12) and gap.max() > 0.9 * 0.2 * TAU
    assert np.allclose(s.headings, [1.0, -2.0], atol=1e-12)


def test_a_unicycle_under_constant_commands_drives_the_circle_of_radius_v_over_omega(mj):
    from newtonform.backends.mujoco import MujocoScene, servo_lag

    v, omega = 0.2, 1.0
    s = MujocoScene(np.zeros((1, 2)), robot_radius=0.25, base="unicycle")
    s.command_unicycle([v], [omega])
    pts = []
    for _ in range(1300):  # two turns
        s.step(1)
        pts.append(s.positions[0])
    # the hinge is a lone first-order servo: heading = omega t minus its lag, exactly
    assert s.headings[0] == pytest.approx(omega * 1300 * H - float(servo_lag(omega, 1300)), abs=1e-9)
    p = np.array(pts)[100:]  # after 50 servo time constants
    a = np.c_[2 * p, np.ones(len(p))]
    cx, cy, c = np.linalg.lstsq(a, (p**2).sum(axis=1), rcond=None)[0]
    radius = np.sqrt(c + cx * cx + cy * cy)
    # slip and time discretisation change the radius by less than one physics step of arc
    assert abs(radius - v / omega) < v * H
    assert np.ptp(np.hypot(p[:, 0] - cx, p[:, 1] - cy)) < v * H
    # the centre is where the kinematic unicycle's is, to within the servo's trail v tau
    assert np.hypot(cx, cy - v / omega) < v * TAU


def test_contacts_keep_robots_from_passing_through_each_other_and_the_obstacles(mj):
    from newtonform.backends.mujoco import MujocoScene

    r = 0.25
    s = MujocoScene(np.array([[0.0, 0.0], [1.0, 0.0]]), robot_radius=r)
    s.command_velocities(np.array([[0.5, 0.0], [-0.5, 0.0]]))  # kinematically they swap places
    gaps = []
    for _ in range(200):
        s.step(1)
        gaps.append(np.linalg.norm(s.positions[1] - s.positions[0]) - 2 * r)
    assert s.n_robot_contacts > 0
    assert min(gaps) > -0.02 * r and s.max_penetration < 0.02 * r
    assert s.positions[0, 0] < s.positions[1, 0]  # still in order

    w = World.from_dict(
        {
            "dim": 2,
            "obstacles": [
                {"type": "box", "min": [1, -1], "max": [2, 1]},
                {"type": "polygon", "vertices": [[0, 3], [1, 3], [0.5, 4]]},
                {"type": "circle", "center": [-2, 0], "radius": 0.5},
            ],
        }
    )
    s = MujocoScene(np.array([[0.0, 0.0], [0.5, 2.0], [-1.0, 0.0]]), robot_radius=r, world=w)
    s.command_velocities(np.array([[0.3, 0.0], [0.0, 0.3], [-0.3, 0.0]]))
    worst = np.inf
    for _ in range(500):  # 5 s at 0.3 m/s: 1.5 m into each obstacle if nothing stopped them
        s.step(1)
        worst = min(worst, float((w.clearance(s.positions) - r).min()))
    assert s.n_obstacle_contacts > 0 and s.n_robot_contacts == 0
    assert worst > -0.02 * r and s.max_penetration < 0.02 * r
    assert np.all(w.clearance(s.positions) - r < 0.01)  # each robot is pressed against its obstacle


def test_the_triangle_forms_under_the_newton_law(mj, tmp_path):
    from newtonform.backends.mujoco import MujocoTrajectory, run_mujoco

    f = nf.get_formation("paper-triangle")
    x0 = nf.random_initial_positions(f, rng=0, robot_radius=0.25)
    tr = run_mujoco(f, x0, n_steps=1000, step_rule="adaptive")
    assert isinstance(tr, MujocoTrajectory) and tr.status == "converged", tr.message
    d = np.linalg.norm(tr.final_positions[:, None] - tr.final_positions[None], axis=-1)
    assert np.abs(d - np.asarray(f.distances)).max() < tr.tolerance
    assert tr.positions.shape == (1001, 6, 2) and tr.headings.shape == (1001, 6)
    assert tr.params["method"] == "newton-pairwise" and tr.params["base"] == "holonomic"
    m = nf.metrics.trajectory_metrics(tr)  # the existing metrics take it
    assert m["converged"] and m["shape_error"] < tr.tolerance
    back = nf.Trajectory.load(tr.save(tmp_path / "run.npz"))  # saved as a plain Trajectory
    assert np.array_equal(back.positions, tr.positions) and back.status == "converged"
    assert tr.summary()["backend"] == "mujoco" and "Trajectory(" in repr(tr)


def test_a_holonomic_run_is_the_single_integrator_run_within_the_servo_lag(mj):
    from newtonform.backends.mujoco import DEFAULT_CONTROL_PERIOD, run_mujoco, servo_lag

    f = nf.get_formation("paper-triangle")
    x0 = nf.random_initial_positions(f, rng=1, robot_radius=0.25)
    n, lam = 300, 0.01
    ref = nf.simulate(f, x0, n_steps=n, step_size=lam, step_rule="adaptive")
    assert ref.min_distance > 1.0  # no contact on the way
    # driving the stopping points: exactly the single integrator, the centres trail by tau |u|
    tr = run_mujoco(f, x0, n_steps=n, step_size=lam, step_rule="adaptive", compensate_lag=True)
    assert tr.n_robot_contacts == 0
    assert np.abs(tr.control_points - ref.positions).max() < 1e-9
    lag = lam / DEFAULT_CONTROL_PERIOD * TAU
    dev = np.linalg.norm(tr.positions - ref.positions, axis=-1)
    assert dev.max() <= lag + 1e-9 and dev.max() > 0.9 * lag
    # driving the centres: after one step each robot is one servo lag short of its waypoint
    tr = run_mujoco(f, x0, n_steps=n, step_size=lam, step_rule="adaptive")
    step = np.linalg.norm(ref.positions[1] - x0, axis=-1)
    short = step - np.linalg.norm(tr.positions[1] - x0, axis=-1)
    assert np.allclose(short, servo_lag(step / DEFAULT_CONTROL_PERIOD, 10), atol=1e-12)
    assert np.linalg.norm(tr.positions - ref.positions, axis=-1)[:50].max() < 3 * lag


def test_unicycles_drive_their_look_ahead_points_into_the_triangle(mj):
    from newtonform.backends.mujoco import run_mujoco

    f = nf.get_formation("paper-triangle")
    x0 = nf.random_initial_positions(f, rng=0, robot_radius=0.25)
    tr = run_mujoco(f, x0, n_steps=1000, step_rule="adaptive", base="unicycle")
    ell = tr.params["look_ahead"]
    assert ell == 0.5 and tr.control_max_error[-1] < tr.tolerance
    ahead = tr.positions + ell * np.stack([np.cos(tr.headings), np.sin(tr.headings)], axis=-1)
    assert np.allclose(ahead, tr.control_points, atol=1e-12)
    assert tr.final_max_error <= tr.control_max_error[-1] + 2 * ell
    law = tr.driven()  # the look-ahead points as a Trajectory: the law's own status
    assert law.status == "converged" and np.array_equal(law.positions, tr.control_points)
    assert law.final_max_error == pytest.approx(np.abs(law.final_errors[np.triu(f.adjacency)]).max())


def test_the_pipelines_safety_filter_keeps_the_bodies_out_of_contact(mj):
    from newtonform.backends.mujoco import run_mujoco

    f = nf.get_formation("paper-triangle")
    x0 = nf.random_initial_positions(f, rng=10, robot_radius=0.25)
    bare = run_mujoco(f, x0, n_steps=200, step_rule="adaptive")
    assert bare.n_robot_contacts > 0 and bare.min_clearance < 0  # the law alone drives them together
    safe = run_mujoco(f, x0, n_steps=200, step_rule="adaptive", safety="cbf")
    assert safe.params["safety"] == "cbf" and safe.params["robot_radius"] == 0.25
    assert safe.n_robot_contacts == 0 and safe.min_clearance > 0


def test_a_custom_controller_is_called_with_the_measured_points(mj):
    from newtonform.backends.mujoco import run_mujoco

    f = nf.get_formation("paper-triangle")
    x0 = f.template + 0.0
    seen = []

    def hold(p):
        seen.append(p)
        return p + [0.01, 0.0]  # the whole formation drifts in +x

    tr = run_mujoco(f, x0, n_steps=20, controller=hold)
    assert len(seen) == 20 and np.allclose(seen[0], x0)
    assert tr.max_error.max() < 1e-9 and tr.method == "controller"
    assert np.allclose(tr.final_positions[:, 0] - x0[:, 0], 20 * 0.01 - 0.1 * TAU, atol=1e-3)


def test_the_animation_draws_a_mujoco_run_with_headings(mj, tmp_path):
    from newtonform.animation import save_animation
    from newtonform.backends.mujoco import run_mujoco

    f = nf.get_formation("paper-triangle")
    tr = run_mujoco(f, nf.random_initial_positions(f, rng=0, robot_radius=0.25), n_steps=10, base="unicycle")
    out = save_animation(tr, tmp_path / "run.gif", max_frames=3)
    assert out.stat().st_size > 0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"formation": "tetrahedron"}, "planar"),
        ({"base": "tracked"}, "'base'"),
        ({"control_period": 0.105}, "whole number"),
        ({"compensate_lag": True, "base": "unicycle"}, "holonomic"),
        ({"world": World.from_dict({"dim": 3, "obstacles": []})}, "3-D"),
        ({"controller": lambda p: p, "weighting": "sum"}, "default controller"),
        ({"robot_radius": -1.0}, "robot_radius"),
        ({"vehicle": "single-integrator"}, "vehicles"),
        ({"controller": object()}, "step"),
    ],
)
def test_bad_input_is_refused_with_a_message(mj, kwargs, match):
    from newtonform.backends.mujoco import run_mujoco

    name = kwargs.pop("formation", "paper-triangle")
    f = nf.get_formation(name)
    x0 = np.random.default_rng(0).uniform(0, 10, (f.n_robots, f.dim))
    with pytest.raises(InputError, match=match):
        run_mujoco(f, x0, n_steps=2, **kwargs)


def test_a_scene_refuses_the_other_bases_commands_and_bad_models(mj):
    from newtonform.backends.mujoco import MujocoScene, model_xml

    s = MujocoScene(np.zeros((1, 2)), robot_radius=0.2)
    with pytest.raises(InputError, match="unicycles"):
        s.command_unicycle([0.1], [0.0])
    u = MujocoScene(np.zeros((1, 2)), robot_radius=0.2, base="unicycle")
    with pytest.raises(InputError, match="holonomic"):
        u.command_velocities(np.zeros((1, 2)))
    with pytest.raises(InputError, match="headings"):
        model_xml(np.zeros((2, 2)), robot_radius=0.2, headings=[0.0])
    with pytest.raises(InputError, match="planar"):
        model_xml(np.zeros((2, 3)), robot_radius=0.2)


def test_the_missing_extra_is_named(monkeypatch):
    from newtonform.animation import MissingDependencyError
    from newtonform.backends import mujoco as backend

    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(MissingDependencyError, match=r"newtonform\[mujoco\]"):
        backend.import_mujoco()


def test_offscreen_frames_render_and_save(mj, tmp_path):
    from newtonform.animation import save_images
    from newtonform.backends.mujoco import run_mujoco
    from newtonform.backends.mujoco_render import offscreen_available, render_frames

    ok, why = offscreen_available()
    if not ok:
        pytest.skip(why)
    f = nf.get_formation("paper-triangle")
    tr = run_mujoco(f, nf.random_initial_positions(f, rng=0, robot_radius=0.25), n_steps=40)
    frames = render_frames(tr, width=64, height=48, max_frames=3)
    assert len(frames) == 3 and frames[0].shape == (48, 64, 3) and frames[0].dtype == np.uint8
    assert frames[0].std() > 0 and not np.array_equal(frames[0], frames[-1])  # robots, and they moved
    from PIL import Image

    gif = save_images(frames, tmp_path / "run.gif", fps=5)
    with Image.open(gif) as im:
        assert im.n_frames == 3 and im.size == (64, 48)


def test_without_gl_offscreen_is_reported_unavailable(mj):
    code = (
        "from newtonform.backends.mujoco_render import offscreen_available, render_frames\n"
        "ok, why = offscreen_available()\nprint(ok, 'MUJOCO_GL=disable' in why)"
    )
    env = {**__import__("os").environ, "MUJOCO_GL": "disable"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.split() == ["False", "True"]


def test_the_crossing_example_starts_without_contacts(mj):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "mujoco_crossing.py"
    spec = importlib.util.spec_from_file_location("mujoco_crossing", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    tr = mod.run(60, base="unicycle")
    assert tr.params["safety"] == "cbf" and tr.n_robot_contacts == 0 and tr.n_obstacle_contacts == 0
    assert tr.driven().final_max_error < 0.05  # it starts in shape and keeps it


def test_the_code_of_docs_backends_mujoco_section_runs(mj, tmp_path, monkeypatch):
    # the blocks run in order in one namespace, as a reader would run them (shortened)
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "backends.md").read_text(encoding="utf-8")
    section = text.split("\n## MuJoCo", 1)[1]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert blocks
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for code in blocks:
        code = code.replace("n_steps=1000", "n_steps=50").replace("max_frames=100", "max_frames=2")
        exec(compile(code, "docs/backends.md", "exec"), namespace)
    assert namespace["traj"].positions.shape == (51, 6, 2)


# -- the floor, the frames, the filter's counters, the command line ---------------------
FIELD = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples" / "obstacle-field"


def _field_box():
    """The bounding box of the obstacle field, from its YAML by the shapes' own formulas."""
    import yaml

    pts = []
    for o in yaml.safe_load((FIELD / "world.yaml").read_text())["obstacles"]:
        if o["type"] == "circle":
            c, r = np.array(o["center"], dtype=float), float(o["radius"])
            pts += [c - r, c + r]
        elif o["type"] == "box":
            pts += [np.array(o["min"], dtype=float), np.array(o["max"], dtype=float)]
        else:
            pts += [np.array(v, dtype=float) for v in o["vertices"]]
    return np.min(pts, axis=0), np.max(pts, axis=0)


def _floor(mj, model):
    g = mj.mj_name2id(model, mj.mjtObj.mjOBJ_GEOM, "floor")
    return model.geom_pos[g, :2] - model.geom_size[g, :2], model.geom_pos[g, :2] + model.geom_size[g, :2]


def test_the_floor_covers_the_start_the_obstacle_field_and_the_reference_path(mj):
    from newtonform.backends.mujoco import run_mujoco

    lo, hi = _field_box()
    assert lo[0] > 10 and hi[0] > 24  # the field lies far right of the start
    f = nf.get_formation("paper-triangle")
    x0 = f.template - f.template.mean(axis=0) + [2.0, 5.0]
    # 4 steps along a path laid out at 3 units per step (the step size too, since a reference
    # may not outrun the robots): its points end at x = 2 + 12 = 14
    kw = dict(n_steps=4, robot_radius=0.4, safety="cbf", world=str(FIELD / "world.yaml"), step_size=3.0)
    tr = run_mujoco(f, x0, path=str(FIELD / "path.yaml"), formation_speed=3.0, **kw)
    flo, fhi = _floor(mj, tr.scene.model)
    assert np.all(flo <= np.minimum(lo, x0.min(axis=0))) and np.all(fhi >= np.maximum(hi, x0.max(axis=0)))
    reach = np.linalg.norm(x0 - x0.mean(axis=0), axis=1).max()
    assert fhi[0] >= 14.0 + reach  # the formation around the path's last point
    # without a world or a path: the start alone, with a margin of a few radii
    bare = run_mujoco(f, x0, n_steps=1, robot_radius=0.4)
    flo, fhi = _floor(mj, bare.scene.model)
    assert np.all(flo < x0.min(axis=0) - 0.4) and np.all(fhi > x0.max(axis=0) + 0.4) and fhi[0] < 10


def test_frames_show_floor_everywhere_every_obstacle_and_a_step_counter(mj):
    from newtonform.animation import frame_indices
    from newtonform.backends.mujoco import run_mujoco
    from newtonform.backends.mujoco_render import draw_counter, offscreen_available, render_frames

    ok, why = offscreen_available()
    if not ok:
        pytest.skip(why)
    f = nf.get_formation("paper-triangle")
    x0 = f.template - f.template.mean(axis=0) + [2.0, 5.0]
    tr = run_mujoco(f, x0, n_steps=6, robot_radius=0.4, world=str(FIELD / "world.yaml"))
    plain = render_frames(tr, width=160, max_frames=3, counter=False)
    lo, hi = _field_box()
    # the view holds the start (x = -1) and the field (to x = 25): a frame about 2.4 times wider than tall
    assert plain[0].shape[1] == 160 and 50 <= plain[0].shape[0] <= 80
    for im in plain:
        assert (im.max(axis=2) < 40).mean() < 0.01  # no black background: floor, robots, obstacles
    right = plain[0][:, int(0.75 * 160) :]  # the box at x 23.5..25 and the triangle: grey, not floor
    assert (np.abs(right.astype(int) - right[0, -1].astype(int)).sum(axis=2) > 60).any()
    framed = render_frames(tr, width=160, max_frames=3)
    steps = tr.steps[frame_indices(len(tr.steps), 3)]
    for im, bare, k in zip(framed, plain, steps, strict=True):
        assert np.array_equal(im, draw_counter(bare, f"step {k} / 6"))
    box = framed[0] != plain[0]
    rows, cols = np.nonzero(box.any(axis=2))
    assert rows.max() < 0.5 * box.shape[0] and cols.max() < 0.5 * box.shape[1]  # a box at the top left
    a, b = (draw_counter(np.full((40, 96, 3), 200, np.uint8), f"step {k} / 6") for k in (1, 2))
    assert not np.array_equal(a, b)  # the number is drawn


def _safe_run(mj_run, **kw):
    f = nf.get_formation("paper-triangle")
    x0 = nf.random_initial_positions(f, rng=10, robot_radius=0.25)
    return f, x0, mj_run(f, x0, n_steps=120, safety="cbf", robot_radius=0.25, **kw)


def test_the_filter_counters_are_the_steps_where_the_filter_changed_the_laws_move(mj):
    from newtonform.backends.mujoco import run_mujoco
    from newtonform.stream import FormationController

    f, x0, tr = _safe_run(run_mujoco)
    # replay the driven points through the law alone and through the law with the filter
    both = [FormationController(f, record=False, robot_radius=0.25, safety=s) for s in ("cbf", "none")]
    changed = []
    for p in tr.control_points[:-1]:
        filtered, nominal = (c.step(p) for c in both)
        changed.append(np.abs(filtered - nominal).max() > 1e-9 * 0.01)
    changed = np.array(changed)
    assert changed.sum() > 0  # the law alone drives these robots into each other
    assert tr.n_filter_active == changed.sum() and tr.last_filter_step == np.flatnonzero(changed)[-1]
    assert tr.summary()["n_filter_active"] == changed.sum()
    assert tr.driven().n_filter_active == tr.n_filter_active
    # the controller counts as simulate does, fed its own waypoints
    ctrl = FormationController(f, record=False, robot_radius=0.25, safety="cbf")
    x = x0
    for _ in range(120):
        x = ctrl.step(x)
    ref = nf.simulate(f, x0, n_steps=120, safety="cbf", robot_radius=0.25)
    assert ref.n_filter_active > 0
    assert (ctrl.n_filter_stops, ctrl.n_filter_active, ctrl.last_filter_step) == (
        ref.n_filter_stops,
        ref.n_filter_active,
        ref.last_filter_step,
    )
    assert run_mujoco(f, x0, n_steps=3, controller=lambda p: p).n_filter_active == 0  # no filter: none


def _yaw(quat):
    """Rotation about z of unit quaternions ``(w, x, y, z)`` of bodies turning in the plane."""
    return 2.0 * np.arctan2(quat[:, 3], quat[:, 0])


def test_simulate_backend_mujoco_writes_a_run_with_the_bodies_headings(mj, tmp_path, capsys):
    from newtonform.animation import FormationFrames, animation_figure, load_run
    from newtonform.backends.mujoco import run_mujoco
    from newtonform.cli import main

    f = nf.get_formation("paper-triangle")
    x0 = nf.random_initial_positions(f, rng=3, robot_radius=0.75)
    init = tmp_path / "x0.csv"
    from newtonform.io import write_positions_csv

    write_positions_csv(x0, init)
    out = tmp_path / "run"
    argv = ["simulate", "--backend", "mujoco", "--formation", "paper-triangle", "--steps", "15"]
    argv += ["--vehicle", "unicycle", "--initial-heading", "0.7", "--safety", "cbf", "--init", str(init)]
    assert main([*argv, "--no-figures", "--output-dir", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    run = load_run(out)
    api = run_mujoco(f, x0, n_steps=15, base="unicycle", headings=np.full(6, 0.7), safety="cbf")
    model, data = api.scene.model, api.scene.data
    mj.mj_kinematics(model, data)  # xquat of the final state (mj_step leaves those of the step's start)
    yaw = _yaw(data.xquat[1 : f.n_robots + 1])  # the bodies' orientation, from MuJoCo's own state
    assert run.headings.shape == (16, 6)
    assert np.allclose(np.angle(np.exp(1j * (run.headings[-1] - yaw))), 0.0, atol=1e-9)
    assert np.array_equal(run.positions, api.positions) and model.nbody == f.n_robots + 1
    summary = __import__("json").loads((out / "summary.json").read_text())
    assert summary["backend"] == "mujoco" and summary["base"] == "unicycle"
    assert summary["n_filter_active"] == api.n_filter_active == run.n_filter_active
    # what 'newtonform animate' draws: the headings as arrows, a title naming the base
    fig, ax = animation_figure()
    fr = FormationFrames(run, ax)
    fr.update(15)
    assert np.allclose(fr.arrows.U, 1.6 * fr.radius * np.cos(yaw)) and "MuJoCo unicycle" in ax.get_title()
    assert main(["animate", str(out), "--max-frames", "2", "--dpi", "20"]) == 0
    assert (out / "animation.gif").stat().st_size > 0


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--vehicle", "double-integrator"], "--vehicle: --backend mujoco"),
        (
            ["--vehicle", "unicycle", "--max-wheel-speed", "0.1"],
            "--max-wheel-speed: --backend mujoco does not take it",
        ),
        (["--record-every", "5"], "--record-every"),
        (["--look-ahead", "0.3"], "--look-ahead"),
    ],
)
def test_simulate_backend_mujoco_refuses_what_it_cannot_run(mj, tmp_path, capsys, extra, match):
    from newtonform.cli import main

    argv = ["simulate", "--backend", "mujoco", "--formation", "paper-triangle", "--steps", "2"]
    assert main([*argv, *extra, "--output-dir", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err and not (tmp_path / "o").exists()


def test_the_mujoco_flags_need_the_mujoco_backend_and_a_planar_formation(mj, tmp_path, capsys):
    from newtonform.cli import main

    base = ["simulate", "--steps", "2", "--output-dir", str(tmp_path / "o")]
    assert main([*base, "--formation", "paper-triangle", "--control-period", "0.2"]) == 2
    assert "--control-period is an option of --backend mujoco" in capsys.readouterr().err
    assert main([*base, "--formation", "tetrahedron", "--backend", "mujoco"]) == 2
    assert "planar" in capsys.readouterr().err and not (tmp_path / "o").exists()
