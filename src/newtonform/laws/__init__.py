"""Formation controllers and their registry.

``LAWS`` maps each method name (as used by the CLI and stored in results)
to its class; :func:`make_law` builds one by name.
"""

from __future__ import annotations

from ..exceptions import InputError
from ..formation import Formation
from .base import Law, StepOutput
from .consensus import Consensus
from .gradient import GradientDistance, GradientSquared
from .newton_pairwise import WEIGHTINGS, NewtonPairwise
from .newton_single import NewtonSingle

__all__ = [
    "LAWS",
    "Consensus",
    "GradientDistance",
    "GradientSquared",
    "Law",
    "NewtonPairwise",
    "NewtonSingle",
    "StepOutput",
    "WEIGHTINGS",
    "make_law",
    "register",
]

LAWS: dict[str, type[Law]] = {}


def register(cls: type[Law]) -> type[Law]:
    """Add a controller class to :data:`LAWS` under ``cls.name``."""
    LAWS[cls.name] = cls
    return cls


for _cls in (NewtonPairwise, NewtonSingle, GradientSquared, GradientDistance, Consensus):
    register(_cls)


def make_law(method: str, formation: Formation, **options) -> Law:
    """Build the controller registered as ``method`` for ``formation``.

    Options the method does not take are rejected, except ``weighting``, which
    only the weighted methods use and the others ignore when it is the default
    ``"error"``.
    """
    if method not in LAWS:
        raise InputError(f"unknown method {method!r}; choose one of: {', '.join(sorted(LAWS))}")
    cls = LAWS[method]
    if "weighting" in options and "weighting" not in cls.options:
        if options["weighting"] not in (None, "error"):
            raise InputError(f"method {method!r} takes no weighting; got {options['weighting']!r}")
        options = {k: v for k, v in options.items() if k != "weighting"}
    unknown = set(options) - set(cls.options)
    if unknown:
        raise InputError(f"method {method!r} takes no option(s) {', '.join(sorted(unknown))}")
    return cls(formation, **{k: v for k, v in options.items() if v is not None})
