"""Step-size rules: the ``lambda_i`` of eq. 15 (the ``step_rule`` stage).

A rule maps the step sizes used at step ``k`` and the robots' errors at step
``k`` to the step sizes of step ``k + 1``. ``fixed`` keeps them (the paper's figs
3-6); ``adaptive`` is the paper's halving rule (section II, figs 7-11).
"""

from __future__ import annotations

from abc import abstractmethod
from typing import ClassVar

import numpy as np

from .options import Registry, Stage

__all__ = ["StepSizeRule", "FixedStep", "AdaptiveHalving", "STEP_RULES", "make_step_rule"]


class StepSizeRule(Stage):
    """Base class of step-size rules; :meth:`kernel` is the compiled engine's rule code."""

    kind: ClassVar[str] = "step_rule"

    @abstractmethod
    def update(self, step_sizes: np.ndarray, max_error: np.ndarray) -> np.ndarray:
        """Step sizes for the next step.

        Parameters
        ----------
        step_sizes : (n_trials, n_robots)   ``lambda_i`` used at step ``k``
        max_error : (n_trials, n_robots)   ``max_j xi_ij(k)`` over the neighbours robot ``i`` uses

        Returns
        -------
        ndarray, shape (n_trials, n_robots)
        """


class FixedStep(StepSizeRule):
    """``lambda_i`` never changes (the paper's figs 3-6)."""

    name: ClassVar[str] = "fixed"

    def kernel(self):
        return 0

    def update(self, step_sizes, max_error):
        return step_sizes


class AdaptiveHalving(StepSizeRule):
    """The paper's adaptive step size (section II, figs 7-11).

    After step ``k``'s move, if ``xi_ij(k) < 2 lambda_i`` for every neighbour
    ``j``, ``lambda_i`` is halved for the following steps; it may halve again.
    """

    name: ClassVar[str] = "adaptive"

    def kernel(self):
        return 1

    def update(self, step_sizes, max_error):
        return np.where(max_error < 2.0 * step_sizes, 0.5 * step_sizes, step_sizes)


#: The registered step-size rules.
STEP_RULES = Registry("step_rule", default="fixed")
STEP_RULES.register(FixedStep)
STEP_RULES.register(AdaptiveHalving)


def make_step_rule(rule="fixed") -> StepSizeRule:
    """The rule registered as ``rule`` (``"fixed"``, ``"adaptive"``), or ``rule`` itself."""
    return STEP_RULES.make(rule)
