"""The vehicle stage: how a robot's body follows the waypoint its law gives it.

The paper's method is independent of the vehicle dynamics (section IV): its
points are waypoints. ``single-integrator`` (the default, the paper's model)
moves each robot exactly to its waypoint; ``unicycle`` steers a differential
drive through its look-ahead point (the law runs on those points);
``double-integrator`` tracks the waypoints with bounded acceleration. One file
each; ``docs/vehicles.md`` describes them.
"""

from ..options import Registry
from .base import Vehicle, VehicleState
from .double_integrator import DoubleIntegrator
from .single_integrator import SingleIntegrator
from .unicycle import Unicycle

__all__ = ["Vehicle", "VehicleState", "SingleIntegrator", "Unicycle", "DoubleIntegrator", "VEHICLES"]

#: The registered vehicle models.
VEHICLES = Registry("vehicle", default="single-integrator")
VEHICLES.register(SingleIntegrator)
VEHICLES.register(Unicycle)
VEHICLES.register(DoubleIntegrator)
