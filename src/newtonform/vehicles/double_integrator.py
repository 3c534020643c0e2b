"""``double-integrator``: a robot with mass that tracks the law's waypoints with bounded acceleration.

State: each robot's body position ``p`` and velocity ``v`` (any dimension), and
its waypoint ``r``. The law runs on the waypoints (the paper's points, which a
low-level controller on each vehicle must reach, section IV): step ``k`` moves
``r(k + 1) = r(k) + m(k)``, and the body tracks the reference that runs from
``r(k)`` to ``r(k + 1)`` in one step, with ``p_ref = r(k)``, ``v_ref = m(k) /
dt`` and ``a_ref = 0`` (the law gives velocities, not accelerations):

    u = a_ref + k_d (v_ref - v) + k_p (p_ref - p),   k_p = omega_n^2, k_d = 2 omega_n

(critically damped), clipped to ``||u|| <= max_accel`` (the direction kept; a
clipped command counts as saturated) and held for the step (zero-order hold):
``p' = p + v dt + u dt^2 / 2``, ``v' = v + u dt``. The robots start at rest on
their waypoints. Keep ``omega_n dt`` at most about 0.5 (0.2 by default): the
sampled loop is stable only for ``omega_n dt < 2``.

The formation errors a run records (convergence, ``max_error``) and its
distances are those of the bodies; the lag ``||p - r||`` after each step is
reported as ``max_waypoint_lag``.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ..exceptions import ParameterError
from ..options import Option
from ._options import TIME_STEP
from .base import Vehicle, VehicleState, _fresh

__all__ = ["DoubleIntegrator", "tracking_command", "hold_step"]


def tracking_command(
    position: np.ndarray,
    velocity: np.ndarray,
    p_ref: np.ndarray,
    v_ref: np.ndarray,
    *,
    omega_n: float,
    max_accel: float,
    a_ref: np.ndarray | float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """The critically damped tracking acceleration, clipped in norm.

    ``u = a_ref + 2 omega_n (v_ref - v) + omega_n^2 (p_ref - p)``, scaled to
    norm ``max_accel`` where it is longer.

    Parameters
    ----------
    position, velocity, p_ref, v_ref : (..., dim)
    omega_n, max_accel : float
    a_ref : (..., dim) or float

    Returns
    -------
    u : (..., dim)
    saturated : (...) bool
        Where the clip acted.
    """
    u = a_ref + 2.0 * omega_n * (v_ref - velocity) + omega_n * omega_n * (p_ref - position)
    norm = np.sqrt((u * u).sum(axis=-1))
    saturated = norm > max_accel
    scale = np.where(saturated, max_accel / np.where(saturated, norm, 1.0), 1.0)
    return u * scale[..., None], saturated


def hold_step(
    position: np.ndarray, velocity: np.ndarray, accel: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Exact motion under the constant acceleration ``accel`` for ``dt``; all ``(..., dim)``."""
    return position + velocity * dt + 0.5 * accel * dt * dt, velocity + accel * dt


class DoubleIntegrator(Vehicle):
    """A double integrator that tracks its waypoint stream (module docstring)."""

    name: ClassVar[str] = "double-integrator"
    records: ClassVar[tuple[str, ...]] = ("velocities",)
    errors_of_bodies: ClassVar[bool] = True
    options = (
        TIME_STEP,
        Option(
            "omega_n",
            float,
            0.2,
            "natural frequency of the waypoint tracking",
            low=0.0,
            low_open=True,
        ),
        Option(
            "max_accel",
            float,
            math.inf,
            "limit on the acceleration's norm",
            low=0.0,
            low_open=True,
            allow_inf=True,
        ),
    )

    def __init__(self, **values):
        super().__init__(**values)
        a = self.values["omega_n"] * self.values["time_step"]
        if a >= 1.0:  # the sampled loop z' = A z (docs/vehicles.md) has a root of modulus >= 1
            raise ParameterError(
                "omega_n",
                f"vehicle {self.name!r}",
                f"times the time step must be below 1, where the sampled tracking loop is stable "
                f"(omega_n x time_step = {a:g}; the tracking error would grow every step)",
                self.values["omega_n"],
                noun="option",
            )

    def init_state(self, positions: np.ndarray, keys: np.ndarray) -> VehicleState:
        """At rest on the waypoints: bodies and waypoints ``positions``, velocities 0."""
        x = np.array(positions, dtype=float)
        return _fresh(x, x.copy(), velocity=np.zeros_like(x))

    def kernel(self):
        """``(2, (time_step, k_p, k_d, max_accel))``."""
        v = self.values
        wn = float(v["omega_n"])
        return 2, (float(v["time_step"]), wn * wn, 2.0 * wn, float(v["max_accel"]))

    def move(self, state: VehicleState, moves: np.ndarray) -> VehicleState:
        """Waypoints moved by ``moves`` ``(n_trials, n_robots, dim)``; the bodies track them for a step."""
        dt = float(self.values["time_step"])
        u, sat = tracking_command(
            state.bodies,
            state.velocity,
            state.points,
            moves / dt,
            omega_n=float(self.values["omega_n"]),
            max_accel=float(self.values["max_accel"]),
        )
        p, v = hold_step(state.bodies, state.velocity, u, dt)
        r = state.points + moves
        step = p - state.bodies
        lag = np.sqrt(((p - r) ** 2).sum(axis=-1)).max(axis=1)
        return state.replace(
            points=r,
            bodies=p,
            velocity=v,
            step_length=np.sqrt((step * step).sum(axis=-1)),
            n_saturated=state.n_saturated + sat.sum(axis=1),
            max_lag=np.maximum(state.max_lag, lag),
        )
