"""The barrier filter never fails a feasible QP: random problems against DAQP.

Thousands of random problems of the general barrier QP (linear and cubic class-K
functions, an arena's walls, the outer and the Robotarium octagon), hard ones included:
crowded robots pushed together (many active, nearly parallel rows), a sweep cap of a few
sweeps so that the exact solver (newtonform.safety.exact) finishes every QP, and
overlapping starts. The dense QP is built here from the formulas of docs/safety.md and
solved by DAQP.
"""

import math

import numpy as np
import pytest

from newtonform.safety import INFEASIBLE, OK, RELAXED, filter_moves
from newtonform.world import World

daqp = pytest.importorskip("daqp")

ARENA = World.from_dict({"dim": 2, "arena": {"min": [-1.6, -1.0], "max": [1.6, 1.0]}})


def dense_qp(p, lam, ds, clear, kexp, g_pair, g_wall, walls, dirs, face_b):
    n = p.shape[0]
    rows, rhs = [], []

    def alpha(g, h):
        return g * math.copysign(abs(h) ** kexp, h)

    for i in range(n):
        for j in range(i + 1, n):
            d = p[i] - p[j]
            a = np.zeros(2 * n)
            a[2 * i : 2 * i + 2], a[2 * j : 2 * j + 2] = -2 * d, 2 * d
            rows.append(a)
            rhs.append(alpha(g_pair, d @ d - ds * ds))
        for w in walls:
            a = np.zeros(2 * n)
            a[2 * i : 2 * i + 2] = w[:2]
            rows.append(a)
            rhs.append(alpha(g_wall, w[2] - w[:2] @ p[i] - clear))
        for f in range(dirs.shape[0]):
            a = np.zeros(2 * n)
            a[2 * i : 2 * i + 2] = dirs[f]
            rows.append(a)
            rhs.append(face_b[f] * lam[i])
    return np.array(rows), np.array(rhs)


def daqp_solve(u0, A, b):
    x, _, flag, _ = daqp.solve(
        np.eye(u0.size),
        -u0,
        np.ascontiguousarray(A),
        b,
        np.full(b.shape, -1e30),
        primal_tol=1e-12,
        dual_tol=1e-12,
    )
    return np.asarray(x), flag


def problems(rng, n_problems):
    """Random (p, u, lam, settings): crowded, pushed together, sometimes overlapping."""
    for t in range(n_problems):
        n = int(rng.integers(2, 21))
        cubic = t % 2 == 1
        ds = 0.15
        spacing = ds * float(rng.choice([0.8, 1.02, 1.1, 1.5]))  # 0.8: overlapping starts
        side = int(math.ceil(math.sqrt(n)))
        grid = np.array([(a, b) for a in range(side) for b in range(side)][:n], dtype=float) * spacing
        p = (
            grid
            - grid.mean(axis=0)
            + rng.normal(scale=0.01 * float(rng.choice([0.0, 0.1, 1.0])), size=(n, 2))
        )
        p += rng.uniform([-1.0, -0.6], [1.0, 0.6])
        towards = p.mean(axis=0) - p
        u = towards / np.maximum(np.linalg.norm(towards, axis=1, keepdims=True), 1e-12)
        u = u * 0.2 + rng.normal(scale=0.05, size=(n, 2))
        lam = np.full(n, 0.2) if rng.random() < 0.7 else rng.uniform(0.05, 0.3, n)
        if t % 10 == 7:  # deep overlaps at a low speed limit: often infeasible
            p = p.mean(axis=0) + (p - p.mean(axis=0)) * 0.5
            lam = np.full(n, 0.002)
        kw = dict(
            class_k="cubic" if cubic else "linear",
            gamma=100.0 if cubic else float(rng.uniform(0.1, 1.0)),
            speed="rps" if cubic else "outer",
            world=ARENA if rng.random() < 0.5 else None,
            max_sweeps=int(rng.choice([3, 10_000])),
        )
        if cubic:
            kw["wall_gain"] = 40.0
            kw["dt"] = 0.033 if rng.random() < 0.5 else None
        yield p, u, lam, ds, kw


def check_against_daqp(n_problems, seed):
    from newtonform.safety.qp import face_bounds

    rng = np.random.default_rng(seed)
    dirs, _, _ = face_bounds("outer", 2, None)
    counts = dict(feasible=0, infeasible=0, exact=0, relaxed=0, bad_status=0, far=0)
    worst = 0.0
    for p, u, lam, ds, kw in problems(rng, n_problems):
        _, _, face_b = face_bounds(kw["speed"], 2, None)
        kexp = 3.0 if kw["class_k"] == "cubic" else 1.0
        scale = kw.get("dt") or 1.0
        g_pair, g_wall = kw["gamma"] * scale, kw.get("wall_gain", kw["gamma"]) * scale
        walls = kw["world"].wall_arrays() if kw["world"] is not None else np.zeros((0, 3))
        A, b = dense_qp(p, lam, ds, ds / 2, kexp, g_pair, g_wall, walls, dirs, face_b)
        x_ref, flag = daqp_solve(u.ravel(), A, b)
        common = dict(robot_radius=ds / 2, margin=0.0, return_info=True, **kw)
        moves, status, info = filter_moves(p[None], u[None], lam[None], relax=False, **common)
        counts["exact"] += int(info[0, 5] > 0)
        if flag == 1:
            counts["feasible"] += 1
            if status[0] != OK:
                counts["bad_status"] += 1
                continue
            err = float(np.max(np.abs(moves[0].ravel() - x_ref)))
            worst = max(worst, err)
            counts["far"] += err > 1e-7
        else:
            assert flag == -1, flag
            counts["infeasible"] += 1
            assert status[0] == INFEASIBLE
            relaxed, st, _ = filter_moves(p[None], u[None], lam[None], **common)
            assert st[0] == RELAXED and np.all(np.isfinite(relaxed))
            counts["relaxed"] += 1
    print(f"random barrier QPs: {counts}, max difference to DAQP {worst:.3g}")
    assert counts["bad_status"] == 0 and counts["far"] == 0, (counts, worst)
    return counts


def test_random_problems_against_daqp():
    counts = check_against_daqp(300, 7)
    assert counts["feasible"] >= 200 and counts["infeasible"] >= 3 and counts["exact"] >= 100, counts


@pytest.mark.slow
def test_thousands_of_random_problems_against_daqp():
    counts = check_against_daqp(3000, 2026)
    assert counts["feasible"] >= 2000 and counts["infeasible"] >= 30 and counts["exact"] >= 1000, counts
