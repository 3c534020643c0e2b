"""``single-integrator``: the paper's robot, which reaches its waypoint in one step."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from .base import Vehicle, VehicleState

__all__ = ["SingleIntegrator"]


class SingleIntegrator(Vehicle):
    """``X_i(k+1) = X_i(k) + move_i`` (eq. 15): the waypoint is reached exactly."""

    name: ClassVar[str] = "single-integrator"

    def kernel(self):
        """Code 0: the compiled engine adds the move to the position."""
        return 0

    def move(self, state: VehicleState, moves: np.ndarray) -> VehicleState:
        """The points (and bodies) plus ``moves`` ``(n_trials, n_robots, dim)``."""
        x = state.points + moves
        return state.replace(points=x, bodies=x, step_length=np.sqrt(np.einsum("tik,tik->ti", moves, moves)))
