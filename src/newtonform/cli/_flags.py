"""Library errors about a parameter, reworded to name the command-line flag the user typed."""

from __future__ import annotations

import re
from contextlib import contextmanager

from ..exceptions import InputError

__all__ = ["flag_message", "flags_for", "option_flags"]

#: ``The 'name' parameter of where must ...`` (the template of :mod:`newtonform._validation`).
_TEMPLATE = re.compile(r"The '(?P<name>\w+)' (?:parameter|option) of .+?(?P<rest> must .*|: .*)", re.S)


def flag_message(flag: str, exc: Exception) -> str:
    """The message of ``exc`` with its parameter and function replaced by ``flag``."""
    text = str(exc)
    m = _TEMPLATE.fullmatch(text)
    return f"{flag}{m['rest']}" if m else f"{flag}: {text}"


@contextmanager
def flags_for(mapping: dict[str, str]):
    """Re-raise an :class:`InputError` about a parameter in ``mapping`` (name -> flag) naming the flag."""
    try:
        yield
    except InputError as exc:
        m = _TEMPLATE.fullmatch(str(exc))
        name = getattr(exc, "key", None) or (m["name"] if m else None)
        if name in mapping:
            raise InputError(flag_message(mapping[name], exc)) from None
        raise


def option_flags() -> dict[str, str]:
    """Every registered stage option's name -> its flag (``noise_std`` -> ``--noise-std``)."""
    from ..pipeline import option_table

    return {name: opt.flag for name, (_, opt) in option_table().items()}
