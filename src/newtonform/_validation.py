"""Parameter checks shared by the public functions.

The ranges and the message are :class:`newtonform.options.Option`'s (one template,
:class:`~newtonform.exceptions.ParameterError`)::

    The 'step_size' parameter of simulate must be a number in (0, 1e+30]. Got -0.1 instead.

Numbers are finite and bounded (``MAX_FLOAT`` / ``MAX_INT`` unless a range is given),
so that no parameter overflows the arithmetic it feeds.
"""

from __future__ import annotations

import numpy as np

from .exceptions import ParameterError
from .options import Option

__all__ = ["check_float", "check_int", "check_choice", "check_array", "real_array"]


def check_float(
    value,
    name: str,
    where: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Return ``value`` as a finite float inside the given range, or raise ParameterError."""
    opt = Option(name, float, 0.0, "", low=low, high=high, low_open=low_open, high_open=high_open)
    return opt.check(value, where, noun="parameter")


def check_int(value, name: str, where: str, *, low: int | None = None, high: int | None = None) -> int:
    """Return ``value`` as an int inside ``[low, high]``, or raise ParameterError.

    An integral float (``3.0``) is not an int here: counts must be written as integers.
    """
    if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)):
        raise Option(name, int, 0, "", low=low, high=high).error(value, where, noun="parameter")
    return Option(name, int, 0, "", low=low, high=high).check(value, where, noun="parameter")


def check_choice(value, name: str, where: str, choices) -> str:
    """Return ``value`` if it is one of ``choices``, or raise ParameterError listing them."""
    choices = tuple(choices)
    if not isinstance(value, str) or value not in choices:
        raise ParameterError(name, where, f"must be one of {', '.join(map(repr, choices))}", value)
    return value


def real_array(value, name: str, where: str, dtype=float) -> np.ndarray:
    """``value`` as a NumPy array of real numbers, or ParameterError.

    Complex numbers (whose imaginary part a float conversion would drop), strings,
    booleans and other objects are refused instead of converted.
    """
    try:
        raw = value if isinstance(value, np.ndarray) else np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(name, where, f"must be a numeric array: {exc}") from None
    kind = raw.dtype.kind
    bad = None
    if kind == "c":
        bad = "complex numbers"
    elif kind in "USV":
        bad = "text"
    elif kind == "b":
        bad = "true/false values"
    elif kind == "O":
        for v in raw.flat:
            if isinstance(v, (str, bytes, bool, complex, np.complexfloating, np.bool_)) or not isinstance(
                v, (int, float, np.number)
            ):
                bad = f"{type(v).__name__} values"
                break
    if bad is not None:
        raise ParameterError(name, where, f"must hold real numbers; it holds {bad}")
    if raw.dtype != np.dtype(dtype):  # the conversion copies (a broadcast view too)
        from ._memory import check_fits

        check_fits(raw.size * np.dtype(dtype).itemsize, f"the {name!r} parameter of {where}")
    try:
        return np.asarray(raw, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ParameterError(name, where, f"must be a numeric array: {exc}") from None


def check_array(value, name: str, where: str, *, shape: tuple, dtype=float) -> np.ndarray:
    """Return ``value`` as a finite real array of ``shape`` (``None`` entries are free).

    The error names the parameter, the expected shape and what was received.
    """
    arr = real_array(value, name, where, dtype)
    want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)):
        raise ParameterError(name, where, f"must have shape {want}. Got shape {arr.shape} instead")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ParameterError(
            name,
            where,
            f"must be finite. Got {float(arr[tuple(bad)])!r} at index {tuple(int(b) for b in bad)}",
        )
    return arr
