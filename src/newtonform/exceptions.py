"""Exceptions raised by newtonform.

Every exception subclasses a builtin so callers can catch either the specific
newtonform class or the builtin it refines (``ValueError`` for bad input).
"""

__all__ = [
    "NewtonformError",
    "FormationError",
    "TargetFunctionError",
    "InputError",
    "OutputError",
    "SingularJacobianError",
    "NonRigidFormationWarning",
]


class NewtonformError(Exception):
    """Base class of all newtonform errors."""


class InputError(NewtonformError, ValueError):
    """A user-supplied value (argument, file, CSV cell) is invalid."""


class OutputError(NewtonformError, OSError):
    """An output file could not be written (full disk, no permission); the message names it.

    Nothing was written under that name: an earlier complete file there is kept.
    """


class FormationError(InputError):
    """A formation specification is malformed or not realizable."""


class TargetFunctionError(InputError):
    """A target set cannot define Erkmen's target function (eq. 1-8)."""


class SingularJacobianError(NewtonformError, ArithmeticError):
    """The Jacobian of a target function is singular at the evaluation point."""


class NonRigidFormationWarning(UserWarning):
    """The formation's graph is not infinitesimally rigid at its template.

    Its controlled distances do not hold the shape: the robots can end in other shapes
    with every controlled distance right. Issued once per ``simulate`` /
    ``simulate_batch`` call and once per formation of a sweep.
    """
