"""The schedule stage: which robots update in a step.

``bernoulli`` (the only schedule so far): each robot updates with probability
``update_prob`` per step, independently (a discrete-time Poisson clock, as in
randomized gossip); the others hold still and keep their step size.
``update_prob = 1`` is the paper's synchronous step (docs/paper-reading.md section 2). The
draws come from the trial's key (:mod:`newtonform._rng`).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from . import _rng
from .options import Option, Registry, Stage

__all__ = ["Bernoulli", "SCHEDULES"]


class Bernoulli(Stage):
    """Each robot updates in a step with probability ``update_prob`` (default 1: synchronous)."""

    kind: ClassVar[str] = "schedule"
    name: ClassVar[str] = "bernoulli"
    options: ClassVar[tuple] = (
        Option(
            "update_prob",
            float,
            1.0,
            "probability that a robot updates in a step (1: the paper's synchronous step)",
            low=0.0,
            high=1.0,
        ),
    )

    @property
    def update_prob(self) -> float:
        return self.values["update_prob"]

    @property
    def is_synchronous(self) -> bool:
        return self.update_prob >= 1.0

    def kernel(self):
        """``update_prob`` (every step of every robot draws only when it is below 1)."""
        return float(self.update_prob)

    def active(self, k: int, keys: np.ndarray, n_robots: int) -> np.ndarray:
        """Robots that update at step ``k``: bool ``(n_trials, n_robots)`` (NumPy reference)."""
        if self.is_synchronous:
            return np.ones((len(keys), n_robots), dtype=bool)
        u = _rng.uniform(
            np.asarray(keys, np.uint64)[:, None], k, np.arange(n_robots)[None], 0, _rng.STREAM_SCHEDULE
        )
        return u < self.update_prob


#: The registered schedules.
SCHEDULES = Registry("schedule", default="bernoulli")
SCHEDULES.register(Bernoulli)
