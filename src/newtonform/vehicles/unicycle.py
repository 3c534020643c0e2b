"""``unicycle``: a differential-drive robot steered through its look-ahead point.

State: each robot's centre ``c`` and heading ``theta``. The law runs on the
*look-ahead points* ``p = c + l [cos theta, sin theta]`` (the near-identity map
of the Robotarium, :mod:`newtonform.vehicles.transforms`): the move ``m`` the law
asks of a point becomes the velocity ``u = m / time_step`` and the commands

    v = e_fwd . u,        omega = (e_perp . u) / l

which move the point with velocity ``u`` (exactly, in continuous time). The
commands are then limited (:func:`limit_commands`): ``|v| <= max_speed``,
``|omega| <= max_turn_rate`` and wheel speeds ``|v +- omega wheel_base / 2| <=
max_wheel_speed``; when a limit binds, ``v`` and ``omega`` are scaled down
together by the one factor that meets every limit, so the ratio of the wheel
speeds and the direction of the point's motion are kept (the point moves less,
never elsewhere), and the command counts as saturated (``wheel_limit="scale-both"``; the
Robotarium clips each wheel on its own instead, ``limit_commands(...,
wheel_limit="clip-each")``, which the vehicle does not offer). The robot then moves
with the constant commands for ``time_step`` along the exact arc
(:func:`integrate_unicycle`). Over a finite step the heading turns, so the point
lands about ``(|v| + l |omega|) |omega| dt^2 / 2`` from its waypoint even without
saturation; that distance is the *lag* the results report (``max_waypoint_lag``).

Units are the paper's: a step moves a point by at most ``lambda = 0.01`` and
formations span a few units; ``look_ahead`` 0.05 (Robotarium's projection
distance, about half a robot diameter) keeps the centres within 0.05 of the
points. ``time_step`` 1 makes speeds distances per step. The robots' initial
positions are their centres; their headings are ``initial_heading`` or, by
default, uniform in ``[-pi, pi)`` from the trial's random key (the run's seed).
Two-dimensional formations only.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from .._rng import STREAM_HEADING, uniform
from ..exceptions import InputError
from ..options import Option
from ._options import TIME_STEP
from .base import Vehicle, VehicleState, _fresh
from .transforms import look_ahead_point, si_to_unicycle

__all__ = ["Unicycle", "WHEEL_LIMITS", "limit_commands", "integrate_unicycle", "wrap_angle"]

#: Below this half turn per step the arc's chord factor sin(h)/h is its Taylor series.
_SMALL_TURN = 1e-4


def wrap_angle(theta: np.ndarray) -> np.ndarray:
    """Angles ``theta`` (any shape) wrapped to ``[-pi, pi)``."""
    two_pi = 2.0 * math.pi
    return theta - two_pi * np.floor((theta + math.pi) / two_pi)


#: Choices of ``wheel_limit`` (:func:`limit_commands`): how a wheel-speed limit is met.
#: ``scale-both`` scales ``v`` and ``omega`` down by one factor (the wheels' ratio and the
#: direction of motion are kept: newtonform's rule); ``clip-each`` clips each wheel's speed
#: on its own (the Robotarium's ``rps`` thresholding, ``ARobotarium._threshold``: the robot
#: may turn more or less than asked).
WHEEL_LIMITS = ("scale-both", "clip-each")


def limit_commands(
    speed: np.ndarray,
    turn_rate: np.ndarray,
    *,
    max_speed: float,
    max_turn_rate: float,
    wheel_base: float,
    max_wheel_speed: float,
    wheel_limit: str = "scale-both",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Commands ``(v, omega)`` (same shapes) limited in speed, turn rate and wheel speed.

    ``wheel_limit="scale-both"`` (the default, what the ``unicycle`` vehicle does): ``v``
    and ``omega`` are multiplied by the one factor ``min(1, max_speed / |v|,
    max_turn_rate / |omega|, max_wheel_speed / max(|v + omega b / 2|, |v - omega b /
    2|))`` with ``b = wheel_base``: both wheels slow down together, so the direction of
    the motion is kept.

    ``wheel_limit="clip-each"``: as the Robotarium's simulator ``rps`` does, each wheel's
    rim speed ``v -+ omega b / 2`` is clipped to ``[-max_wheel_speed, max_wheel_speed]``
    on its own and the commands are rebuilt from the clipped wheels; then ``v`` and
    ``omega`` are clipped to their own limits (``rps`` has none beyond the wheels').
    With ``max_wheel_speed = 0.2`` m/s (``rps``'s ``MAX_WHEEL_VELOCITY * WHEEL_RADIUS``)
    and ``wheel_base = 0.11`` m this equals ``rps``'s ``_threshold``.

    Parameters
    ----------
    speed, turn_rate : ndarray
        ``v`` (length per time) and ``omega`` (rad per time), any shape.
    max_speed, max_turn_rate, max_wheel_speed : float
        The limits (``inf`` for none); wheel speeds are rim speeds (length per time).
    wheel_base : float
        The distance between the wheels.
    wheel_limit : {"scale-both", "clip-each"}

    Returns
    -------
    speed, turn_rate : ndarray
        The limited commands.
    saturated : ndarray of bool
        Where a limit changed the commands.
    """
    if wheel_limit not in WHEEL_LIMITS:
        raise InputError(
            f"The 'wheel_limit' parameter of limit_commands must be one of "
            f"{', '.join(map(repr, WHEEL_LIMITS))}. Got {wheel_limit!r} instead."
        )
    v = np.asarray(speed, dtype=float)
    w = np.asarray(turn_rate, dtype=float)
    half = 0.5 * wheel_base
    if wheel_limit == "clip-each":
        left = np.clip(v - half * w, -max_wheel_speed, max_wheel_speed)
        right = np.clip(v + half * w, -max_wheel_speed, max_wheel_speed)
        v2 = np.clip(0.5 * (left + right), -max_speed, max_speed)
        w2 = np.clip((right - left) / wheel_base, -max_turn_rate, max_turn_rate)
        saturated = (np.abs(v - half * w) > max_wheel_speed) | (np.abs(v + half * w) > max_wheel_speed)
        saturated |= (np.abs(0.5 * (left + right)) > max_speed) | (
            np.abs((right - left) / wheel_base) > max_turn_rate
        )
        v2 = np.where(saturated, v2, v)
        w2 = np.where(saturated, w2, w)
        return v2, w2, saturated
    wheel = np.maximum(np.abs(v + half * w), np.abs(v - half * w))
    with np.errstate(divide="ignore"):
        factor = np.minimum(
            np.minimum(max_speed / np.abs(v), max_turn_rate / np.abs(w)), max_wheel_speed / wheel
        )
    saturated = factor < 1.0
    factor = np.where(saturated, factor, 1.0)
    return v * factor, w * factor, saturated


def integrate_unicycle(
    centre: np.ndarray, heading: np.ndarray, speed: np.ndarray, turn_rate: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """The exact motion of a unicycle under constant commands for a time ``dt``.

    ``c' = c + v dt sinc(omega dt / 2) [cos, sin](theta + omega dt / 2)``,
    ``theta' = theta + omega dt`` (the arc of radius ``v / omega``; a straight
    segment when ``omega = 0``).

    Parameters
    ----------
    centre : (..., 2)
    heading, speed, turn_rate : (...)
    dt : float

    Returns
    -------
    centre : (..., 2)
    heading : (...)
        Wrapped to ``[-pi, pi)``.
    """
    h = 0.5 * np.asarray(turn_rate, dtype=float) * dt
    small = np.abs(h) < _SMALL_TURN
    safe = np.where(small, 1.0, h)
    chord = np.where(small, 1.0 - h * h / 6.0, np.sin(safe) / safe)
    mid = np.asarray(heading, dtype=float) + h
    s = np.asarray(speed, dtype=float) * dt * chord
    c = np.asarray(centre, dtype=float) + np.stack([s * np.cos(mid), s * np.sin(mid)], axis=-1)
    return c, wrap_angle(mid + h)


class Unicycle(Vehicle):
    """A unicycle (differential drive) whose look-ahead point follows the law (module docstring)."""

    name: ClassVar[str] = "unicycle"
    records: ClassVar[tuple[str, ...]] = ("headings",)
    options = (
        Option(
            "look_ahead",
            float,
            0.05,
            "distance of the controlled point ahead of the centre",
            low=0.0,
            low_open=True,
        ),
        TIME_STEP,
        Option(
            "max_speed",
            float,
            math.inf,
            "limit on the forward speed |v|",
            low=0.0,
            low_open=True,
            allow_inf=True,
        ),
        Option(
            "max_turn_rate",
            float,
            math.inf,
            "limit on the turn rate |omega| (rad per time)",
            low=0.0,
            low_open=True,
            allow_inf=True,
        ),
        Option("wheel_base", float, 0.1, "distance between the wheels", low=0.0, low_open=True),
        Option(
            "max_wheel_speed",
            float,
            math.inf,
            "limit on each wheel's rim speed",
            low=0.0,
            low_open=True,
            allow_inf=True,
        ),
        Option(
            "initial_heading",
            float,
            None,
            "every robot's heading at step 0 in radians (default: random from the seed)",
            low=-math.pi,
            high=math.pi,
        ),
    )

    @property
    def look_ahead(self) -> float:
        return float(self.values["look_ahead"])

    @property
    def uses_keys(self) -> bool:
        return self.values["initial_heading"] is None

    def check_dim(self, dim: int) -> None:
        """The unicycle moves in the plane: InputError for ``dim != 2``."""
        if dim != 2:
            raise InputError(
                f"vehicle 'unicycle' moves in the plane: the formation must be 2-D, got {dim}-D; "
                "use 'single-integrator' or 'double-integrator' in other dimensions"
            )

    def initial_headings(self, keys: np.ndarray, n_robots: int) -> np.ndarray:
        """Headings ``(n_trials, n_robots)`` at step 0: the option's, or uniform from the trials' keys."""
        keys = np.asarray(keys, dtype=np.uint64)
        fixed = self.values["initial_heading"]
        if fixed is not None:
            return np.full((len(keys), n_robots), float(fixed))
        u = uniform(keys[:, None], 0, np.arange(n_robots)[None, :], 0, STREAM_HEADING)
        return wrap_angle(2.0 * math.pi * u - math.pi)

    def init_state(self, positions: np.ndarray, keys: np.ndarray, headings=None) -> VehicleState:
        """Centres ``positions`` ``(n_trials, n_robots, 2)`` and their headings at step 0.

        ``headings`` ``(n_trials, n_robots)`` (radians, wrapped to ``[-pi, pi)``) gives each
        robot's own; without it they come from :meth:`initial_headings`.
        """
        centre = np.array(positions, dtype=float)
        self.check_dim(centre.shape[-1])
        if headings is None:
            heading = self.initial_headings(keys, centre.shape[1])
        else:
            heading = wrap_angle(np.array(np.broadcast_to(headings, centre.shape[:2]), dtype=float))
        return _fresh(look_ahead_point(centre, heading, self.look_ahead), centre, heading=heading)

    def kernel(self):
        """``(1, (l, time_step, max_speed, max_turn_rate, wheel_base / 2, max_wheel_speed))``."""
        v = self.values
        return 1, (
            float(v["look_ahead"]),
            float(v["time_step"]),
            float(v["max_speed"]),
            float(v["max_turn_rate"]),
            0.5 * float(v["wheel_base"]),
            float(v["max_wheel_speed"]),
        )

    def move(self, state: VehicleState, moves: np.ndarray) -> VehicleState:
        """Each look-ahead point asked to move by ``moves`` ``(n_trials, n_robots, 2)``."""
        v = self.values
        dt, ahead = float(v["time_step"]), self.look_ahead
        speed, turn = si_to_unicycle(np.asarray(moves, dtype=float) / dt, state.heading, ahead)
        speed, turn, sat = limit_commands(
            speed,
            turn,
            max_speed=v["max_speed"],
            max_turn_rate=v["max_turn_rate"],
            wheel_base=v["wheel_base"],
            max_wheel_speed=v["max_wheel_speed"],
        )
        centre, heading = integrate_unicycle(state.bodies, state.heading, speed, turn, dt)
        points = look_ahead_point(centre, heading, ahead)
        lag = np.sqrt((((state.points + moves) - points) ** 2).sum(axis=-1)).max(axis=1)
        return state.replace(
            points=points,
            bodies=centre,
            heading=heading,
            step_length=np.abs(speed) * dt,
            n_saturated=state.n_saturated + sat.sum(axis=1),
            max_lag=np.maximum(state.max_lag, lag),
        )
