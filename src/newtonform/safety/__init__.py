"""The safety stage: a filter between the law's moves and the vehicles.

``none`` (the default) passes the law's moves through unchanged; ``cbf``
(:class:`CbfFilter`, :mod:`newtonform.safety.cbf`) filters them through the barrier QP
each step. Both take the scene options (robot radius, world, reference path;
:mod:`newtonform.safety.scene`). The barrier
QP filter (:func:`filter_moves`, compiled, :mod:`newtonform.safety.qp`) and its
reference (:func:`reference_filter_moves`, a dense QP through DAQP or quadprog,
:mod:`newtonform.safety.reference`) are imported when first used, so that the
registry stays free of numba. See ``docs/safety.md`` for the guarantee and its
assumptions.
"""

from importlib import import_module

from ..options import Registry
from .cbf import CbfFilter
from .identity import NoFilter

__all__ = [
    "INFEASIBLE",
    "INFO_SIZE",
    "INVALID",
    "MAX_ITER",
    "OK",
    "RELAXED",
    "FilterStatus",
    "CbfFilter",
    "GRID_MIN_ROBOTS",
    "NoFilter",
    "SAFETY_FILTERS",
    "barrier_filter_trial",
    "cbf_filter_trial",
    "cbf_filter_trial_listed",
    "filter_moves",
    "obstacle_distance",
    "reference_filter_moves",
    "reference_qp",
    "speed_polytope",
    "workspace",
]

#: The registered safety filters.
SAFETY_FILTERS = Registry("safety", default="none")
SAFETY_FILTERS.register(NoFilter)
SAFETY_FILTERS.register(CbfFilter)

_LAZY = {
    "reference_filter_moves": ".reference",
    "reference_qp": ".reference",
    **{
        name: ".qp"
        for name in (
            "INFEASIBLE",
            "INFO_SIZE",
            "INVALID",
            "MAX_ITER",
            "OK",
            "RELAXED",
            "FilterStatus",
            "barrier_filter_trial",
            "cbf_filter_trial",
            "cbf_filter_trial_listed",
            "filter_moves",
            "GRID_MIN_ROBOTS",
            "obstacle_distance",
            "speed_polytope",
            "workspace",
        )
    },
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
