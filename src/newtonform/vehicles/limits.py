"""Command limits of differential-drive robots driven through their look-ahead points.

:class:`CommandLimits` holds a robot's limits (forward speed, turn rate, wheel speed)
and how a wheel limit is met (:data:`~newtonform.vehicles.unicycle.WHEEL_LIMITS`):
``scale-both`` keeps the direction of motion (newtonform's rule), ``clip-each`` clips
each wheel on its own (the Robotarium's). :meth:`CommandLimits.robotarium` gives the
Robotarium's numbers (``rps`` 2.1.0). :meth:`newtonform.stream.FormationController.commands`
uses them to turn the law's waypoints into wheel-safe commands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validation import check_choice, check_float
from .transforms import look_ahead_point, si_to_unicycle
from .unicycle import WHEEL_LIMITS, limit_commands

__all__ = ["CommandLimits", "unicycle_commands"]


@dataclass(frozen=True)
class CommandLimits:
    """Limits on a unicycle's commands, in one unit of length and time (e.g. m and s).

    Parameters
    ----------
    max_speed : float, default inf
        ``|v|``, length per time.
    max_turn_rate : float, default inf
        ``|omega|``, rad per time.
    wheel_base : float, default 0.11
        The distance between the wheels.
    max_wheel_speed : float, default inf
        Each wheel's rim speed, length per time.
    wheel_limit : {"scale-both", "clip-each"}, default "scale-both"
        How the limits are met (:func:`newtonform.vehicles.unicycle.limit_commands`).
    look_ahead : float, default 0.05
        The distance of the controlled point ahead of the robot's centre.
    """

    max_speed: float = math.inf
    max_turn_rate: float = math.inf
    wheel_base: float = 0.11
    max_wheel_speed: float = math.inf
    wheel_limit: str = "scale-both"
    look_ahead: float = 0.05

    def __post_init__(self):
        where = "CommandLimits"
        for name in ("max_speed", "max_turn_rate", "max_wheel_speed"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value == math.inf):
                check_float(value, name, where, low=0.0, low_open=True)
        check_float(self.wheel_base, "wheel_base", where, low=0.0, low_open=True)
        check_float(self.look_ahead, "look_ahead", where, low=0.0, low_open=True)
        check_choice(self.wheel_limit, "wheel_limit", where, WHEEL_LIMITS)

    @classmethod
    def robotarium(cls, wheel_limit: str = "clip-each", look_ahead: float = 0.05) -> CommandLimits:
        """The Robotarium's GRITSbots (``rps`` 2.1.0), in metres and seconds.

        Wheel rim speed ``MAX_WHEEL_VELOCITY * WHEEL_RADIUS = 0.2`` m/s, wheel base
        ``BASE_LENGTH = 0.11`` m, each wheel clipped on its own as ``rps`` does (no
        separate speed or turn-rate limit: the wheels' bound ``|v| <= 0.2`` m/s and
        ``|omega| <= 3.64`` rad/s).
        """
        from ..robotarium import constants as C

        return cls(
            wheel_base=C.BASE_LENGTH,
            max_wheel_speed=C.MAX_WHEEL_VELOCITY * C.WHEEL_RADIUS,
            wheel_limit=wheel_limit,
            look_ahead=look_ahead,
        )

    def apply(self, speed: np.ndarray, turn_rate: np.ndarray):
        """``(v, omega, saturated)`` limited: :func:`~newtonform.vehicles.unicycle.limit_commands`."""
        return limit_commands(
            speed,
            turn_rate,
            max_speed=self.max_speed,
            max_turn_rate=self.max_turn_rate,
            wheel_base=self.wheel_base,
            max_wheel_speed=self.max_wheel_speed,
            wheel_limit=self.wheel_limit,
        )


def unicycle_commands(poses: np.ndarray, waypoints: np.ndarray, time_step: float, limits: CommandLimits):
    """Commands that drive each robot's look-ahead point to its waypoint in ``time_step``.

    Parameters
    ----------
    poses : ndarray, shape (..., n_robots, 3)
        ``(x, y, theta)`` of each robot's centre.
    waypoints : ndarray, shape (..., n_robots, 2)
        Where the look-ahead points should be after ``time_step``.
    time_step : float
    limits : CommandLimits

    Returns
    -------
    speed, turn_rate : ndarray, shape (..., n_robots)
        The limited ``v`` and ``omega``.
    saturated : ndarray of bool, shape (..., n_robots)
    """
    poses = np.asarray(poses, dtype=float)
    points = look_ahead_point(poses[..., :2], poses[..., 2], limits.look_ahead)
    u = (np.asarray(waypoints, dtype=float) - points) / time_step
    v, w = si_to_unicycle(u, poses[..., 2], limits.look_ahead)
    return limits.apply(v, w)
