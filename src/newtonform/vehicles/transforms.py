"""Maps between a single integrator's velocity and a unicycle's commands.

A unicycle at position ``p`` with heading ``theta`` moves as
``p' = v [cos theta, sin theta]``, ``theta' = omega``. Its *look-ahead point*
``p + l [cos theta, sin theta]`` is an exact single integrator (the near-identity
diffeomorphism of the Robotarium, ``rps/utilities/transformations.py``): with

    [v, omega] = diag(1, 1/l) R(theta)^T u

the look-ahead point moves with velocity ``u``. A formation law applied to the
look-ahead points therefore has the paper's closed loop, and each robot's
centre sits at distance ``l`` behind its point.

Shapes: positions and velocities ``(..., 2)``, headings and speeds ``(...)``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["look_ahead_point", "centre_from_look_ahead", "si_to_unicycle", "unicycle_to_si"]


def _heading_vectors(heading: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    heading = np.asarray(heading, dtype=float)
    return np.cos(heading), np.sin(heading)


def look_ahead_point(position: np.ndarray, heading: np.ndarray, distance: float) -> np.ndarray:
    """The point ``distance`` ahead of ``position`` along ``heading``, shape ``(..., 2)``."""
    c, s = _heading_vectors(heading)
    return np.asarray(position, dtype=float) + distance * np.stack([c, s], axis=-1)


def centre_from_look_ahead(point: np.ndarray, heading: np.ndarray, distance: float) -> np.ndarray:
    """Inverse of :func:`look_ahead_point`: the robot's centre, shape ``(..., 2)``."""
    return look_ahead_point(point, heading, -distance)


def si_to_unicycle(
    velocity: np.ndarray, heading: np.ndarray, distance: float
) -> tuple[np.ndarray, np.ndarray]:
    """Unicycle commands ``(v, omega)`` that move the look-ahead point with ``velocity``.

    ``v`` is the velocity's component along the heading, ``omega`` its
    component across the heading divided by the look-ahead ``distance``.
    """
    if not distance > 0:
        raise ValueError(f"the look-ahead distance must be positive, got {distance}")
    velocity = np.asarray(velocity, dtype=float)
    c, s = _heading_vectors(heading)
    forward = c * velocity[..., 0] + s * velocity[..., 1]
    across = -s * velocity[..., 0] + c * velocity[..., 1]
    return forward, across / distance


def unicycle_to_si(
    speed: np.ndarray, turn_rate: np.ndarray, heading: np.ndarray, distance: float
) -> np.ndarray:
    """Velocity of the look-ahead point under unicycle commands, shape ``(..., 2)``."""
    c, s = _heading_vectors(heading)
    speed = np.asarray(speed, dtype=float)
    across = distance * np.asarray(turn_rate, dtype=float)
    return np.stack([c * speed - s * across, s * speed + c * across], axis=-1)
