"""Stages of the step pipeline, their options and their registries.

One step of a simulation is a pipeline of small strategy objects, one *stage*
of each kind (docs/paper-reading.md sections 2 and 5)::

    sensing -> law -> safety -> vehicle -> schedule      (plus the step-size rule)

Every stage class declares its options once, as :class:`Option` objects. That
one declaration is what the Python API validates against, what the command
line turns into flags (``noise_std`` -> ``--noise-std``), what a sweep accepts as
a grid axis (a list of values) and what the results table stores as a column.
Nothing downstream special-cases an option: a new option of any stage reaches
all four by being declared.

A :class:`Registry` maps the registered names of one kind (``"newton-pairwise"``,
``"standard"``, ``"adaptive"``) to their classes. String names live only in the
registries (and the command line); the engine sees stage objects. The registry
of every kind and the table of every option are in :mod:`newtonform.pipeline`.

This module is light on purpose (no NumPy at import), so that the command line
can build its parser from the registries without importing the numeric stack.
"""

from __future__ import annotations

import math
import numbers
from abc import ABC
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, ClassVar

from ._tolerances import MAX_COORDINATE
from .exceptions import InputError, ParameterError, UnknownOptionError

__all__ = [
    "Option",
    "Stage",
    "Registry",
    "STAGE_KINDS",
    "parse_option_text",
    "MAX_FLOAT",
    "MAX_INT",
]

#: The pipeline's stage kinds, in the order of one step, with the keyword that
#: selects each in ``simulate`` and the results column that records the choice.
STAGE_KINDS = ("sensing", "law", "safety", "vehicle", "schedule", "step_rule")


#: Largest magnitude of a finite number option unless its declaration is tighter: products
#: of a few such values (lengths, gains, noise) stay finite in float64. The same bound as
#: on coordinates (:data:`newtonform._tolerances.MAX_COORDINATE`).
MAX_FLOAT = MAX_COORDINATE

#: Largest magnitude of an integer option unless its declaration says otherwise: every
#: such value fits the compiled kernels' integers (and NumPy's sizes) before it reaches them.
MAX_INT = 2**31 - 1

_KINDS = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}


def _is_bool(value) -> bool:
    return isinstance(value, bool) or type(value).__name__ == "bool_"


@dataclass(frozen=True)
class Option:
    """One option of a stage or one number of the command line: name, type, default, range.

    Every range is bounded: a number option without ``low`` / ``high`` is limited to
    ``[-MAX_FLOAT, MAX_FLOAT]`` (``[-MAX_INT, MAX_INT]`` for integers), NaN is refused,
    and infinity only where ``allow_inf`` says it means "no limit". So a declared
    option cannot overflow the arithmetic it feeds, and :meth:`check` is the one place
    where a value's range is checked (the Python API, the command line and sweep
    files all call it). Its errors are :class:`~newtonform.exceptions.ParameterError`.

    Parameters
    ----------
    name : str
        The keyword (``noise_std``); the flag is ``--noise-std``, the results
        column and the sweep axis have the same name.
    type : {float, int, str, bool}
    default : object
        The neutral value. ``None`` means "computed by the stage" (for example a
        gradient law's default gain), stored as a missing value in results.
    help : str
        One line for ``--help`` and the docs.
    low, high : float, optional
        Allowed range (numbers); ``low_open`` / ``high_open`` exclude the bound.
        Unset, they are ``-MAX_FLOAT`` / ``MAX_FLOAT`` (``MAX_INT`` for integers).
    choices : tuple, optional
        Allowed values (strings).
    allow_inf : bool
        Whether ``inf`` is accepted (beyond ``high``), as "no limit".
    """

    name: str
    type: type
    default: Any
    help: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple | None = None
    allow_inf: bool = False

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")

    @property
    def bounds(self) -> tuple[float, float]:
        """The effective ``(low, high)`` of a number option (the declared ones or the defaults)."""
        limit = MAX_INT if self.type is int else MAX_FLOAT
        low = -limit if self.low is None else self.low
        high = limit if self.high is None else self.high
        return low, high

    def describe_range(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(map(repr, self.choices))
        kind = _KINDS[self.type]
        if self.type not in (float, int):
            return kind
        lo, hi = self.bounds
        fmt = (lambda v: str(int(v))) if self.type is int else (lambda v: f"{v:g}")
        left = "(" if self.low_open else "["
        right = ")" if self.high_open else "]"
        tail = " or inf" if self.allow_inf else ""
        return f"{kind} in {left}{fmt(lo)}, {fmt(hi)}{right}{tail}"

    def error(self, value, where: str | None, *, noun: str = "option") -> ParameterError:
        """The error for a ``value`` outside this option's range (the one message template).

        ``where=None`` names the option by its flag (``--noise-std must be ...``).
        """
        param = self.flag if where is None else self.name
        return ParameterError(param, where, f"must be {self.describe_range()}", value, noun=noun)

    def check(self, value, where: str | None, *, noun: str = "option"):
        """``value`` converted to the option's type, or ParameterError naming the option and the range."""
        if value is None and self.default is None:
            return None
        if self.type is bool:
            if not _is_bool(value):
                raise self.error(value, where, noun=noun)
            return bool(value)
        if self.type is str:
            if not isinstance(value, str) or (self.choices is not None and value not in self.choices):
                raise self.error(value, where, noun=noun)
            return value
        if _is_bool(value) or not isinstance(value, numbers.Real):
            raise self.error(value, where, noun=noun)
        if self.type is int:
            if not isinstance(value, numbers.Integral):
                if not (math.isfinite(float(value)) and float(value).is_integer()):
                    raise self.error(value, where, noun=noun)
            v = int(value)
        else:
            v = float(value)
            if math.isnan(v):
                raise self.error(value, where, noun=noun)
            if math.isinf(v):
                if self.allow_inf and v > 0:
                    return v
                raise self.error(value, where, noun=noun)
        low, high = self.bounds
        if v < low or (self.low_open and v == low) or v > high or (self.high_open and v == high):
            raise self.error(value, where, noun=noun)
        return v

    def parse(self, text: str):
        """The value written as ``text`` (command line, YAML string), checked; errors name :attr:`flag`."""
        value = parse_option_text(self, text)
        try:
            return self.check(value, None)
        except ParameterError:
            raise self.error(text.strip(), None) from None  # shows what was typed


def parse_option_text(option: Option, text: str):
    """The value of ``option`` written as command-line or YAML text (``"0.05"``, ``"1e-2"``, ``"inf"``).

    Only converts (the range is :meth:`Option.check`'s); text that is not of the
    option's type raises ParameterError naming the flag.
    """
    t = text.strip()
    if option.type is str:
        return t
    if option.type is bool:
        low = t.lower()
        if low in ("true", "yes", "1", "on"):
            return True
        if low in ("false", "no", "0", "off"):
            return False
        raise option.error(t, None)
    try:
        value = int(t) if option.type is int else float(t)
    except ValueError:
        raise option.error(t, None) from None
    if option.type is float and math.isinf(value) and t.lower().lstrip("+-") not in ("inf", "infinity"):
        raise option.error(t, None)  # a finite number too large for float64, not "no limit"
    return value


class Stage(ABC):  # noqa: B024 - abstract through its subclasses' hooks
    """Base class of every pipeline stage.

    Subclasses set ``kind`` (one of :data:`STAGE_KINDS`), ``name`` (the
    registered name) and ``options`` (a tuple of :class:`Option`). The base
    ``__init__`` validates keyword options against that declaration, so a stage
    is valid from birth; :attr:`values` holds them (defaults filled in).

    A stage says itself how it runs compiled: :meth:`kernel` returns the
    arguments of its compiled implementation, or None when it runs only in
    Python (the simulation then runs its NumPy loop).
    """

    kind: ClassVar[str] = ""
    name: ClassVar[str] = ""
    options: ClassVar[tuple[Option, ...]] = ()

    def __init__(self, **values):
        declared = {o.name: o for o in self.options}
        unknown = [k for k in values if k not in declared]
        if unknown:
            raise UnknownOptionError(unknown[0], f"{self.kind} {self.name!r}", list(declared))
        where = f"{self.kind} {self.name!r}"
        self.values = {
            o.name: o.check(values[o.name], where) if o.name in values else o.default for o in self.options
        }

    def kernel(self):  # noqa: B027 - a hook with a default: runs in Python
        """The arguments of the compiled implementation, or None (runs in Python)."""
        return None

    @property
    def is_neutral(self) -> bool:
        """Whether every option has its default (neutral) value."""
        return all(self.values[o.name] == o.default for o in self.options)

    def __repr__(self) -> str:
        opts = ", ".join(f"{k}={v!r}" for k, v in self.values.items())
        return f"{type(self).__name__}({opts})"


class Registry:
    """The registered stage classes of one kind, by name.

    Parameters
    ----------
    kind : str
    default : str
        The name used when a simulation does not choose this kind's stage.
    label : str, optional
        How messages name a choice of this kind (default the kind).
    """

    def __init__(self, kind: str, default: str, *, label: str | None = None):
        self.kind = kind
        self.default = default
        self.label = label or kind.replace("_", " ")
        self._classes: dict[str, type[Stage]] = {}

    def register(self, cls: type[Stage]) -> type[Stage]:
        """Add ``cls`` under ``cls.name`` (usable as a class decorator)."""
        if cls.kind != self.kind:
            raise TypeError(f"{cls.__name__} is a {cls.kind!r} stage, not {self.kind!r}")
        names = [o.name for o in cls.options]
        if len(set(names)) != len(names):
            raise TypeError(f"{cls.__name__} declares an option twice")
        self._classes[cls.name] = cls
        return cls

    def __contains__(self, name) -> bool:
        return name in self._classes

    def __getitem__(self, name: str) -> type[Stage]:
        return self._classes[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._classes)

    def __len__(self) -> int:
        return len(self._classes)

    def items(self):
        return self._classes.items()

    def names(self) -> list[str]:
        return sorted(self._classes)

    def get(self, name: str) -> type[Stage]:
        """The class registered as ``name``, or InputError listing the names."""
        if not isinstance(name, str) or name not in self._classes:
            raise InputError(f"unknown {self.label} {name!r}; choose one of: {', '.join(self.names())}")
        return self._classes[name]

    def make(self, choice, build: Callable[[type[Stage], dict], Stage] | None = None, **options) -> Stage:
        """A stage from a registered name (with ``options``) or an instance (no options then)."""
        if isinstance(choice, Stage):
            if choice.kind != self.kind:
                raise InputError(f"a {choice.kind} stage was given where a {self.kind} stage belongs")
            if options:
                raise InputError(
                    f"options {', '.join(sorted(options))} were given with a {self.kind} object; "
                    "set them when building the object"
                )
            return choice
        cls = self.get(self.default if choice is None else choice)
        return build(cls, options) if build is not None else cls(**options)

    def options(self) -> dict[str, Option]:
        """Every option declared by a class of this kind, by name (the first declaration)."""
        out: dict[str, Option] = {}
        for cls in self._classes.values():
            for o in cls.options:
                out.setdefault(o.name, o)
        return out
