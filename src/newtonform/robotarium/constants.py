"""The Robotarium's physical constants (``rps`` 2.1.0, ``rps/robotarium_abc.py``).

Units: metres, seconds, radians. ``MAX_WHEEL_VELOCITY`` is each wheel's angular velocity
limit (rad/s), ``MAX_WHEEL_VELOCITY * WHEEL_RADIUS`` (0.2 m/s) its rim speed;
``BASE_LENGTH`` is the distance between the wheels (the axle).
"""

from __future__ import annotations

__all__ = [
    "TIME_STEP",
    "MAX_LINEAR_VELOCITY",
    "ROBOT_DIAMETER",
    "WHEEL_RADIUS",
    "BASE_LENGTH",
    "COLLISION_DIAMETER",
    "COLLISION_OFFSET",
    "BOUNDARIES",
    "MAX_WHEEL_VELOCITY",
    "MAX_ANGULAR_VELOCITY",
    "MAX_FORMATION_SIZE",
]

#: Seconds per iteration of an experiment.
TIME_STEP = 0.033
#: m/s.
MAX_LINEAR_VELOCITY = 0.2
#: m.
ROBOT_DIAMETER = 0.11
#: m.
WHEEL_RADIUS = 0.016
#: m, the distance between the wheels.
BASE_LENGTH = 0.11
#: m: two robots whose collision centres are this close or closer are "too close".
COLLISION_DIAMETER = 0.135
#: m: a robot's collision centre sits this far ahead of its centre.
COLLISION_OFFSET = 0.025
#: m, ``(x_min, x_max, y_min, y_max)``: the arena, 3.2 m x 2.0 m.
BOUNDARIES = (-1.6, 1.6, -1.0, 1.0)
#: rad/s, each wheel's angular velocity limit.
MAX_WHEEL_VELOCITY = MAX_LINEAR_VELOCITY / WHEEL_RADIUS
#: rad/s, the turn rate with one wheel at +limit and the other at -limit (as rps computes it).
MAX_ANGULAR_VELOCITY = 2.0 * (WHEEL_RADIUS / ROBOT_DIAMETER) * (MAX_LINEAR_VELOCITY / WHEEL_RADIUS)
#: m: the largest formation size (distance between the two farthest robots) that fits the
#: arena's 2.0 m height in any orientation with 0.3 m to spare on each side (newtonform's
#: choice for exported experiments, not an rps constant).
MAX_FORMATION_SIZE = (BOUNDARIES[3] - BOUNDARIES[2]) - 2 * 0.3
