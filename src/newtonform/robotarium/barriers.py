"""``rps``'s barrier certificates, solved exactly and compiled (``rps.utilities.barrier_certificates``).

Each function has ``rps`` 2.1.0's name, keywords and defaults, and its certificate
solves the QP that ``rps`` builds (``min ||v - dxi||^2`` over the ``2 x N`` velocities)::

    -2 (x_i - x_j)^T (v_i - v_j) <= gain h_ij^3,    h_ij = ||x_i - x_j||^2 - safety_radius^2
     n_w^T v_i                  <= 0.4 gain h_iw^3,  h_iw = (distance of x_i to wall w) - safety_radius / 2
     octagon rows                                    (the first face at magnitude_limit, the others at
                                                      magnitude_limit cos(pi / 8); all at the latter
                                                      with a boundary)

through :func:`newtonform.safety.barrier_filter_trial` (the cubic class-K function,
the Robotarium's octagon, walls), to the solver's 1e-12 relative KKT tolerance
(``rps`` stops cvxopt at 1e-2). Two differences, both where ``rps`` has no answer:
a QP that is infeasible (robots already overlapping and too close to separate at the
rate the rows ask for) has its violated rows relaxed minimally
(:mod:`newtonform.safety.exact`) where ``rps`` warns and returns zero velocities; and
nothing here warns. Fewer than two robots: the nominal input unchanged, as in ``rps``.
The unicycle certificates map to the projection points
(:mod:`newtonform.robotarium.transformations`) and use the safety radius
``safety_radius + 2 projection_distance``, as ``rps`` does; the obstacles of
``create_uni_barrier_certificate_with_boundary`` enter as ``rps`` enters them, as extra
points of the QP with zero nominal velocity.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable

import numpy as np

from ..exceptions import InputError
from ..safety.qp import INFO_SIZE, barrier_filter_trial, speed_polytope, workspace
from .transformations import create_si_to_uni_mapping, create_uni_to_si_mapping

__all__ = [
    "create_si_barrier_certificate",
    "create_si_barrier_certificate_with_boundary",
    "create_uni_barrier_certificate",
    "create_uni_barrier_certificate_with_boundary",
]

#: ``rps``'s wall gain relative to its pair gain.
WALL_GAIN_FACTOR = 0.4

_EMPTY = (np.zeros((0, 3)), np.zeros((0, 2, 2)), np.zeros((0, 1, 2)), np.zeros(0, dtype=np.int64))
_NO_PAIRS = np.empty(0, dtype=np.int64)


def _number(value, name: str, where: str, *, positive: bool = True) -> float:
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (positive and value <= 0) or value < 0:
        raise InputError(
            f"The '{name}' parameter of {where} must be a positive number. Got {value!r} instead."
        )
    return float(value)


def _boundary(points, default, where: str) -> np.ndarray:
    bp = np.asarray(default if points is None else points, dtype=float)
    if bp.shape != (4,) or not np.all(np.isfinite(bp)) or bp[1] <= bp[0] or bp[3] <= bp[2]:
        raise InputError(
            f"The 'boundary_points' parameter of {where} must be [x_min, x_max, y_min, y_max] with "
            f"x_min < x_max and y_min < y_max. Got {points!r} instead."
        )
    # rps's rows: +Y, -Y, +X, -X walls, each n^T v <= 0.4 gain (c - n^T x - safety_radius / 2)^3.
    return np.array([[0.0, 1.0, bp[3]], [0.0, -1.0, -bp[2]], [1.0, 0.0, bp[1]], [-1.0, 0.0, -bp[0]]])


class _SiQp:
    """The compiled QP of one ``rps`` single-integrator certificate (work arrays reused)."""

    def __init__(self, safety_radius, barrier_gain, magnitude_limit, walls, first_face_full):
        self.ds = safety_radius
        self.gain = barrier_gain
        self.limit = magnitude_limit
        self.walls = np.ascontiguousarray(walls)
        self.dirs, self.ratio = speed_polytope(2, 8)
        self.face_b = np.full(8, math.cos(math.pi / 8))
        if first_face_full:
            self.face_b[0] = 1.0
        self.info = np.zeros(INFO_SIZE, dtype=np.int64)
        self._work = {}

    def __call__(self, dxi, x, where: str) -> np.ndarray:
        dxi = np.asarray(dxi, dtype=float)
        x = np.asarray(x, dtype=float)
        if dxi.ndim != 2 or dxi.shape[0] != 2:
            raise InputError(f"The 'dxi' parameter of {where} must be 2xN. Got shape {dxi.shape} instead.")
        n = dxi.shape[1]
        if x.ndim != 2 or x.shape[0] < 2 or x.shape[1] != n:
            raise InputError(
                f"The 'x' parameter of {where} must be 2xN or 3xN with N = {n}. Got shape {x.shape}."
            )
        if n < 2:
            return dxi
        work = self._work.get(n)
        if work is None:
            work = self._work[n] = workspace(n, 2, self.walls.shape[0], 8)
        p = np.ascontiguousarray(x[:2].T)
        u = np.ascontiguousarray(dxi.T)
        out = np.empty((n, 2))
        barrier_filter_trial(
            p, u, np.full(n, self.limit), self.ds, self.ds / 2.0, 3.0, self.gain, self.gain,
            WALL_GAIN_FACTOR * self.gain, *_EMPTY, self.walls, self.dirs, self.face_b, self.ratio, True,
            False, True, 1e-12, 10_000, out, work[0], work[1], self.info, _NO_PAIRS, _NO_PAIRS,
        )  # fmt: skip
        return out.T.copy()


def create_si_barrier_certificate(safety_radius=0.15, barrier_gain=100.0, magnitude_limit=0.2) -> Callable:
    """Inter-robot collision avoidance for single integrators (``rps``'s function, exact).

    Parameters
    ----------
    safety_radius : float
        Distance kept between robot centres (m).
    barrier_gain : float
        Gain of the cubic class-K function (``rps``: per second, velocities in m/s).
    magnitude_limit : float
        Speed limit of the octagon (m/s).

    Returns
    -------
    barrier_certificate : callable ``(dxi (2, N), x (2 or 3, N)) -> (2, N)``
    """
    where = "create_si_barrier_certificate"
    qp = _SiQp(
        _number(safety_radius, "safety_radius", where),
        _number(barrier_gain, "barrier_gain", where),
        _number(magnitude_limit, "magnitude_limit", where),
        np.zeros((0, 3)),
        True,
    )

    def barrier_certificate(dxi, x):
        return qp(dxi, x, "barrier_certificate")

    return barrier_certificate


def create_si_barrier_certificate_with_boundary(
    safety_radius=0.15, barrier_gain=100.0, magnitude_limit=0.2, boundary_points=None
) -> Callable:
    """Inter-robot collisions and a rectangular boundary (``rps``'s function, exact).

    Parameters
    ----------
    safety_radius, barrier_gain, magnitude_limit : float
        As :func:`create_si_barrier_certificate`.
    boundary_points : (4,) array-like, optional
        ``[x_min, x_max, y_min, y_max]``; default ``[-1.7, 1.7, -1.1, 1.1]`` (``rps``'s).

    Returns
    -------
    barrier_certificate : callable ``(dxi (2, N), x (2 or 3, N)) -> (2, N)``
    """
    where = "create_si_barrier_certificate_with_boundary"
    qp = _SiQp(
        _number(safety_radius, "safety_radius", where),
        _number(barrier_gain, "barrier_gain", where),
        _number(magnitude_limit, "magnitude_limit", where),
        _boundary(boundary_points, [-1.7, 1.7, -1.1, 1.1], where),
        False,
    )

    def barrier_certificate(dxi, x):
        return qp(dxi, x, "barrier_certificate")

    return barrier_certificate


def create_uni_barrier_certificate(
    barrier_gain=100.0, safety_radius=0.15, projection_distance=0.05, velocity_magnitude_limit=0.2
) -> Callable:
    """Inter-robot collision avoidance for unicycles, on their projection points (``rps``'s function).

    Returns
    -------
    barrier_unicycle : callable ``(dxu (2, N), x (3, N)) -> dxu_safe (2, N)``
    """
    where = "create_uni_barrier_certificate"
    d = _number(projection_distance, "projection_distance", where)
    si_uni_dyn, uni_si_states = create_si_to_uni_mapping(projection_distance=d)
    uni_si_dyn, _ = create_uni_to_si_mapping(projection_distance=d)
    si_barrier = create_si_barrier_certificate(
        safety_radius=_number(safety_radius, "safety_radius", where) + 2 * d,
        barrier_gain=barrier_gain,
        magnitude_limit=velocity_magnitude_limit,
    )

    def barrier_unicycle(dxu, x):
        dxu = np.asarray(dxu, dtype=float)
        if dxu.ndim != 2 or dxu.shape[1] < 2:
            return dxu
        return si_uni_dyn(si_barrier(uni_si_dyn(dxu, x), uni_si_states(x)), x)

    return barrier_unicycle


def create_uni_barrier_certificate_with_boundary(
    safety_radius=0.12,
    barrier_gain=150.0,
    projection_distance=0.03,
    velocity_magnitude_limit=0.2,
    boundary_points=None,
) -> Callable:
    """Unicycles kept apart, off obstacle points and inside a rectangle (``rps``'s function).

    ``boundary_points`` default ``[-1.6, 1.6, -1.0, 1.0]`` (``rps``'s).

    Returns
    -------
    barrier_unicycle : callable ``(dxu (2, N), x (3, N), obstacles (2, M) or None) -> (2, N)``
        The obstacles are points kept ``safety_radius + 2 projection_distance`` from the
        projection points; as in ``rps`` they are variables of the QP with zero nominal
        velocity, whose solved velocities are dropped.
    """
    where = "create_uni_barrier_certificate_with_boundary"
    d = _number(projection_distance, "projection_distance", where)
    si_uni_dyn, uni_si_states = create_si_to_uni_mapping(projection_distance=d)
    uni_si_dyn, _ = create_uni_to_si_mapping(projection_distance=d)
    si_barrier = create_si_barrier_certificate_with_boundary(
        safety_radius=_number(safety_radius, "safety_radius", where) + 2 * d,
        barrier_gain=barrier_gain,
        magnitude_limit=velocity_magnitude_limit,
        boundary_points=np.array([-1.6, 1.6, -1.0, 1.0]) if boundary_points is None else boundary_points,
    )

    def barrier_unicycle(dxu, x, obstacles=None):
        dxu = np.asarray(dxu, dtype=float)
        if dxu.ndim != 2 or dxu.shape[1] < 2:
            return dxu
        n = dxu.shape[1]
        xi = uni_si_states(x)
        dxi = uni_si_dyn(dxu, x)
        if obstacles is not None and np.asarray(obstacles).size > 0:
            obs = np.asarray(obstacles, dtype=float)
            if obs.ndim != 2 or obs.shape[0] != 2:
                raise InputError(
                    f"The 'obstacles' parameter of barrier_unicycle must be 2xM. Got shape {obs.shape}."
                )
            xi = np.hstack((xi, obs))
            dxi = np.hstack((dxi, np.zeros((2, obs.shape[1]))))
        return si_uni_dyn(si_barrier(dxi, xi)[:, :n], x)

    return barrier_unicycle
