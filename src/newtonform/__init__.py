"""newtonform: multi-robot formation control with Erkmen's potential functions
and Newton-Raphson iteration.

Arrays follow one convention: positions ``(n_robots, dim)``, trajectories
``(n_steps + 1, n_robots, dim)``, batches add a leading ``n_trials`` axis.
"""

from importlib.metadata import PackageNotFoundError, version

from ._tolerances import DEFAULT_TOLERANCE
from .exceptions import (
    FormationError,
    InputError,
    NewtonformError,
    SingularJacobianError,
    TargetFunctionError,
)
from .formation import Formation
from .graphs import with_graph
from .laws import LAWS, WEIGHTINGS, Law, make_law
from .navigation import NavigationResult, navigate
from .pipeline import Pipeline, build_pipeline
from .scenario import Scenario, load_scenario
from .schedule import Bernoulli
from .sensing import Sensing
from .shapes import get_formation, list_formations
from .simulation import DEFAULT_BOX, random_initial_positions, simulate, simulate_batch
from .step_size import AdaptiveHalving, FixedStep, StepSizeRule, make_step_rule
from .target_function import TargetFunction, pairwise_newton_step
from .trajectory import BatchResult, Trajectory

try:
    __version__ = version("newtonform")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

__all__ = [
    "AdaptiveHalving",
    "Bernoulli",
    "Pipeline",
    "Scenario",
    "Sensing",
    "StepSizeRule",
    "build_pipeline",
    "BatchResult",
    "LAWS",
    "Law",
    "DEFAULT_BOX",
    "DEFAULT_TOLERANCE",
    "FixedStep",
    "Formation",
    "FormationError",
    "InputError",
    "NavigationResult",
    "NewtonformError",
    "SingularJacobianError",
    "TargetFunction",
    "TargetFunctionError",
    "Trajectory",
    "WEIGHTINGS",
    "get_formation",
    "list_formations",
    "load_scenario",
    "make_law",
    "make_step_rule",
    "navigate",
    "pairwise_newton_step",
    "random_initial_positions",
    "simulate",
    "simulate_batch",
    "with_graph",
]
