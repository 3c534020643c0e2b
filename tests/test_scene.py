"""Robot size, obstacles, the cbf safety stage, deadlocks and moving formations."""

import json
import subprocess
import sys

import numpy as np
import pytest

import newtonform as nf
from newtonform import metrics
from newtonform.cli import main
from newtonform.exceptions import FormationError, InputError
from newtonform.laws import LAWS
from newtonform.reference import ReferencePath, tracking_moves
from newtonform.safety import CbfFilter, filter_moves
from newtonform.safety.grid import neighbor_lists, neighbor_lists_brute, pair_cutoff
from newtonform.trajectory import classify_status
from newtonform.world import Box, Circle, World

TRI = nf.get_formation("paper-triangle")
LINE2 = nf.get_formation("line-2")  # two robots, desired distance 1


# ---------------------------------------------------------------------- robot radius
def test_formation_refuses_a_radius_above_half_a_desired_distance_naming_the_pair():
    assert TRI.with_robot_radius(1.5).robot_radius == 1.5  # d_min = 3: touching is allowed
    with pytest.raises(FormationError, match=r"robots 0 and 3 should be 3 apart.*at most 1\.5"):
        TRI.with_robot_radius(1.6)
    with pytest.raises(FormationError, match="robot_radius must be a finite number >= 0"):
        TRI.with_robot_radius(-0.1)


def test_formation_file_robot_radius_key(tmp_path):
    p = tmp_path / "f.yaml"
    p.write_text("points: [[0, 0], [1, 0], [0, 2]]\nrobot_radius: 0.25\n")
    assert nf.Formation.from_file(p).robot_radius == 0.25
    p.write_text("points: [[0, 0], [1, 0], [0, 2]]\nrobot_radius: 0.6\n")
    with pytest.raises(FormationError, match=r"key 'robot_radius'.*robots 0 and 1 should be 1 apart"):
        nf.Formation.from_file(p)


def test_radius_option_overrides_and_is_checked():
    x = TRI.template[None] + 10.0
    b = nf.simulate_batch(TRI, x, n_steps=2, robot_radius=0.5)
    assert b.formation.robot_radius == 0.5 and b.params["robot_radius"] == 0.5
    with pytest.raises(InputError, match="robots 0 and 3"):
        nf.simulate_batch(TRI, x, n_steps=2, robot_radius=2.0)


# ---------------------------------------------------------------------- collisions
def test_contact_counts_by_hand():
    x = np.array([[0.0, 0.0], [0.9, 0.0], [3.0, 0.0], [3.5, 0.0]])
    # pairs closer than 1: (0, 1) at 0.9 and (2, 3) at 0.5; (1, 2) at 2.1 is not
    assert metrics.contact_counts(x, 0.5) == 2
    i, j = metrics.contact_pairs(x, 0.5)
    assert list(zip(i, j, strict=True)) == [(0, 1), (2, 3)]
    assert metrics.contact_counts(x, 0.45) == 1  # 0.9 is exactly 2 r: touching is no contact


def test_collision_metrics_of_a_run_by_hand():
    # Two robots 0.5 apart that want to be 1 apart, lambda = 0.1: each moves 0.1 per step along
    # the line, so the distance is 0.5, 0.7, 0.9, 1.1 and then oscillates 0.9, 1.1, 0.9 (the
    # fixed step); with radius 0.5 the steps 0, 1, 2, 4 and 6 are contacts (distance < 1).
    x0 = np.array([[0.0, 0.0], [0.5, 0.0]])
    traj = nf.simulate(LINE2, x0, n_steps=6, step_size=0.1, robot_radius=0.5)
    d = np.linalg.norm(traj.positions[:, 0] - traj.positions[:, 1], axis=1)
    np.testing.assert_allclose(d, [0.5, 0.7, 0.9, 1.1, 0.9, 1.1, 0.9])
    assert traj.n_collisions == 5 and traj.n_colliding_pairs == 1 and traj.first_collision_step == 0
    assert traj.min_clearance == pytest.approx(-0.5)
    m = metrics.trajectory_metrics(traj)
    assert m["n_collisions"] == 5 and m["min_clearance"] == pytest.approx(-0.5)


def test_distinct_pairs_and_obstacle_contacts():
    # three robots, the pairs (0,1) and (1,2) in contact at step 0; robot 2 inside no obstacle
    f = nf.Formation.from_points([[0, 0], [2, 0], [4, 0]])
    x0 = np.array([[0.0, 0.0], [0.8, 0.0], [1.6, 0.0]])
    world = World(2, (Box(np.array([-5.0, 5.0]), np.array([5.0, 6.0])),))
    b = nf.simulate_batch(f, x0[None], n_steps=0, robot_radius=0.45, world=world)
    assert b.n_collisions[0] == 2 and b.n_colliding_pairs[0] == 2 and b.first_collision_step[0] == 0
    assert b.n_obstacle_collisions[0] == 0 and b.min_obstacle_clearance[0] == pytest.approx(5.0 - 0.45)


def test_large_formation_contacts_use_the_grid_and_agree():
    rng = np.random.default_rng(3)
    p = rng.uniform(0, 30, (500, 2))
    i, j = metrics.contact_pairs(p, 0.4)
    d = metrics.pair_distances(p)
    bi, bj = np.nonzero(np.triu(d < 0.8, 1))
    assert list(zip(i, j, strict=True)) == list(zip(bi, bj, strict=True))


# ---------------------------------------------------------------------- obstacles
WORLD = World(2, (Circle(np.array([5.0, 5.0]), 1.0), Box(np.array([0.0, 8.0]), np.array([2.0, 9.0]))))


def test_starts_inside_obstacles_are_refused_with_their_indices():
    x = TRI.template - TRI.template.mean(axis=0) + [20.0, 20.0]
    x[2] = [5.0, 5.2]
    x[4] = [1.0, 8.5]
    with pytest.raises(InputError, match=r"2 start position\(s\) overlap an obstacle.*robots 2, 4"):
        nf.simulate(TRI, x, n_steps=1, world=WORLD)
    batch = np.stack([x, x])
    with pytest.raises(InputError, match=r"trial 0: .*robots 2, 4"):
        nf.simulate_batch(TRI, batch, n_steps=1, world=WORLD)


def test_sampled_starts_are_outside_obstacles_and_apart():
    x = nf.random_initial_positions(TRI, n_trials=50, rng=1, world=WORLD, robot_radius=0.6)
    assert x.shape == (50, 6, 2)
    assert np.all(WORLD.clearance(x) >= 0.6)
    d = metrics.pair_distances(x)[:, *np.triu_indices(6, 1)]
    assert d.min() >= 1.2
    again = nf.random_initial_positions(TRI, n_trials=50, rng=1, world=WORLD, robot_radius=0.6)
    np.testing.assert_array_equal(x, again)
    # without radius and world: the plain uniform draws of before
    np.testing.assert_array_equal(
        nf.random_initial_positions(TRI, rng=4), np.random.default_rng(4).uniform(0, 10, (6, 2))
    )


def test_world_file_option(tmp_path):
    w = tmp_path / "w.yaml"
    w.write_text("dim: 2\nobstacles:\n  - {type: circle, center: [5, 5], radius: 1}\n")
    x = nf.random_initial_positions(TRI, n_trials=3, rng=0, world=str(w), robot_radius=0.3)
    b = nf.simulate_batch(TRI, x, n_steps=50, safety="cbf", world=str(w), robot_radius=0.3)
    assert b.params["world"] == str(w)
    assert np.all(b.n_obstacle_collisions == 0) and np.all(b.min_obstacle_clearance >= 0)


# ---------------------------------------------------------------------- the cbf stage
def test_cbf_is_registered_without_importing_numba():
    code = (
        "import sys; from newtonform.safety import SAFETY_FILTERS; "
        "from newtonform.pipeline import option_table; option_table(); "
        "assert 'cbf' in SAFETY_FILTERS; assert 'numba' not in sys.modules, 'numba imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_cbf_options_are_validated():
    assert CbfFilter(gamma=1.0, qp="robot").values["qp"] == "robot"
    with pytest.raises(InputError, match=r"The 'gamma' option of safety 'cbf' must be a number in \(0, "):
        CbfFilter(gamma=0.0)
    with pytest.raises(InputError, match="takes no option 'margin'"):
        nf.simulate(TRI, TRI.template, n_steps=1, margin=0.1)  # margin is cbf's, the default is none


@pytest.mark.parametrize("law", LAWS.names())
@pytest.mark.parametrize("qp", ["trial", "robot"])
def test_cbf_keeps_every_pair_apart_in_closed_loop(law, qp):
    r = 0.8
    x = nf.random_initial_positions(TRI, n_trials=8, rng=7, robot_radius=r, box=(0, 8))
    kw = {"step_rule": "adaptive"} if law.startswith("newton") else {}
    b = nf.simulate_batch(
        TRI, x, n_steps=300, method=law, safety="cbf", robot_radius=r, qp=qp, record_every=None, **kw
    )
    m = metrics.batch_metrics(b)
    assert np.all(m["n_collisions"] == 0), law
    assert np.all(m["min_clearance"] >= 0.0)
    assert m["n_filter_active"].sum() > 0  # the filter had work to do
    if qp == "trial":  # from safe starts the joint QP is always feasible (docs/safety.md)
        assert np.all(m["n_filter_stops"] == 0)
    # one QP per robot may stop a squeezed robot (its own QP fails): safe, and counted


def test_without_the_filter_the_same_starts_collide():
    r = 0.8
    x = nf.random_initial_positions(TRI, n_trials=8, rng=7, robot_radius=r, box=(0, 8))
    b = nf.simulate_batch(TRI, x, n_steps=300, method="consensus", robot_radius=r, record_every=None)
    assert b.n_collisions.sum() > 0 and np.all(b.n_filter_active == 0)


def test_infeasible_qp_stops_the_trial_with_stop_and_is_counted():
    # robots 0 and 3 coincide: no move can make their barrier row hold, the QP is infeasible
    x = TRI.template.copy() * 2.0
    x[3] = x[0]
    kw = dict(n_steps=5, safety="cbf", robot_radius=0.5)
    b = nf.simulate_batch(TRI, np.stack([x, TRI.template * 2.0]), infeasible="stop", **kw)
    assert b.n_filter_stops.tolist() == [5, 0] and b.n_filter_relaxed.tolist() == [0, 0]
    np.testing.assert_array_equal(b.final_positions[0], x)  # stopped every step
    assert b.n_collisions[0] == 6  # the coincident pair, steps 0..5


def test_overlapping_start_is_relaxed_and_separates():
    # robots 0 and 3 overlap deeply (0.05 apart, D_s = 1.001): at step size 0.01 the rows
    # cannot shrink the violation by the factor 1 - gamma: infeasible, relaxed, and they separate.
    x = TRI.template.copy() * 2.0
    x[3] = x[0] + np.array([0.05, 0.0])
    b = nf.simulate_batch(
        TRI, x[None], n_steps=20, step_size=0.01, safety="cbf", robot_radius=0.5, record_every=1
    )
    assert b.n_filter_stops.tolist() == [0]
    assert b.n_filter_relaxed[0] > 0
    d = np.linalg.norm(b.positions[0, :, 0] - b.positions[0, :, 3], axis=1)
    assert np.all(np.diff(d) > 0) and d[-1] > d[0] + 0.1  # they move apart every step
    assert metrics.batch_metrics(b)["n_filter_relaxed"].tolist() == [b.n_filter_relaxed[0]]


def test_cbf_stage_class_k_walls_and_velocity_form_options():
    # the options are keywords (validated), and the stage poses the same QP as filter_moves
    arena = World.from_dict({"dim": 2, "arena": {"min": [-1.6, -1.0], "max": [1.6, 1.0]}})
    kw = dict(class_k="cubic", gamma=100.0, wall_gain=40.0, barrier_dt=0.033, speed_polytope="rps")
    stage = CbfFilter(robot_radius=0.075, margin=0.0, world=arena, **kw)
    rng = np.random.default_rng(1)
    x = rng.uniform([-1.5, -0.9], [1.5, 0.9], size=(3, 6, 2))
    u = rng.normal(size=x.shape) * 0.005
    lam = np.full(x.shape[:2], 0.2 * 0.033)
    got, st = stage.filter_status(x, u, lam)
    want, st2 = filter_moves(
        x, u, lam, robot_radius=0.075, margin=0.0, world=arena, class_k="cubic", gamma=100.0,
        wall_gain=40.0, dt=0.033, speed="rps",
    )  # fmt: skip
    np.testing.assert_array_equal(got, want)
    with pytest.raises(InputError, match="gamma must be in"):
        CbfFilter(gamma=2.0)
    assert CbfFilter(gamma=2.0, class_k="cubic").values["gamma"] == 2.0
    with pytest.raises(InputError, match="class_k_exponent"):
        CbfFilter(class_k="power")
    assert CbfFilter(class_k="power", class_k_exponent=2.0).values["class_k_exponent"] == 2.0


def test_filter_stage_matches_filter_moves():
    rng = np.random.default_rng(0)
    x = nf.random_initial_positions(TRI, n_trials=4, rng=0, robot_radius=0.5)
    u = rng.normal(size=x.shape) * 0.01
    lam = np.full(x.shape[:2], 0.02)
    stage = CbfFilter(robot_radius=0.5, gamma=0.3)
    got, st = stage.filter_status(x, u, lam)
    want, st2 = filter_moves(x, u, lam, robot_radius=0.5, margin=1e-3, gamma=0.3)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(stage.filter(x, u, lam), want)


# ---------------------------------------------------------------------- cell grid
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_neighbor_lists_match_brute_force(dim):
    rng = np.random.default_rng(dim)
    for n, cut in [(1, 1.0), (2, 0.5), (40, 1.3), (400, 0.7)]:
        p = rng.uniform(0, 10, (n, dim))
        if n > 2:
            p[1] = p[0]  # a coincident pair
        got = neighbor_lists(p, cut)
        want = neighbor_lists_brute(p, cut)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])


def test_grid_filter_equals_all_pairs():
    rng = np.random.default_rng(2)
    n = 150
    side = 0.2 * np.sqrt(n)
    p = np.stack([np.stack(np.meshgrid(np.arange(15), np.arange(10)), -1).reshape(-1, 2) * 0.2])
    p = p + rng.uniform(-0.02, 0.02, p.shape)
    u = (side / 2 - p) * 0.05
    lam = np.full((1, n), 0.03)
    for dec in (False, True):
        a = filter_moves(p, u, lam, robot_radius=0.07, margin=0.01, pairs="all", decentralized=dec)
        b = filter_moves(p, u, lam, robot_radius=0.07, margin=0.01, pairs="grid", decentralized=dec)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
    assert pair_cutoff(0.07, 0.01, 0.5, 0.03) > 0.15


# ---------------------------------------------------------------------- deadlock
def test_classify_status_on_constructed_errors():
    flat = np.full(31, 1.0)
    falling = np.linspace(1.0, 0.5, 31)
    args = dict(tolerance=0.05, window=10, converged=False, failed=False)
    assert classify_status(flat, last_filter_step=25, **args) == "deadlock"
    assert classify_status(flat, last_filter_step=5, **args) == "stalled"  # filter idle in the window
    assert classify_status(flat, last_filter_step=-1, **args) == "stalled"
    assert classify_status(falling, last_filter_step=29, **args) == "not_converged"
    assert classify_status(flat[:5], last_filter_step=3, **args) == "not_converged"  # shorter than window
    assert classify_status(flat, 0.05, 10, True, False, 25) == "converged"
    assert classify_status(flat, 0.05, 10, False, True, 25) == "failed"


def test_deadlock_against_a_wall_and_no_deadlock_without_the_filter():
    # two robots that want to be 1 apart on either side of a wall 1 thick: the filter holds
    # each 0.2 from it, so they stay 1.4 apart: a deadlock; without the filter they pass through.
    wall = World(2, (Box(np.array([-0.5, -50.0]), np.array([0.5, 50.0])),))
    x0 = np.array([[-2.0, 0.0], [2.0, 0.0]])
    kw = dict(n_steps=400, step_size=0.05, window=50, robot_radius=0.2, world=wall)
    stuck = nf.simulate(LINE2, x0, safety="cbf", **kw)
    assert stuck.status == "deadlock" and "deadlock" in stuck.message
    assert stuck.n_obstacle_collisions == 0 and stuck.final_max_error == pytest.approx(0.4, abs=0.01)
    free = nf.simulate(LINE2, x0, **kw)
    assert free.status == "converged" and free.n_obstacle_collisions > 0


# ---------------------------------------------------------------------- moving formations
def test_reference_path_points_by_hand(tmp_path):
    p = ReferencePath([[0, 0], [3, 0], [3, 4]])
    assert p.length == 7.0
    np.testing.assert_allclose(p.points(4, 2.0), [[0, 0], [2, 0], [3, 1], [3, 3], [3, 4]])
    f = tmp_path / "p.yaml"
    f.write_text("dim: 2\nwaypoints: [[0, 0], [1, 1]]\n")
    assert ReferencePath.from_file(f).fingerprint() == ReferencePath([[0, 0], [1, 1]]).fingerprint()
    f.write_text("waypoints: [[0, 0], [1, true]]\n")
    with pytest.raises(InputError, match=r"entry \[1\]\[1\] is not a number"):
        ReferencePath.from_file(f)


def test_tracking_rule_translates_and_caps():
    x = np.zeros((1, 2, 2))
    s = np.array([[[0.1, 0.0], [-0.1, 0.0]]])
    lam = np.full((1, 2), 0.1)
    u = tracking_moves(s, x, lam, np.zeros(2), np.array([0.0, 0.05]), 0.0)
    assert np.allclose(np.linalg.norm(u, axis=-1), 0.1)  # capped at lambda
    assert np.allclose(u.sum(axis=1), [0.0, 2 * 0.1 * 0.05 / np.hypot(0.1, 0.05)])


def test_straight_path_following_error():
    # the triangle in shape at the start of a straight path, speed 0.004 per step, lambda 0.01
    path = ReferencePath([[0.0, 0.0], [12.0, 0.0]])
    x0 = TRI.template - TRI.template.mean(axis=0)
    traj = nf.simulate(TRI, x0, n_steps=3500, path=path, formation_speed=0.004, record_every=50)
    assert traj.tracking_error.shape == (3501,)
    # during the motion the centroid stays within a few step sizes of the reference point ...
    assert traj.tracking_error[:3000].max() < 0.05
    # ... and the shape is kept
    assert traj.motion_shape_error.max() < 0.05
    np.testing.assert_allclose(traj.final_positions.mean(axis=0), [12.0, 0.0], atol=0.02)
    assert traj.converged and traj.params["path"] == path.name


def test_callable_path():
    path = ReferencePath.from_callable(lambda k: [0.002 * k, 0.001 * k], dim=2, name="diagonal")
    x0 = TRI.template - TRI.template.mean(axis=0)
    traj = nf.simulate(TRI, x0, n_steps=500, path=path, formation_speed=0.0, record_every=None)
    assert traj.tracking_error[-1] < 0.05 and traj.params["path"] == "diagonal"


def _window_rule(max_error, tolerance, window):
    """The window rule from the recorded errors: (converged, first step of the final run below)."""
    below = np.asarray(max_error) < tolerance
    bad = np.flatnonzero(~below)
    k = 0 if bad.size == 0 else int(bad[-1]) + 1
    ok = bool(below[-window:].all())
    return ok, (k if ok else None)


def test_a_moving_run_converges_by_the_window_rule(tmp_path):
    # a perturbed triangle chased around a square: the fixed-step error oscillates about
    # 0.01 to the end, so at tolerance 0.012 it is below at the final step but not over
    # the whole last window (the old final-step rule said "converged")
    path = ReferencePath([[0, 0], [3, 0], [3, 3], [0, 3], [0, 0], [3, 0]], name="square")
    x0 = TRI.template - TRI.template.mean(axis=0) + np.random.default_rng(1).normal(0, 0.3, (6, 2))
    kw = dict(n_steps=400, step_size=0.01, path=path, formation_speed=0.006, window=50)
    batch = nf.simulate_batch(TRI, np.stack([x0, x0 + 0.05]), tolerance=0.012, **kw)
    for t in range(2):
        e = batch.max_error[t]
        want_ok, want_k = _window_rule(e, 0.012, 50)
        assert bool(batch.converged[t]) == want_ok
        traj = batch.trajectory(t)
        assert traj.moving and traj.convergence_window == 50
        assert traj.converged == want_ok and traj.convergence_step == want_k
    traj = batch.trajectory(0)
    e = traj.max_error
    assert e[-1] < 0.012 <= e[-50:].max()  # the case the final-step rule got wrong
    assert traj.status != "converged"
    assert f"maximum {e[-50:].max():.3g} >= 0.012" in traj.message
    assert f"{int((e[-50:] >= 0.012).sum())} of the 50 steps" in traj.message
    # the same run at a tolerance above the oscillation converges, from the step the rule gives
    traj = nf.simulate(TRI, x0, tolerance=0.05, **kw)
    assert (traj.converged, traj.convergence_step) == _window_rule(traj.max_error, 0.05, 50)
    assert traj.converged
    # saved and loaded, the run keeps its rule
    back = nf.Trajectory.load(batch.trajectory(0).save(tmp_path / "t.npz"))
    assert back.moving and not back.converged


# ---------------------------------------------------------------------- command line and sweeps
@pytest.fixture
def scene_files(tmp_path):
    w = tmp_path / "world.yaml"
    w.write_text("dim: 2\nobstacles:\n  - {type: circle, center: [14, 14], radius: 1.5}\n")
    p = tmp_path / "path.yaml"
    p.write_text("dim: 2\nwaypoints: [[5, 5], [8, 5]]\n")
    return w, p


def test_cli_flags_reach_the_results(tmp_path, scene_files, capsys):
    w, p = scene_files
    out = tmp_path / "run"
    argv = ["simulate", "--formation", "paper-triangle", "--world", str(w), "--safety", "cbf"]
    argv += ["--robot-radius", "0.3", "--path", str(p), "--formation-speed", "0.003", "--steps", "300"]
    assert main([*argv, "--output-dir", str(out), "--box", "12"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["safety"] == "cbf" and s["robot_radius"] == 0.3 and s["world"] == str(w)
    assert s["path"] == str(p) and s["formation_speed"] == 0.003
    assert s["n_collisions"] == 0 and s["n_obstacle_collisions"] == 0 and "tracking_error_final" in s
    assert (out / "paths.png").exists()


def test_sweep_axes_and_world_fingerprint(tmp_path, scene_files):
    from newtonform.sweep.results import read_results

    w, _ = scene_files
    res = tmp_path / "res"
    argv = ["sweep", "--methods", "gradient-squared", "--formations", "paper-triangle", "--trials", "4"]
    argv += ["--steps", "100", "--safety", "none,cbf", "--robot-radius", "0.3,0.6", "--world", str(w)]
    assert main([*argv, "--results", str(res), "--workers", "0", "--no-progress"]) == 0
    df = read_results(res)
    assert len(df) == 16 and set(df["robot_radius"]) == {0.3, 0.6} and set(df["safety"]) == {"none", "cbf"}
    assert (df.loc[df["safety"] == "cbf", "n_collisions"] == 0).all()
    assert set(df["status"]) <= {"converged", "not_converged", "stalled", "deadlock", "failed"}
    manifest = json.loads((res / "_sweep.json").read_text())
    assert manifest["worlds"] == {str(w): World.from_file(w).fingerprint()}
    # the same trial starts from the same positions with and without the filter
    first = df[df["trial"] == 0].groupby("robot_radius")["seed_key"].nunique()
    assert (first == 1).all()
