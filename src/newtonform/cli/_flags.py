"""Library errors about a parameter, reworded to name the command-line flag the user typed."""

from __future__ import annotations

import re
from contextlib import contextmanager

from ..exceptions import InputError, ParameterError

__all__ = ["flag_message", "flags_for", "option_flags", "as_flag"]

#: ``The 'name' parameter of where ...``: the one template, written by hand in a few messages
#: that are not :class:`~newtonform.exceptions.ParameterError` (read only for those).
_TEMPLATE = re.compile(r"The '(?P<name>\w+)' (?:parameter|option) of .+?(?P<rest> must .*|: .*| \w.*)", re.S)


def as_flag(name: str) -> str:
    """``noise_std`` -> ``--noise-std`` (a name that is already a flag stays)."""
    return name if name.startswith("-") else "--" + name.replace("_", "-")


def _parameter_error(exc: BaseException) -> ParameterError | None:
    """The :class:`ParameterError` behind ``exc`` (itself, or the one a wrapper keeps as ``detail``)."""
    if isinstance(exc, ParameterError):
        return exc
    detail = getattr(exc, "detail", None)
    return detail if isinstance(detail, ParameterError) else None


def flag_message(flag: str, exc: Exception, mapping: dict[str, str] | None = None) -> str:
    """The message of ``exc`` with its parameter named ``flag`` (and other names by ``mapping``)."""
    err = _parameter_error(exc)
    if err is not None:
        names = mapping or {}
        return err.render(lambda n: flag if n == err.param else names.get(n, as_flag(n)))
    text = str(exc)
    m = _TEMPLATE.fullmatch(text)
    return f"{flag}{m['rest']}" if m else f"{flag}: {text}"


@contextmanager
def flags_for(mapping: dict[str, str]):
    """Re-raise an :class:`InputError` about a parameter in ``mapping`` (name -> flag) naming the flag."""
    try:
        yield
    except InputError as exc:
        err = _parameter_error(exc)
        if err is not None:
            name = err.param
        else:
            m = _TEMPLATE.fullmatch(str(exc))
            name = getattr(exc, "key", None) or (m["name"] if m else None)
        if name in mapping:
            raise InputError(flag_message(mapping[name], exc, mapping)) from None
        raise


def option_flags() -> dict[str, str]:
    """Every registered stage option's name -> its flag (``noise_std`` -> ``--noise-std``)."""
    from ..pipeline import option_table

    return {name: opt.flag for name, (_, opt) in option_table().items()}
