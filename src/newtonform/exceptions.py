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
    "ParameterError",
    "UnknownOptionError",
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


class ParameterError(InputError):
    """A bad value of one named parameter or option, in the one message template.

    ``The '<param>' <noun> of <where> <requirement>. Got <value> instead.`` The parts
    stay readable as attributes, so that the command line names the flag the user
    typed (``--step-size must be ...``) instead of the Python name, without parsing
    the message: :meth:`render` writes the message with other names.

    Parameters
    ----------
    param : str
        The Python name (``step_size``, ``noise_std``).
    where : str or None
        The function or stage it belongs to (``simulate``, ``sensing 'standard'``); None
        when ``param`` is already what the user typed (a flag such as ``--step-size``).
    requirement : str
        What is wrong or required, starting with a verb (``must be a number in [0, 1]``).
    value : object, optional
        The value received (left out of the message when not given).
    noun : str
        ``parameter`` (a function's) or ``option`` (a stage's).
    names : sequence of str
        Other Python names the requirement mentions as ``{0}``, ``{1}``, ... (rendered
        as flags on the command line).
    """

    _UNSET = object()

    def __init__(self, param, where, requirement, value=_UNSET, *, noun="parameter", names=()):
        self.param = param
        self.where = where
        self.requirement = requirement
        self.value = value
        self.noun = noun
        self.names = tuple(names)
        super().__init__(self.render())

    def render(self, display=None) -> str:
        """The message with every name shown as ``display(name)`` (default: the Python message)."""
        if display is None and self.where is None:  # already named as the user typed it
            subject = self.param
            names = list(self.names)
        elif display is None:
            subject = f"The {self.param!r} {self.noun} of {self.where}"
            names = [repr(n) for n in self.names]
        else:
            subject = display(self.param)
            names = [display(n) for n in self.names]
        got = "" if self.value is ParameterError._UNSET else f" Got {self.value!r} instead."
        requirement = self.requirement.format(*names) if names else self.requirement
        return f"{subject} {requirement}.{got}"


class UnknownOptionError(ParameterError):
    """An option given to a stage that does not declare it; ``names`` are the ones it declares."""

    def __init__(self, param, where, names):
        super().__init__(param, where, "", noun="option", names=names)

    def render(self, display=None) -> str:
        show = display or repr
        options = ", ".join(show(n) for n in self.names) or "none"
        return f"{self.where} takes no option {show(self.param)}; its options are: {options}"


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
