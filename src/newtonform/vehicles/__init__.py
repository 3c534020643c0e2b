"""The vehicle stage: how a robot's body follows the waypoint its law gives it.

The paper's method is independent of the vehicle dynamics (section IV): its
points are waypoints. ``single-integrator`` (the default, the paper's model)
moves each robot exactly to its waypoint.
"""

from ..options import Registry
from .base import Vehicle
from .single_integrator import SingleIntegrator

__all__ = ["Vehicle", "SingleIntegrator", "VEHICLES"]

#: The registered vehicle models.
VEHICLES = Registry("vehicle", default="single-integrator")
VEHICLES.register(SingleIntegrator)
