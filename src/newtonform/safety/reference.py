"""Reference safety filter: the same barrier QP, unpruned, dense, solved by DAQP or quadprog.

It shares no code with the compiled filter except the speed polytope: the rows are built
here in their raw Robotarium form (``-2 d^T (u_i - u_j) <= gamma h_ij``, not normalized)
with NumPy, the obstacle distances come from :meth:`newtonform.world.World.signed_distance`,
and the QP goes to an off-the-shelf active-set solver. It is the test oracle of
:func:`newtonform.safety.filter_moves` and a fallback for users who prefer a mature
solver. Needs the optional extra ``qp`` (``pip install newtonform[qp]``).
"""

from __future__ import annotations

import numpy as np

from ..exceptions import InputError
from .qp import INFEASIBLE, MAX_ITER, OK, _prepare

__all__ = ["reference_filter_moves", "reference_qp"]


def reference_qp(p, u_nom, lam, *, robot_radius, margin, gamma, world, dirs, face_scale, robot=None):
    """The unpruned barrier QP of one trial as dense ``(A, b)`` with ``A u <= b``.

    Parameters
    ----------
    p, u_nom : (n_robots, dim)
    lam : (n_robots,)
    robot : int or None
        None: the centralized QP over ``u`` (n_robots * dim,), robot-major. An index
        ``i``: robot ``i``'s decentralized QP over ``u_i`` (dim,), the other robots
        fixed at 0 with half the pair budget.

    Returns
    -------
    A : (n_rows, n_variables)
    b : (n_rows,)
    """
    n, dim = p.shape
    ds = 2.0 * robot_radius + margin
    clear = robot_radius + margin
    rows, rhs = [], []
    nv = n * dim if robot is None else dim

    def col(i):
        return slice(i * dim, (i + 1) * dim) if robot is None else slice(0, dim)

    robots = range(n) if robot is None else [robot]
    for i in robots:
        others = range(i + 1, n) if robot is None else [j for j in range(n) if j != i]
        for j in others:
            d = p[i] - p[j]
            h = d @ d - ds * ds
            a = np.zeros(nv)
            a[col(i)] = -2.0 * d
            if robot is None:
                a[col(j)] = 2.0 * d
                rows.append(a)
                rhs.append(gamma * h)
            else:
                rows.append(a)
                rhs.append(0.5 * gamma * h)
    if world is not None and world.n_obstacles:
        s, g = world.signed_distance(p, return_normal=True)
        for i in robots:
            for k in range(world.n_obstacles):
                a = np.zeros(nv)
                a[col(i)] = -g[i, k]
                rows.append(a)
                rhs.append(gamma * (s[i, k] - clear))
    for i in robots:
        for f in range(dirs.shape[0]):
            a = np.zeros(nv)
            a[col(i)] = dirs[f]
            rows.append(a)
            rhs.append(face_scale * lam[i])
    return np.array(rows).reshape(-1, nv), np.array(rhs)


def _solve(u0, A, b, solver):
    """``argmin ||u - u0||^2`` s.t. ``A u <= b``: (u, status)."""
    zero = np.all(A == 0.0, axis=1)
    if np.any(zero & (b < 0)):  # a constant row 0 <= b < 0 (coincident robots)
        return np.zeros_like(u0), INFEASIBLE
    A, b = A[~zero], b[~zero]
    if A.shape[0] == 0:
        return u0.copy(), OK
    if solver == "daqp":
        import daqp

        H = np.eye(u0.size)
        x, _, flag, _ = daqp.solve(
            H, -u0, np.ascontiguousarray(A), b, np.full(b.shape, -1e30), primal_tol=1e-12, dual_tol=1e-12
        )
        if flag == 1:
            return np.asarray(x, dtype=float), OK
        return np.zeros_like(u0), INFEASIBLE if flag == -1 else MAX_ITER
    import quadprog

    try:
        x = quadprog.solve_qp(np.eye(u0.size), u0, -A.T.copy(), -b)[0]
    except ValueError as exc:
        if "inconsistent" in str(exc):
            return np.zeros_like(u0), INFEASIBLE
        return np.zeros_like(u0), MAX_ITER
    return np.asarray(x, dtype=float), OK


def reference_filter_moves(
    positions,
    nominal,
    step_sizes,
    *,
    robot_radius: float,
    margin: float = 0.0,
    gamma: float = 0.5,
    world=None,
    speed: str = "outer",
    n_faces: int | None = None,
    decentralized: bool = False,
    solver: str = "daqp",
):
    """:func:`newtonform.safety.filter_moves` through a dense off-the-shelf QP solver.

    Same arguments and results (without the compiled solver's ``prune``, ``tol`` and
    ``max_sweeps``), plus ``solver``: ``"daqp"`` or ``"quadprog"``. Every trial solves
    the full, unpruned QP of :func:`reference_qp`.

    Returns
    -------
    moves : (n_trials, n_robots, dim)
    status : (n_trials,) int64
        OK, INFEASIBLE (the solver proved it) or MAX_ITER (any other solver failure).
    """
    where = "reference_filter_moves"
    if solver not in ("daqp", "quadprog"):
        raise InputError(
            f"The 'solver' parameter of {where} must be 'daqp' or 'quadprog'. Got {solver!r} instead."
        )
    pos, nom, lam, r, mg, gm, dirs, _, face_scale = _prepare(
        where, positions, nominal, step_sizes, robot_radius, margin, gamma, world, speed, n_faces
    )
    n_trials, n, dim = pos.shape
    moves = np.zeros_like(pos)
    status = np.zeros(n_trials, dtype=np.int64)
    kw = dict(robot_radius=r, margin=mg, gamma=gm, world=world, dirs=dirs, face_scale=face_scale)
    for t in range(n_trials):
        if not decentralized:
            A, b = reference_qp(pos[t], nom[t], lam[t], **kw)
            x, st = _solve(nom[t].ravel(), A, b, solver)
            status[t] = st
            if st == OK:
                moves[t] = x.reshape(n, dim)
            continue
        worst = OK
        for i in range(n):
            A, b = reference_qp(pos[t], nom[t], lam[t], robot=i, **kw)
            x, st = _solve(nom[t, i].copy(), A, b, solver)
            if st == OK:
                moves[t, i] = x
            elif worst == OK or st == INFEASIBLE:
                worst = st
        status[t] = worst
    return moves, status
