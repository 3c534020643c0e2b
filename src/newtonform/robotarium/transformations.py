"""``rps``'s single-integrator / unicycle mappings, vectorized (``rps.utilities.transformations``).

Same names, keywords, defaults and results as ``rps`` 2.1.0 (to rounding: ``rps`` loops
over robots with 2 x 2 matrix products, these are the same sums over all robots at
once). Arrays: single-integrator velocities and points ``(2, N)``, unicycle inputs
``[v; omega]`` ``(2, N)``, unicycle states ``[x; y; theta]`` ``(3, N)``.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable

import numpy as np

from ..exceptions import InputError

__all__ = ["create_si_to_uni_dynamics", "create_si_to_uni_mapping", "create_uni_to_si_mapping"]


def _positive(value, name: str, where: str, *, allow_zero: bool = False) -> float:
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and np.isfinite(value)
    if not ok or value < 0 or (value == 0 and not allow_zero):
        kind = "non-negative" if allow_zero else "positive"
        raise InputError(f"The '{name}' parameter of {where} must be a {kind} number. Got {value!r} instead.")
    return float(value)


def _rows(a, rows: int, name: str, where: str) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[0] != rows:
        raise InputError(f"The '{name}' parameter of {where} must be {rows}xN. Got shape {a.shape} instead.")
    return a


def _pair(a, b, na: str, nb: str, ra: int, rb: int, where: str):
    a = _rows(a, ra, na, where)
    b = _rows(b, rb, nb, where)
    if a.shape[1] != b.shape[1]:
        raise InputError(
            f"The '{na}' and '{nb}' parameters of {where} must have the same number of columns "
            f"({a.shape[1]} vs {b.shape[1]})."
        )
    return a, b


def create_si_to_uni_dynamics(linear_velocity_gain=1, angular_velocity_limit=np.pi) -> Callable:
    """Single-integrator velocities to unicycle inputs by heading projection (``rps``'s function).

    Parameters
    ----------
    linear_velocity_gain : float > 0
    angular_velocity_limit : float >= 0
        The angular velocity of a 90 degree heading error.

    Returns
    -------
    si_to_uni : callable ``(dxi (2, N), states (3, N)) -> dxu (2, N)``
        ``v = gain e^T dxi``, ``omega = limit atan2(e_perp^T dxi, e^T dxi) / (pi / 2)``.
    """
    where = "create_si_to_uni_dynamics"
    lvg = _positive(linear_velocity_gain, "linear_velocity_gain", where)
    avl = _positive(angular_velocity_limit, "angular_velocity_limit", where, allow_zero=True)

    def si_to_uni(dxi, states):
        dxi, states = _pair(dxi, states, "dxi", "states", 2, 3, "si_to_uni")
        c, s = np.cos(states[2]), np.sin(states[2])
        fwd = c * dxi[0] + s * dxi[1]
        perp = -s * dxi[0] + c * dxi[1]
        return np.stack([lvg * fwd, avl * np.arctan2(perp, fwd) / (np.pi / 2)])

    return si_to_uni


def create_si_to_uni_mapping(projection_distance=0.05) -> tuple[Callable, Callable]:
    """The projection point ``d`` ahead of each unicycle as a single integrator (``rps``'s function).

    Returns
    -------
    si_to_uni_dyn : callable ``(dxi (2, N), states (3, N)) -> dxu (2, N)``
        ``v = e^T dxi``, ``omega = e_perp^T dxi / d``.
    uni_to_si_states : callable ``(states (3, N)) -> xi (2, N)``
        ``xi = [x; y] + d [cos theta; sin theta]``.
    """
    where = "create_si_to_uni_mapping"
    d = _positive(projection_distance, "projection_distance", where)

    def si_to_uni(dxi, states):
        dxi, states = _pair(dxi, states, "dxi", "states", 2, 3, "si_to_uni_dyn")
        c, s = np.cos(states[2]), np.sin(states[2])
        return np.stack([c * dxi[0] + s * dxi[1], (1 / d) * (-s * dxi[0] + c * dxi[1])])

    def uni_to_si(states):
        states = _rows(states, 3, "states", "uni_to_si_states")
        return states[0:2, :] + d * np.array([np.cos(states[2, :]), np.sin(states[2, :])])

    return si_to_uni, uni_to_si


def create_uni_to_si_mapping(projection_distance=0.05) -> tuple[Callable, Callable]:
    """Unicycle inputs to the projection point's velocity, and back to positions (``rps``'s function).

    Returns
    -------
    uni_to_si_dyn : callable ``(dxu (2, N), states (3, N)) -> dxi (2, N)``
        ``dxi = v e + d omega e_perp``.
    si_to_uni_states : callable ``(uni_states (3, N), si_states (2, N)) -> xi (2, N)``
        ``si_states - d [cos theta; sin theta]`` (the unicycles' positions).
    """
    where = "create_uni_to_si_mapping"
    d = _positive(projection_distance, "projection_distance", where)

    def uni_to_si(dxu, states):
        dxu, states = _pair(dxu, states, "dxu", "states", 2, 3, "uni_to_si_dyn")
        c, s = np.cos(states[2]), np.sin(states[2])
        w = d * dxu[1]
        return np.stack([c * dxu[0] - s * w, s * dxu[0] + c * w])

    def si_to_uni(uni_states, si_states):
        uni_states, si_states = _pair(
            uni_states, si_states, "uni_states", "si_states", 3, 2, "si_to_uni_states"
        )
        return si_states[0:2, :] - d * np.array([np.cos(uni_states[2, :]), np.sin(uni_states[2, :])])

    return uni_to_si, si_to_uni
