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

from .exceptions import InputError

__all__ = [
    "Option",
    "Stage",
    "Registry",
    "STAGE_KINDS",
    "parse_option_text",
]

#: The pipeline's stage kinds, in the order of one step, with the keyword that
#: selects each in ``simulate`` and the results column that records the choice.
STAGE_KINDS = ("sensing", "law", "safety", "vehicle", "schedule", "step_rule")


@dataclass(frozen=True)
class Option:
    """One option of a stage: its name, type, default and allowed values.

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
    choices : tuple, optional
        Allowed values (strings).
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

    def describe_range(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(map(repr, self.choices))
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        left = "(" if self.low_open or self.low is None else "["
        right = ")" if self.high_open or self.high is None else "]"
        kind = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}[self.type]
        if self.type in (float, int) and (self.low is not None or self.high is not None):
            return f"{kind} in {left}{lo}, {hi}{right}"
        return kind

    def check(self, value, where: str):
        """``value`` converted to the option's type, or InputError naming the option and the range."""
        if value is None and self.default is None:
            return None
        msg = f"The '{self.name}' option of {where} must be {self.describe_range()}. Got {value!r} instead."
        if self.type is bool:
            if not isinstance(value, bool) and type(value).__name__ != "bool_":
                raise InputError(msg)
            return bool(value)
        if self.type is str:
            if not isinstance(value, str):
                raise InputError(msg)
            if self.choices is not None and value not in self.choices:
                raise InputError(msg)
            return value
        if isinstance(value, bool) or type(value).__name__ == "bool_":
            raise InputError(msg)
        if self.type is int:
            if not isinstance(value, numbers.Integral):
                if isinstance(value, numbers.Real) and float(value).is_integer():
                    value = int(value)
                else:
                    raise InputError(msg)
            v = int(value)
        else:
            if not isinstance(value, numbers.Real):
                raise InputError(msg)
            v = float(value)
            if math.isnan(v) or (math.isinf(v) and not (self.allow_inf and v > 0)):
                raise InputError(msg)
        if self.low is not None and (v < self.low or (self.low_open and v == self.low)):
            raise InputError(msg)
        if self.high is not None and (v > self.high or (self.high_open and v == self.high)):
            raise InputError(msg)
        return v


def parse_option_text(option: Option, text: str):
    """The value of ``option`` written as command-line or YAML text (``"0.05"``, ``"1e-2"``, ``"inf"``)."""
    t = text.strip()
    if option.type is str:
        return t
    if option.type is bool:
        low = t.lower()
        if low in ("true", "yes", "1", "on"):
            return True
        if low in ("false", "no", "0", "off"):
            return False
        raise InputError(f"{option.flag}: {t!r} is not true or false")
    try:
        return int(t) if option.type is int else float(t)
    except ValueError:
        raise InputError(f"{option.flag}: {t!r} is not {option.describe_range()}") from None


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
            raise InputError(
                f"{self.kind} {self.name!r} takes no option {unknown[0]!r}; its options are: "
                f"{', '.join(declared) or 'none'}"
            )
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
