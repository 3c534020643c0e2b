"""``none``: the identity safety filter (the law's moves pass unchanged)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from .scene import SceneStage

__all__ = ["NoFilter"]


class NoFilter(SceneStage):
    """The identity filter: robots make the moves their law asks for.

    Its scene options (:mod:`newtonform.safety.scene`) still count: collisions are
    measured against ``robot_radius`` and the ``world``, and a ``path`` is followed.
    """

    kind: ClassVar[str] = "safety"
    name: ClassVar[str] = "none"

    def kernel(self):
        """Code 0 (the compiled engine applies no filter), or None when a scene option is set."""
        return 0 if self.scene_is_neutral else None

    def filter(self, positions: np.ndarray, moves: np.ndarray, step_sizes: np.ndarray) -> np.ndarray:
        """The filtered moves ``(n_trials, n_robots, dim)``: here ``moves`` itself."""
        return moves

    def filter_status(self, positions, moves, step_sizes, *, robot_radius=None, world=None):
        """``(moves, status)``: the moves unchanged, status 0 (OK) for every trial."""
        return moves, np.zeros(moves.shape[0], dtype=np.int64)
