"""The controller interface shared by every formation law.

A controller is bound to one :class:`~newtonform.formation.Formation` and maps a
batch of positions to the moves of one synchronous step (every robot moves from
the step-``k`` positions, NOTES.md section 2).

Shapes: positions ``(n_trials, n_robots, dim)``; step sizes
``(n_trials, n_robots)``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..exceptions import InputError
from ..formation import Formation

__all__ = ["Law", "StepOutput"]


@dataclass
class StepOutput:
    """What one controller step produces for a batch.

    Attributes
    ----------
    displacement : ndarray, shape (n_trials, n_robots, dim)
        The move of each robot; its norm is at most the robot's step size.
    max_error : ndarray, shape (n_trials, n_robots)
        ``max_j xi_ij(k)`` over robot ``i``'s neighbours (eq. 18), from the
        step-``k`` positions.
    min_distance : ndarray, shape (n_trials,)
        Smallest distance between any two robots at step ``k``.
    n_degenerate : ndarray of int, shape (n_trials,)
        Pairs (or robots) whose update was degenerate at step ``k``: singular
        Jacobians, coincident robots, interpolation nodes that coincide.
    """

    displacement: np.ndarray
    max_error: np.ndarray
    min_distance: np.ndarray
    n_degenerate: np.ndarray


class Law(ABC):
    """Base class of formation controllers.

    Subclasses set ``name`` (the registry and CLI name), may set ``min_dim``,
    and implement :meth:`_step`. :meth:`step` validates its input first.

    Parameters
    ----------
    formation : Formation
        The formation to reach.
    """

    name: ClassVar[str] = ""
    min_dim: ClassVar[int] = 1
    #: Option names the controller accepts, with their allowed values (or None).
    options: ClassVar[dict[str, tuple | None]] = {}

    def __init__(self, formation: Formation):
        if not isinstance(formation, Formation):
            raise InputError(f"{self.name} needs a Formation; got {type(formation).__name__}")
        if formation.dim < self.min_dim:
            raise InputError(
                f"{self.name} needs dim >= {self.min_dim}; formation {formation.name!r} is {formation.dim}-D"
            )
        self.formation = formation

    @property
    def config(self) -> dict:
        """The controller's options, as recorded in results."""
        return {}

    def step(self, positions: np.ndarray, step_sizes: np.ndarray) -> StepOutput:
        """One synchronous step of every robot in every trial.

        Parameters
        ----------
        positions : ndarray, shape (n_trials, n_robots, dim)
        step_sizes : ndarray, shape (n_trials, n_robots)
            ``lambda_i`` of each robot.

        Returns
        -------
        StepOutput
        """
        f = self.formation
        if positions.ndim != 3 or positions.shape[1:] != (f.n_robots, f.dim):
            raise InputError(
                f"positions must have shape (n_trials, {f.n_robots}, {f.dim}); got {positions.shape}"
            )
        if step_sizes.shape != positions.shape[:2]:
            raise InputError(f"step_sizes must have shape {positions.shape[:2]}; got {step_sizes.shape}")
        return self._step(positions, step_sizes)

    @abstractmethod
    def _step(self, positions: np.ndarray, step_sizes: np.ndarray) -> StepOutput:
        """Compute the step; inputs are already validated."""

    def __repr__(self) -> str:
        opts = "".join(f", {k}={v!r}" for k, v in self.config.items())
        return f"{type(self).__name__}({self.formation.name!r}{opts})"
