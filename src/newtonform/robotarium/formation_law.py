"""Formation laws and the Robotarium's wheel limit in plain NumPy, for exported experiments.

This module imports nothing but NumPy: :func:`newtonform.robotarium.export.export_experiment`
copies it, unchanged, beside the experiment's main script, where the Robotarium (which
offers only the libraries of its ``libraries.txt``: no numba, no newtonform) imports it.
Each law function gives the moves of one synchronous step of the newtonform law of the
same name (``newtonform.laws``), to rounding; ``tests/test_robotarium_export.py`` checks
the agreement to 1e-12.

Shapes: positions ``(n_robots, 2)`` (the newtonform convention; the Robotarium's own
arrays are ``2 x N``), step sizes ``(n_robots,)``, ``adjacency`` a bool ``(n_robots,
n_robots)`` array, ``distances`` a float ``(n_robots, n_robots)`` array. Lengths are in
metres, moves in metres per step (divide by the time step for m/s).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "LAWS",
    "clip_each_wheel",
    "clip_moves",
    "gradient_distance_step",
    "gradient_squared_step",
    "max_pair_error",
    "newton_robust_step",
]


def clip_moves(u: np.ndarray, gain: float, step_sizes: np.ndarray) -> np.ndarray:
    """``gain * u_i``, scaled down to length ``step_sizes[i]`` where longer; ``(n_robots, 2)``."""
    v = gain * np.asarray(u, dtype=float)
    norm = np.sqrt(np.einsum("ik,ik->i", v, v))
    scale = np.where(norm > step_sizes, step_sizes / np.where(norm > 0, norm, 1.0), 1.0)
    return v * scale[:, None]


def _best_orthogonal_2d(m: np.ndarray) -> np.ndarray:
    """``argmax_{Q in O(2)} tr(Q M^T)`` for one 2 x 2 matrix ``m`` (rotation on a tie)."""
    a, b, c, e = m[0, 0], m[0, 1], m[1, 0], m[1, 1]
    rc, rs = a + e, c - b
    fc, fs = a - e, b + c
    p = np.sqrt(rc * rc + rs * rs)
    q = np.sqrt(fc * fc + fs * fs)
    rot = p >= q
    r = p if rot else q
    if r <= 0.0:
        return np.eye(2)
    cos = (rc if rot else fc) / r
    sin = (rs if rot else fs) / r
    if rot:
        return np.array([[cos, -sin], [sin, cos]])
    return np.array([[cos, sin], [sin, -cos]])


def newton_robust_step(
    positions: np.ndarray,
    step_sizes: np.ndarray,
    template: np.ndarray,
    adjacency: np.ndarray,
    gain: float,
) -> np.ndarray:
    """One step of ``newton-robust`` (capped Newton steps towards Procrustes-fitted targets).

    Robot ``i`` fits the template ``c`` to itself and its neighbours by rotation or
    reflection and translation (least squares), takes its own template point under that
    fit as its target ``Z_i`` and moves ``min(lambda_i, gain ||Z_i - X_i||)`` towards it.

    Parameters
    ----------
    positions : (n_robots, 2)
    step_sizes : (n_robots,)
    template : (n_robots, 2)
    adjacency : (n_robots, n_robots) bool
    gain : float

    Returns
    -------
    ndarray, shape (n_robots, 2)
        The moves.
    """
    x = np.asarray(positions, dtype=float)
    n = x.shape[0]
    c = np.asarray(template, dtype=float)
    c = c - c.mean(axis=0)
    a = np.zeros((n, 2))
    for i in range(n):
        w = np.asarray(adjacency[i], dtype=float).copy()
        w[i] = 1.0
        wsum = w.sum()
        if not wsum > 1.0:
            continue
        rel = x - x[i]
        rel[i] = 0.0
        cbar = (w @ c) / wsum
        rbar = np.einsum("j,jk->k", w, rel) / wsum
        m = np.einsum("j,ja,jb->ab", w, c - cbar, rel - rbar)
        a[i] = (c[i] - cbar) @ _best_orthogonal_2d(m) + rbar
    return clip_moves(a, gain, step_sizes)


def _pair_terms(positions: np.ndarray):
    x = np.asarray(positions, dtype=float)
    diff = x[:, None, :] - x[None, :, :]
    delta = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    safe = np.where(delta > 0.0, delta, 1.0)
    return diff / safe[..., None], delta


def gradient_squared_step(
    positions: np.ndarray,
    step_sizes: np.ndarray,
    distances: np.ndarray,
    adjacency: np.ndarray,
    gain: float,
) -> np.ndarray:
    """One step of ``gradient-squared``: ``u_i = -sum_j (||p_i - p_j||^2 - d_ij^2)(p_i - p_j)``.

    The move is ``gain * u_i``, shortened to ``lambda_i`` where longer.

    Parameters
    ----------
    positions : (n_robots, 2)
    step_sizes : (n_robots,)
    distances : (n_robots, n_robots)
    adjacency : (n_robots, n_robots) bool
    gain : float

    Returns
    -------
    ndarray, shape (n_robots, 2)
    """
    unit, delta = _pair_terms(positions)
    coeff = np.where(adjacency, -(delta**2 - distances**2) * delta, 0.0)
    np.fill_diagonal(coeff, 0.0)
    return clip_moves(np.einsum("ij,ijk->ik", coeff, unit), gain, step_sizes)


def gradient_distance_step(
    positions: np.ndarray,
    step_sizes: np.ndarray,
    distances: np.ndarray,
    adjacency: np.ndarray,
    gain: float,
) -> np.ndarray:
    """One step of ``gradient-distance``: ``u_i = sum_j (d_ij - ||p_i - p_j||) unit_ij``.

    Parameters and result as :func:`gradient_squared_step`.
    """
    unit, delta = _pair_terms(positions)
    coeff = np.where(adjacency, distances - delta, 0.0)
    np.fill_diagonal(coeff, 0.0)
    return clip_moves(np.einsum("ij,ijk->ik", coeff, unit), gain, step_sizes)


def max_pair_error(positions: np.ndarray, distances: np.ndarray, adjacency: np.ndarray) -> float:
    """``max |d_ij - ||p_i - p_j|| |`` over the controlled pairs (metres)."""
    x = np.asarray(positions, dtype=float)
    delta = np.sqrt(((x[:, None, :] - x[None, :, :]) ** 2).sum(axis=-1))
    return float(np.where(adjacency, np.abs(distances - delta), 0.0).max())


def clip_each_wheel(
    dxu: np.ndarray, *, wheel_radius: float, base_length: float, max_wheel_velocity: float
) -> np.ndarray:
    """Unicycle commands ``dxu`` (``2 x N``: ``v``; ``omega``) with each wheel clipped on its own.

    The Robotarium's own thresholding (``ARobotarium._threshold``): the wheels' angular
    velocities ``(2 v -+ l omega) / (2 r)`` are clipped to ``max_wheel_velocity`` one by
    one, and the commands rebuilt from them. The direction of motion may change.
    """
    dxu = np.asarray(dxu, dtype=float)
    r, base = wheel_radius, base_length
    wheels = np.vstack(
        [(2.0 * dxu[0] - base * dxu[1]) / (2.0 * r), (2.0 * dxu[0] + base * dxu[1]) / (2.0 * r)]
    )
    wheels = np.clip(wheels, -max_wheel_velocity, max_wheel_velocity)
    return np.vstack([r / 2.0 * (wheels[0] + wheels[1]), r / base * (wheels[1] - wheels[0])])


#: The laws by their newtonform names, and which of the formation's arrays each needs
#: beside the positions and step sizes (``"template"`` or ``"distances"``), then the
#: adjacency and the gain.
LAWS = {
    "newton-robust": (newton_robust_step, "template"),
    "gradient-squared": (gradient_squared_step, "distances"),
    "gradient-distance": (gradient_distance_step, "distances"),
}
