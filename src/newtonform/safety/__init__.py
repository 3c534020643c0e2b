"""Safety filters between a formation law and the robots.

:func:`filter_moves` (compiled, :mod:`newtonform.safety.qp`) and its reference
:func:`reference_filter_moves` (dense QP through DAQP or quadprog, imported only when
called). See ``docs/safety.md`` for the guarantee and its assumptions.
"""

from .qp import (
    INFEASIBLE,
    INFO_SIZE,
    INVALID,
    MAX_ITER,
    OK,
    FilterStatus,
    cbf_filter_trial,
    filter_moves,
    obstacle_distance,
    speed_polytope,
    workspace,
)
from .reference import reference_filter_moves, reference_qp

__all__ = [
    "INFEASIBLE",
    "INFO_SIZE",
    "INVALID",
    "MAX_ITER",
    "OK",
    "FilterStatus",
    "cbf_filter_trial",
    "filter_moves",
    "obstacle_distance",
    "reference_filter_moves",
    "reference_qp",
    "speed_polytope",
    "workspace",
]
