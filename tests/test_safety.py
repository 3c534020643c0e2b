"""Tests of the barrier-QP safety filter (newtonform.safety)."""

import importlib.util
import math

import numpy as np
import pytest

from newtonform import InputError
from newtonform.safety import (
    INFEASIBLE,
    INFO_SIZE,
    INVALID,
    MAX_ITER,
    OK,
    RELAXED,
    FilterStatus,
    cbf_filter_trial,
    filter_moves,
    obstacle_distance,
    reference_qp,
    speed_polytope,
    workspace,
)
from newtonform.world import World

R = 0.07  # robot radius
MARGIN = 0.01
DS = 2 * R + MARGIN


def squeezed(n, dim, rng, lam=0.1, sep=1.02, half=None):
    """Robots packed at ``sep * D_s`` in a small box, all heading for the centroid at full speed."""
    half = 0.22 * n ** (1 / dim) if half is None else half
    pts = []
    while len(pts) < n:
        x = rng.uniform(-half, half, dim)
        if all(np.linalg.norm(x - y) >= sep * DS for y in pts):
            pts.append(x)
    p = np.array(pts)
    u = p.mean(axis=0) - p + rng.normal(0, 0.02, p.shape)
    u *= lam / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12)
    return p, u


def world_for(dim, rng):
    """A few overlapping obstacles around the origin, placed clear of the test robots by the caller."""
    if dim == 2:
        return World.from_dict(
            {
                "dim": 2,
                "obstacles": [
                    {"type": "circle", "center": [0.9, 0.1], "radius": 0.3},
                    {"type": "polygon", "vertices": [[-1.2, -0.2], [-0.7, -0.3], [-0.8, 0.4]]},
                    {"type": "box", "min": [-0.3, 0.8], "max": [0.4, 1.1]},
                    {"type": "circle", "center": [0.2, 0.9], "radius": 0.2},
                ],
            }
        )
    return World.from_dict(
        {
            "dim": 3,
            "obstacles": [
                {"type": "sphere", "center": [0.9, 0.1, 0.0], "radius": 0.3},
                {"type": "box", "min": [-1.2, -0.3, -0.3], "max": [-0.7, 0.3, 0.2]},
                {"type": "sphere", "center": [0.0, 0.0, 1.0], "radius": 0.3},
            ],
        }
    )


def free_squeezed(n, dim, rng, world, lam=0.1):
    """Squeezed robots that also keep clear of the obstacles, heading for the origin."""
    while True:
        p, u = squeezed(n, dim, rng, lam=lam, half=0.25 * n ** (1 / dim) + 0.2)
        if world is None or np.min(world.signed_distance(p)) >= R + MARGIN:
            return p, u


def rows_violation(p, u_nom, u, lam, gamma, world, speed="outer", robot=None):
    """Largest violation of the unpruned QP's rows by ``u``, in the rows' raw scale."""
    dirs, ratio = speed_polytope(p.shape[1])
    fs = 1.0 if speed == "outer" else 1.0 / ratio
    A, b = reference_qp(
        p,
        u_nom,
        lam,
        robot_radius=R,
        margin=MARGIN,
        gamma=gamma,
        world=world,
        dirs=dirs,
        face_scale=fs,
        robot=robot,
    )
    x = u.ravel() if robot is None else u[robot]
    return float(np.max(A @ x - b, initial=0.0))


CASES = [(n, dim, seed) for dim in (2, 3) for n in (2, 3, 5, 8, 12) for seed in range(6)]


# ---------------------------------------------------------------------- hand-worked cases
def test_speed_polytope_ratios():
    for m in (3, 4, 8, 16):
        dirs, ratio = speed_polytope(2, m)
        assert dirs.shape == (m, 2)
        assert ratio == pytest.approx(1 / math.cos(math.pi / m))
        # A vertex of the polygon {v : dirs @ v <= 1}: between faces 0 and 1.
        a = math.pi / m
        v = ratio * np.array([math.cos(a), math.sin(a)])
        assert np.max(dirs @ v) == pytest.approx(1.0)
    assert speed_polytope(3, 6)[1] == pytest.approx(math.sqrt(3))
    dirs, ratio = speed_polytope(3)
    assert dirs.shape == (26, 3) and np.allclose(np.linalg.norm(dirs, axis=1), 1)
    # No point of the polytope is farther than the ratio: probe many directions.
    v = np.random.default_rng(0).normal(size=(20000, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    reach = 1.0 / np.max(v @ dirs.T, axis=1)  # distance to the boundary along v
    assert np.max(reach) <= ratio + 1e-12 and np.max(reach) > ratio - 1e-3
    assert not speed_polytope(2)[0].flags.writeable


@pytest.mark.parametrize("decentralized", [False, True])
def test_two_robots_head_on_closed_form(decentralized):
    # p0 = (-a, 0), p1 = (a, 0), nominal +-v along x. Rows: 8 a x <= gamma h by symmetry
    # (u0 = (x, 0) = -u1), so x = gamma (4 a^2 - D_s^2) / (8 a); the same split per robot.
    a, v, gamma = 0.2, 0.05, 0.5
    p = np.array([[[-a, 0.0], [a, 0.0]]])
    u = np.array([[[v, 0.0], [-v, 0.0]]])
    moves, status = filter_moves(
        p, u, np.full((1, 2), v), robot_radius=R, margin=MARGIN, gamma=gamma, decentralized=decentralized
    )
    x = gamma * (4 * a * a - DS * DS) / (8 * a)
    assert x < v
    assert status.tolist() == [OK]
    np.testing.assert_allclose(moves[0], [[x, 0.0], [-x, 0.0]], atol=1e-13)
    # The discrete barrier: h(k+1) = h + 2 d.w + |w|^2 >= (1 - gamma) h.
    h0 = 4 * a * a - DS * DS
    h1 = (2 * a - 2 * x) ** 2 - DS * DS
    assert h1 >= (1 - gamma) * h0


def test_identity_when_no_row_binds(rng):
    # Far apart, slow: every barrier row is slack and every nominal move inside its octagon.
    p = rng.uniform(0, 100, (4, 9, 2))
    u = rng.normal(size=(4, 9, 2))
    u *= 0.01 / np.linalg.norm(u, axis=2, keepdims=True)
    for prune in (True, False):
        moves, status, info = filter_moves(
            p, u, np.full((4, 9), 0.01), robot_radius=R, prune=prune, return_info=True
        )
        assert np.all(status == OK)
        np.testing.assert_array_equal(moves, u) if prune else np.testing.assert_allclose(moves, u, atol=1e-15)
        if prune:
            assert np.all(info[:, 0] == 0)  # nothing left to solve


def test_obstacle_row_closed_form():
    # A robot heading straight for a circle: -g.u <= gamma (s - r - margin), g = -e_x.
    world = World.from_dict(
        {"dim": 2, "obstacles": [{"type": "circle", "center": [1.0, 0.0], "radius": 0.5}]}
    )
    p = np.array([[[0.0, 0.0]]])
    u = np.array([[[0.3, 0.0]]])
    gamma = 0.4
    moves, status = filter_moves(
        p, u, np.full((1, 1), 0.3), robot_radius=R, margin=MARGIN, gamma=gamma, world=world
    )
    assert status[0] == OK
    np.testing.assert_allclose(moves[0, 0], [gamma * (0.5 - R - MARGIN), 0.0], atol=1e-13)


# ---------------------------------------------------------------------- against the reference
@pytest.mark.parametrize("n,dim,seed", CASES)
@pytest.mark.parametrize("with_world", [False, True])
def test_matches_reference(n, dim, seed, with_world):
    pytest.importorskip("daqp")
    from newtonform.safety import reference_filter_moves

    rng = np.random.default_rng([seed, n, dim, with_world])
    world = world_for(dim, rng) if with_world else None
    p, u = free_squeezed(n, dim, rng, world)
    lam = np.full((1, n), 0.1)
    gamma = float(rng.choice([0.2, 0.5, 1.0]))
    kw = dict(robot_radius=R, margin=MARGIN, gamma=gamma, world=world)
    moves, status, info = filter_moves(p[None], u[None], lam, return_info=True, **kw)
    ref, ref_status = reference_filter_moves(p[None], u[None], lam, **kw)
    assert status[0] == ref_status[0] == OK
    np.testing.assert_allclose(moves, ref, atol=1e-6, rtol=0)
    assert rows_violation(p, u, moves[0], lam[0], gamma, world) <= 1e-9


def test_reference_cases_are_squeezed():
    """The random problems above really bind: many rows active, moves changed."""
    active, changed = 0, 0
    for n, dim, seed in CASES:
        rng = np.random.default_rng([seed, n, dim, False])
        p, u = free_squeezed(n, dim, rng, None)
        moves, status, info = filter_moves(
            p[None], u[None], np.full((1, n), 0.1), robot_radius=R, margin=MARGIN, gamma=0.5, return_info=True
        )
        active += info[0, 3]
        changed += np.linalg.norm(moves - u, axis=2).max() > 1e-3
    assert changed >= 0.7 * len(CASES) and active >= 1.5 * len(CASES), (changed, active)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("speed", ["outer", "inner"])
def test_matches_quadprog_and_decentralized(dim, speed):
    pytest.importorskip("quadprog")
    pytest.importorskip("daqp")
    from newtonform.safety import reference_filter_moves

    for seed in range(10):
        rng = np.random.default_rng([seed, dim, 7])
        world = world_for(dim, rng)
        n = 2 + seed
        p, u = free_squeezed(n, dim, rng, world)
        lam = np.full((1, n), 0.1)
        kw = dict(robot_radius=R, margin=MARGIN, gamma=0.5, world=world, speed=speed)
        moves, status = filter_moves(p[None], u[None], lam, **kw)
        q, q_status = reference_filter_moves(p[None], u[None], lam, solver="quadprog", **kw)
        assert status[0] == q_status[0] == OK
        np.testing.assert_allclose(moves, q, atol=1e-6, rtol=0)
        if speed == "inner":
            assert np.max(np.linalg.norm(moves, axis=2)) <= 0.1 + 1e-9
        dm, ds_ = filter_moves(p[None], u[None], lam, decentralized=True, **kw)
        dref, dref_status = reference_filter_moves(p[None], u[None], lam, decentralized=True, **kw)
        assert ds_[0] == dref_status[0] == OK
        np.testing.assert_allclose(dm, dref, atol=1e-6, rtol=0)
        for i in range(n):
            assert rows_violation(p, u, dm[0], lam[0], 0.5, world, speed=speed, robot=i) <= 1e-9


# ---------------------------------------------------------------------- pruning
@pytest.mark.parametrize("decentralized", [False, True])
def test_pruning_is_exact(decentralized):
    total_kept = total_full = 0
    for dim in (2, 3):
        for seed in range(15):
            rng = np.random.default_rng([seed, dim, 3])
            world = world_for(dim, rng)
            n = 2 + seed % 11
            p, u = free_squeezed(n, dim, rng, world, lam=0.1)
            lam = rng.uniform(0.02, 0.1, (1, n))
            kw = dict(robot_radius=R, margin=MARGIN, gamma=0.7, world=world, decentralized=decentralized)
            a, sa, ia = filter_moves(p[None], u[None], lam, prune=True, return_info=True, **kw)
            b, sb = filter_moves(p[None], u[None], lam, prune=False, **kw)
            assert sa[0] == sb[0] == OK
            np.testing.assert_allclose(a, b, atol=1e-9, rtol=0)
            total_kept += ia[0, 0]
            total_full += ia[0, 1]
    assert total_kept < 0.8 * total_full


def test_pruning_bound_is_tight_enough():
    # Two robots whose pair row sits just inside / outside the pruning bound.
    lam = 0.05
    ratio = speed_polytope(2)[1]
    gamma = 0.5
    for factor, kept in ((0.999, True), (1.001, False)):
        # beta = gamma h / (2 |d|) = factor * 2 * ratio * lam, solved for |d| = a.
        target = factor * 2 * ratio * lam
        c = 2 * target / gamma
        a = (c + math.sqrt(c * c + 4 * DS * DS)) / 2
        p = np.array([[[0.0, 0.0], [a, 0.0]]])
        u = np.zeros((1, 2, 2))
        _, _, info = filter_moves(
            p, u, np.full((1, 2), lam), robot_radius=R, margin=MARGIN, gamma=gamma, return_info=True
        )
        assert bool(info[0, 0] > 0) == kept


# ---------------------------------------------------------------------- infeasible problems
def infeasible_cases():
    # 1. Coincident robots: the pair row is 0 <= gamma h < 0.
    yield "coincident", np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]]), None, 0.1
    # 2. A robot inside a circle with too small a step to get out in one step.
    w = World.from_dict({"dim": 2, "obstacles": [{"type": "circle", "center": [0.0, 0.0], "radius": 0.5}]})
    yield "inside circle", np.array([[0.1, 0.0], [3.0, 0.0]]), w, 0.01
    # 3. Two overlapping robots squeezed between two walls: every row alone is
    #    satisfiable, together they are not (needs the Farkas certificate). The robots
    #    lie on the x axis, so moving sideways does not help the linear pair row.
    walls = World.from_dict(
        {
            "dim": 2,
            "obstacles": [
                {"type": "box", "min": [-3.0, -1.0], "max": [-0.15, 1.0]},
                {"type": "box", "min": [0.15, -1.0], "max": [3.0, 1.0]},
            ],
        }
    )
    yield "squeezed by walls", np.array([[-0.03, 0.0], [0.03, 0.0]]), walls, 0.2
    # 4. The same in 3-D between two spheres.
    balls = World.from_dict(
        {
            "dim": 3,
            "obstacles": [
                {"type": "sphere", "center": [-0.5, 0.0, 0.0], "radius": 0.37},
                {"type": "sphere", "center": [0.5, 0.0, 0.0], "radius": 0.37},
            ],
        }
    )
    yield "squeezed by spheres", np.array([[-0.02, 0.0, 0.0], [0.02, 0.0, 0.0]]), balls, 0.3


@pytest.mark.parametrize("name,p,world,lam", list(infeasible_cases()), ids=[c[0] for c in infeasible_cases()])
@pytest.mark.parametrize("gamma", [0.3, 1.0])
def test_infeasible_detected_by_both(name, p, world, lam, gamma):
    pytest.importorskip("daqp")
    from newtonform.safety import reference_filter_moves

    n, dim = p.shape
    u = np.ones((1, n, dim)) * 0.5 * lam / math.sqrt(dim)
    kw = dict(robot_radius=R, margin=MARGIN, gamma=gamma, world=world)
    for prune in (True, False):
        moves, status, info = filter_moves(
            p[None], u, np.full((1, n), lam), prune=prune, return_info=True, relax=False, **kw
        )
        assert status.tolist() == [INFEASIBLE], (name, prune)
        assert np.all(moves == 0.0) and info[0, 4] == n  # the fallback stops every robot
        # Relaxed (the default): the trial moves, and no robot is stopped.
        moves, status, info = filter_moves(
            p[None], u, np.full((1, n), lam), prune=prune, return_info=True, **kw
        )
        assert status.tolist() == [RELAXED], (name, prune)
        assert info[0, 4] == 0 and info[0, 6] == 1 and np.all(np.isfinite(moves))
    ref, ref_status = reference_filter_moves(p[None], u, np.full((1, n), lam), **kw)
    assert ref_status.tolist() == [INFEASIBLE]
    if world is not None and importlib.util.find_spec("quadprog") is not None:
        ref_q, q_status = reference_filter_moves(p[None], u, np.full((1, n), lam), solver="quadprog", **kw)
        assert q_status.tolist() == [INFEASIBLE]


def test_unsafe_but_feasible_start_recovers():
    # Overlapping robots with room to separate: feasible, and h grows by the factor (1 - gamma).
    p = np.array([[-0.05, 0.0], [0.05, 0.0]])
    gamma = 0.5
    x = p.copy()
    for _ in range(30):
        d = x[0] - x[1]
        h0 = d @ d - DS * DS
        moves, status = filter_moves(
            x[None], np.zeros((1, 2, 2)), np.full((1, 2), 0.05), robot_radius=R, margin=MARGIN, gamma=gamma
        )
        assert status[0] == OK
        x = x + moves[0]
        d = x[0] - x[1]
        assert d @ d - DS * DS >= (1 - gamma) * h0 - 1e-12
    assert np.linalg.norm(x[0] - x[1]) > DS * (1 - 1e-6)


def test_max_iter_finished_exactly_and_invalid_falls_back_to_stop(rng):
    p, u = squeezed(10, 2, rng)
    kw = dict(robot_radius=R, margin=MARGIN, return_info=True)
    moves, status, info = filter_moves(p[None], u[None], np.full((1, 10), 0.1), max_sweeps=1, **kw)
    assert status.tolist() == [OK] and info[0, 2] == 1 and info[0, 5] == 1  # one sweep, then exact
    full, status_full, _ = filter_moves(p[None], u[None], np.full((1, 10), 0.1), **kw)
    assert status_full.tolist() == [OK]
    np.testing.assert_allclose(moves, full, atol=1e-10)
    assert "max_sweeps" in FilterStatus(MAX_ITER).message
    # The compiled entry point refuses non-finite input with INVALID.
    dirs, ratio = speed_polytope(2)
    iw, fw = workspace(10, 2, 0, 8)
    out = np.empty((10, 2))
    info = np.zeros(INFO_SIZE, dtype=np.int64)
    bad = u.copy()
    bad[3, 1] = np.nan
    e2, e3, ep, ec = np.zeros((0, 3)), np.zeros((0, 2, 2)), np.zeros((0, 1, 2)), np.zeros(0, dtype=np.int64)
    args = (R, MARGIN, 0.5, e2, e3, ep, ec, dirs, 1.0, ratio, True, False, 1e-12, 100, out, iw, fw, info)
    assert cbf_filter_trial(p, bad, np.full(10, 0.1), *args) == INVALID
    assert np.all(out == 0)


def test_compiled_entry_point_matches_wrapper(rng):
    world = world_for(2, rng)
    p, u = free_squeezed(9, 2, rng, world)
    lam = np.full(9, 0.1)
    dirs, ratio = speed_polytope(2)
    for dec in (False, True):
        iw, fw = workspace(9, 2, world.n_obstacles, dirs.shape[0], dec)
        out = np.empty((9, 2))
        info = np.zeros(INFO_SIZE, dtype=np.int64)
        st = cbf_filter_trial(
            p,
            u,
            lam,
            R,
            MARGIN,
            0.5,
            *world.kernel_arrays(),
            dirs,
            1.0,
            ratio,
            True,
            dec,
            1e-12,
            10_000,
            out,
            iw,
            fw,
            info,
        )
        moves, status = filter_moves(
            p[None],
            u[None],
            lam[None],
            robot_radius=R,
            margin=MARGIN,
            gamma=0.5,
            world=world,
            decentralized=dec,
        )
        assert st == status[0] == OK
        np.testing.assert_array_equal(out, moves[0])


def test_compiled_obstacle_distance_matches_world(rng):
    for dim in (2, 3):
        world = world_for(dim, rng)
        pts = rng.uniform(-1.5, 1.5, (400, dim))
        s_np, g_np = world.signed_distance(pts, return_normal=True)
        balls, boxes, polys, counts = world.kernel_arrays()
        k = world.n_obstacles
        s = np.empty((400, k))
        g = np.empty((400, k, dim))
        obstacle_distance(pts, balls, boxes, polys, counts, s, g)
        # Kernel order is balls, boxes, polygons; map it back to file order.
        kinds = [type(o).__name__ for o in world.obstacles]
        order = [i for i, t in enumerate(kinds) if t in ("Circle", "Sphere")]
        order += [i for i, t in enumerate(kinds) if t == "Box"] + [
            i for i, t in enumerate(kinds) if t == "Polygon"
        ]
        np.testing.assert_allclose(s, s_np[:, order], atol=1e-13)
        np.testing.assert_allclose(g, g_np[:, order], atol=1e-12)


# ---------------------------------------------------------------------- guarantee and closed loop
def test_one_step_barrier_inequality(rng):
    worst = np.inf
    for seed in range(40):
        r = np.random.default_rng(seed)
        dim = 2 + seed % 2
        world = world_for(dim, r)
        n = 3 + seed % 10
        p, u = free_squeezed(n, dim, r, world, lam=0.15)
        gamma = float(r.uniform(0.05, 1.0))
        for dec in (False, True):
            moves, status = filter_moves(
                p[None],
                u[None],
                np.full((1, n), 0.15),
                robot_radius=R,
                margin=MARGIN,
                gamma=gamma,
                world=world,
                decentralized=dec,
            )
            assert status[0] == OK
            q = p + moves[0]
            iu = np.triu_indices(n, 1)
            h0 = np.sum((p[:, None] - p[None]) ** 2, axis=2)[iu] - DS**2
            h1 = np.sum((q[:, None] - q[None]) ** 2, axis=2)[iu] - DS**2
            worst = min(worst, float(np.min(h1 - (1 - gamma) * h0)))
            o0 = world.signed_distance(p) - R - MARGIN
            o1 = world.signed_distance(q) - R - MARGIN
            worst = min(worst, float(np.min(o1 - (1 - gamma) * o0)))
    assert worst >= -1e-12


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("decentralized", [False, True])
def test_closed_loop_head_on_never_collides(dim, decentralized):
    """Robots on a circle (sphere) all driving at full speed through the centre."""
    rng = np.random.default_rng(dim)
    n, lam, steps, gamma = 10, 0.02, 300, 0.5
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    x = np.zeros((n, dim))
    x[:, 0], x[:, 1] = 0.6 * np.cos(a), 0.6 * np.sin(a)
    if dim == 3:
        x[:, 2] = rng.uniform(-0.05, 0.05, n)
    goal = -x.copy()
    world = None
    if dim == 2:
        world = World.from_dict(
            {"dim": 2, "obstacles": [{"type": "circle", "center": [0.0, 0.0], "radius": 0.1}]}
        )
    dmin, omin, moved = np.inf, np.inf, 0.0
    for _ in range(steps):
        v = goal - x
        nv = np.linalg.norm(v, axis=1, keepdims=True)
        u = np.where(nv > lam, lam * v / np.maximum(nv, 1e-300), v)
        moves, status = filter_moves(
            x[None],
            u[None],
            np.full((1, n), lam),
            robot_radius=R,
            margin=MARGIN,
            gamma=gamma,
            world=world,
            decentralized=decentralized,
        )
        assert status[0] == OK
        x = x + moves[0]
        moved += np.linalg.norm(moves[0], axis=1).sum()
        dist = np.linalg.norm(x[:, None] - x[None], axis=2)
        dmin = min(dmin, np.min(dist[np.triu_indices(n, 1)]))
        if world is not None:
            omin = min(omin, float(np.min(world.signed_distance(x))))
    assert dmin >= DS - 1e-9
    assert omin >= R + MARGIN - 1e-9
    assert moved > 0.2 * n  # the filter did not just freeze the robots


# ---------------------------------------------------------------------- bad input
def test_bad_input_messages():
    p = np.zeros((1, 2, 2))
    p[0, 1, 0] = 1.0
    u = np.zeros((1, 2, 2))
    lam = np.full((1, 2), 0.1)
    with pytest.raises(
        InputError,
        match=r"'gamma' parameter of filter_moves must be a number in \(0, 1\]. Got 1.5",
    ):
        filter_moves(p, u, lam, robot_radius=R, gamma=1.5)
    with pytest.raises(InputError, match=r"'nominal' parameter of filter_moves must have shape \(1, 2, 2\)"):
        filter_moves(p, u[:, :1], lam, robot_radius=R)
    with pytest.raises(InputError, match=r"'step_sizes' parameter of filter_moves must be >= 0. Got -0.1"):
        filter_moves(p, u, -lam, robot_radius=R)
    with pytest.raises(InputError, match="3-D but the positions are 2-D"):
        filter_moves(p, u, lam, robot_radius=R, world=World(3))
    with pytest.raises(InputError, match="'speed' parameter of filter_moves must be one of 'outer', 'inner'"):
        filter_moves(p, u, lam, robot_radius=R, speed="exact")
    with pytest.raises(InputError, match="must be 6, 14 or 26 in 3-D. Got 8"):
        speed_polytope(3, 8)
