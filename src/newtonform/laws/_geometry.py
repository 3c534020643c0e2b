"""Pair geometry shared by the NumPy controllers (moving targets, eq. 18).

All arrays carry the batch axis first. ``(n_trials, n_robots, n_robots, dim)``
temporaries make this the readable reference, not the fast path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._tolerances import COINCIDE_TOL

__all__ = [
    "PairGeometry",
    "pair_geometry",
    "unit_directions",
    "pair_summaries",
    "normalized_moves",
    "clipped_moves",
]


@dataclass
class PairGeometry:
    """Geometry of every ordered pair ``(i, j)`` at one step.

    Attributes
    ----------
    delta : (n_trials, n, n)   present distances ``||X_i - X_j||``
    unit : (n_trials, n, n, dim)   unit vectors from ``X_j`` towards ``X_i``
    to_target : (n_trials, n, n, dim)   ``Z_ij - X_i = (d_ij - delta_ij) unit_ij``
    xi : (n_trials, n, n)   errors ``|delta_ij - d_ij|`` (eq. 18), 0 on the diagonal
    coincident : (n_trials, n, n) bool   off-diagonal pairs closer than COINCIDE_TOL
    """

    delta: np.ndarray
    unit: np.ndarray
    to_target: np.ndarray
    xi: np.ndarray
    coincident: np.ndarray


def unit_directions(diff: np.ndarray, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors ``diff / delta`` with the coincident-robot rule of COINCIDE_TOL.

    Parameters
    ----------
    diff : (n_trials, n, n, dim)   ``X_i - X_j``
    delta : (n_trials, n, n)

    Returns
    -------
    unit : (n_trials, n, n, dim)
    coincident : (n_trials, n, n) bool
    """
    n = diff.shape[1]
    off = ~np.eye(n, dtype=bool)
    coincident = (delta < COINCIDE_TOL) & off
    safe = np.where(coincident | ~off, 1.0, delta)
    unit = diff / safe[..., None]
    if coincident.any():
        sign = np.sign(np.arange(n)[:, None] - np.arange(n)[None, :]).astype(float)
        fallback = np.zeros(diff.shape[1:])
        fallback[..., 0] = sign
        unit = np.where(coincident[..., None], fallback, unit)
    unit[:, ~off] = 0.0
    return unit, coincident


def pair_geometry(
    positions: np.ndarray, distances: np.ndarray, observed: np.ndarray | None = None
) -> PairGeometry:
    """Moving targets of every pair (docs/paper-reading.md section 2).

    Parameters
    ----------
    positions : (n_trials, n, dim)
        True positions (each robot knows its own).
    distances : (n, n)   desired ``d_ij``
    observed : (n_trials, n, n, dim), optional
        ``observed[t, i, j]``: robot ``i``'s knowledge of robot ``j`` (the sensing
        stage); default the true positions. The geometry of pair ``(i, j)`` is
        then that of ``X_i`` and ``observed[t, i, j]``.
    """
    other = positions[:, None, :, :] if observed is None else observed
    diff = positions[:, :, None, :] - other
    delta = np.sqrt(np.einsum("tijk,tijk->tij", diff, diff))
    unit, coincident = unit_directions(diff, delta)
    gap = distances[None] - delta
    n = positions.shape[1]
    gap[:, np.arange(n), np.arange(n)] = 0.0
    return PairGeometry(
        delta=delta,
        unit=unit,
        to_target=gap[..., None] * unit,
        xi=np.abs(gap),
        coincident=coincident,
    )


def pair_summaries(geom: PairGeometry, adjacency: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-robot max error over neighbours ``(n_trials, n)`` and min distance ``(n_trials,)``.

    ``adjacency`` is ``(n, n)`` or per trial ``(n_trials, n, n)``.
    """
    n = adjacency.shape[-1]
    adj = adjacency if adjacency.ndim == 3 else adjacency[None]
    max_err = np.where(adj, geom.xi, 0.0).max(axis=2)
    off = ~np.eye(n, dtype=bool)
    min_dist = geom.delta[:, off].min(axis=1)
    return max_err, min_dist


def normalized_moves(a: np.ndarray, step_sizes: np.ndarray) -> np.ndarray:
    """``lambda_i A_i / ||A_i||`` (eq. 15-16); a zero ``A_i`` gives no move.

    Parameters
    ----------
    a : (n_trials, n, dim)
    step_sizes : (n_trials, n)
    """
    norm2 = np.einsum("tik,tik->ti", a, a)
    scale = np.where(norm2 > 0, step_sizes / np.sqrt(np.where(norm2 > 0, norm2, 1.0)), 0.0)
    return a * scale[..., None]


def clipped_moves(u: np.ndarray, gain: float, step_sizes: np.ndarray) -> np.ndarray:
    """``gain * u_i``, scaled down to length ``lambda_i`` where longer.

    Every baseline law moves at most ``lambda_i`` per step, the Newton methods'
    (normalized) step length, so the laws are compared at the same top speed.

    Parameters
    ----------
    u : (n_trials, n, dim)
    step_sizes : (n_trials, n)
    """
    v = gain * u
    norm = np.sqrt(np.einsum("tik,tik->ti", v, v))
    scale = np.where(norm > step_sizes, step_sizes / np.where(norm > 0, norm, 1.0), 1.0)
    return v * scale[..., None]
