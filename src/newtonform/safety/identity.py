"""``none``: the identity safety filter (the law's moves pass unchanged)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..options import Stage

__all__ = ["NoFilter"]


class NoFilter(Stage):
    """The identity filter: robots make the moves their law asks for."""

    kind: ClassVar[str] = "safety"
    name: ClassVar[str] = "none"

    def kernel(self):
        """Code 0: the compiled engine applies no filter."""
        return 0

    def filter(self, positions: np.ndarray, moves: np.ndarray, step_sizes: np.ndarray) -> np.ndarray:
        """The filtered moves ``(n_trials, n_robots, dim)``: here ``moves`` itself."""
        return moves
