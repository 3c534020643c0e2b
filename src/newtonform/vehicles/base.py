"""The vehicle interface."""

from __future__ import annotations

from abc import abstractmethod
from typing import ClassVar

import numpy as np

from ..options import Stage

__all__ = ["Vehicle"]


class Vehicle(Stage):
    """Base class of vehicle models.

    :meth:`move` maps the positions ``(n_trials, n_robots, dim)`` and the moves
    asked for (the waypoints minus the positions, same shape) to the new
    positions. :meth:`kernel` gives the compiled engine's code for the model.
    """

    kind: ClassVar[str] = "vehicle"

    @abstractmethod
    def move(self, positions: np.ndarray, moves: np.ndarray) -> np.ndarray:
        """New positions ``(n_trials, n_robots, dim)`` after the ``moves`` asked for."""
