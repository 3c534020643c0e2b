"""The vehicle interface: a vehicle's state and how it follows the law's moves.

A vehicle model keeps a state per robot (a :class:`VehicleState`): the *points*
the law runs on (the single integrator's position, the unicycle's look-ahead
point, the double integrator's waypoint), the *bodies* (the robots' positions,
which are recorded and drawn), and the model's own fields (headings,
velocities). One step of the pipeline asks for a move of every point
(``law -> safety -> schedule``); :meth:`Vehicle.move` returns the state after it.

Shapes: ``points`` and ``bodies`` ``(n_trials, n_robots, dim)``, ``heading``
``(n_trials, n_robots)``, ``velocity`` ``(n_trials, n_robots, dim)``; the running
statistics ``n_saturated`` and ``max_lag`` ``(n_trials,)``.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from ..options import Stage

__all__ = ["Vehicle", "VehicleState"]


@dataclass(frozen=True)
class VehicleState:
    """The state of every robot's vehicle in a batch of trials.

    Attributes
    ----------
    points : (n_trials, n_robots, dim)
        Where the law runs (what the robots' sensing sees).
    bodies : (n_trials, n_robots, dim)
        The robots' positions (recorded as ``positions``).
    heading : (n_trials, n_robots) or None
        Unicycles only: radians in ``[-pi, pi)``.
    velocity : (n_trials, n_robots, dim) or None
        Double integrators only.
    step_length : (n_trials, n_robots)
        Distance each body travelled in the last move (0 at the start).
    n_saturated : (n_trials,) int64
        Commands the vehicle's limits cut so far, summed over steps and robots.
    max_lag : (n_trials,)
        Largest distance so far between a robot's controlled point after a move
        and the waypoint it was given (0 for single integrators).
    """

    points: np.ndarray
    bodies: np.ndarray
    heading: np.ndarray | None = None
    velocity: np.ndarray | None = None
    step_length: np.ndarray | None = None
    n_saturated: np.ndarray | None = None
    max_lag: np.ndarray | None = None

    def replace(self, **changes) -> VehicleState:
        """A copy with ``changes`` (``dataclasses.replace``)."""
        return replace(self, **changes)


class Vehicle(Stage):
    """Base class of vehicle models.

    Subclasses implement :meth:`move` (and :meth:`init_state` when their state
    holds more than the positions) and say how they run compiled through
    :meth:`kernel`. ``records`` names the extra fields a trajectory records
    (``"headings"``, ``"velocities"``); ``errors_of_bodies`` says whether the
    recorded formation errors are those of the bodies (double integrator) rather
    than those of the law's points (single integrator, unicycle).
    """

    kind: ClassVar[str] = "vehicle"
    records: ClassVar[tuple[str, ...]] = ()
    errors_of_bodies: ClassVar[bool] = False

    def check_dim(self, dim: int) -> None:
        """Raise InputError when the model cannot move in ``dim`` dimensions (any, by default)."""

    def init_state(self, positions: np.ndarray, keys: np.ndarray) -> VehicleState:
        """The state at step 0 from the bodies' ``positions`` ``(n_trials, n_robots, dim)``.

        ``keys`` ``(n_trials,)`` uint64 are the trials' random keys (for random
        initial conditions). The default: the points are the positions.
        """
        x = np.array(positions, dtype=float)
        return _fresh(x, x.copy())

    @abstractmethod
    def move(self, state: VehicleState, moves: np.ndarray) -> VehicleState:
        """The state after every point was asked to move by ``moves`` ``(n_trials, n_robots, dim)``."""

    @property
    def uses_keys(self) -> bool:
        """Whether :meth:`init_state` draws from the trials' keys (then a run needs a seed)."""
        return False


def _fresh(points: np.ndarray, bodies: np.ndarray, **fields) -> VehicleState:
    """A state at step 0: zero step lengths, saturation counts and lags."""
    n_trials, n = points.shape[:2]
    return VehicleState(
        points=points,
        bodies=bodies,
        step_length=np.zeros((n_trials, n)),
        n_saturated=np.zeros(n_trials, dtype=np.int64),
        max_lag=np.zeros(n_trials),
        **fields,
    )
