"""Formation laws (the law stage of the pipeline) and their registry.

``LAWS`` maps each method name (as used by the CLI and stored in results)
to its class; :func:`make_law` builds one by name.
"""

from __future__ import annotations

from ..exceptions import InputError
from ..formation import Formation
from ..options import Registry
from .base import CompiledLaw, Law, StepOutput
from .consensus import Consensus
from .gradient import GradientDistance, GradientSquared
from .newton_pairwise import WEIGHTINGS, NewtonPairwise
from .newton_robust import NewtonRobust
from .newton_single import NewtonSingle

__all__ = [
    "LAWS",
    "CompiledLaw",
    "Consensus",
    "GradientDistance",
    "GradientSquared",
    "Law",
    "NewtonPairwise",
    "NewtonRobust",
    "NewtonSingle",
    "StepOutput",
    "WEIGHTINGS",
    "make_law",
    "register",
]

#: The registered laws (``method`` names); the default is the paper's.
LAWS = Registry("law", default="newton-pairwise", label="method")

#: Register a law class under its ``name`` (a class decorator).
register = LAWS.register

for _cls in (NewtonPairwise, NewtonSingle, GradientSquared, GradientDistance, Consensus, NewtonRobust):
    register(_cls)


def make_law(method, formation: Formation, **options) -> Law:
    """The law registered as ``method`` (or ``method`` itself, a :class:`Law`) for ``formation``.

    ``options`` must be options the law declares (``LAWS[method].options``).
    """
    if isinstance(method, Law):
        if options:
            raise InputError(f"options {', '.join(sorted(options))} were given with a law object")
        return method
    return LAWS.make(method, build=lambda cls, opts: cls(formation, **opts), **options)
