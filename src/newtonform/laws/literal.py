"""The literal implementation of the paper's equations, kept as the test oracle.

Explicit target points, one :class:`~newtonform.target_function.TargetFunction`
per pair (or per robot), its analytic Jacobian and a dense linear solve, in plain
Python loops. Slow by design: it is what every fast path is checked against.
"""

from __future__ import annotations

import numpy as np

from .._tolerances import COINCIDE_TOL, DEFAULT_SINGULAR_TOL, ON_TARGET_TOL
from ..exceptions import TargetFunctionError
from ..target_function import TargetFunction

__all__ = ["moving_target", "pairwise_directions_literal", "single_directions_literal"]


def moving_target(xi: np.ndarray, xj: np.ndarray, d: float, i: int, j: int) -> tuple[np.ndarray, bool]:
    """Robot ``i``'s target due to robot ``j`` (docs/paper-reading.md section 2).

    ``Z_ij = X_j + d_ij (X_i - X_j) / ||X_i - X_j||``; coincident robots use the
    direction ``+e_1`` if ``i > j`` else ``-e_1``. Returns the target and whether the
    robots were coincident.
    """
    diff = xi - xj
    delta = float(np.sqrt(np.sum(diff * diff)))
    if delta < COINCIDE_TOL:
        u = np.zeros_like(xi)
        u[0] = 1.0 if i > j else -1.0
        return xj + d * u, True
    return xj + d * diff / delta, False


def pairwise_directions_literal(
    positions: np.ndarray,
    distances: np.ndarray,
    adjacency: np.ndarray,
    weighting: str,
    singular_tol: float = DEFAULT_SINGULAR_TOL,
):
    """``A_i`` of eq. 12/17/19 for one configuration, pair by pair.

    Parameters
    ----------
    positions : (n, dim)

    Returns
    -------
    a : (n, dim)   un-normalized ``A_i``
    n_degenerate : int
    """
    n = positions.shape[0]
    a = np.zeros_like(positions)
    n_deg = 0
    for i in range(n):
        for j in range(n):
            if i == j or not adjacency[i, j]:
                continue
            x = positions[i]
            z, coincident = moving_target(x, positions[j], distances[i, j], i, j)
            n_deg += coincident
            tf = TargetFunction(z[None, :])
            # for eq. 13, det J = 1 - e_2: compared absolutely, as the controllers do
            if abs(np.linalg.det(tf.jacobian(x))) <= singular_tol:
                n_deg += 1
                continue
            a_ij = -np.linalg.solve(tf.jacobian(x), tf(x))
            norm2 = float(a_ij @ a_ij)
            if norm2 <= ON_TARGET_TOL**2:
                continue
            xi_ij = abs(np.linalg.norm(positions[i] - positions[j]) - distances[i, j])
            if weighting == "sum":
                w = 1.0
            elif weighting == "inverse":
                w = 1.0 / norm2
            else:
                w = xi_ij / norm2
            a[i] += w * a_ij
    return a, n_deg


def single_directions_literal(
    positions: np.ndarray,
    distances: np.ndarray,
    adjacency: np.ndarray,
    singular_tol: float = DEFAULT_SINGULAR_TOL,
    distinct_tol: float = 1e-12,
):
    """``A_i`` of eq. 11 for one configuration: one TargetFunction per robot.

    Interpolation nodes closer than ``distinct_tol`` times the targets' spread plus
    one make the robot's step degenerate, as in :class:`NewtonSingle`.

    Returns
    -------
    a : (n, dim)   un-normalized ``A_i`` (zero where degenerate)
    n_degenerate : int
    """
    n = positions.shape[0]
    a = np.zeros_like(positions)
    n_deg = 0
    for i in range(n):
        targets = []
        for j in np.flatnonzero(adjacency[i]):
            z, coincident = moving_target(positions[i], positions[j], distances[i, j], i, int(j))
            n_deg += coincident
            targets.append(z)
        targets = np.array(targets)
        spread = float(np.ptp(targets, axis=0).max()) + 1.0  # as NewtonSingle scales distinct_tol
        try:
            tf = TargetFunction(targets, distinct_tol=distinct_tol * spread)
        except TargetFunctionError:
            n_deg += 1
            continue
        if tf.is_singular(positions[i], tol=singular_tol):
            n_deg += 1
            continue
        a[i] = tf.newton_step(positions[i], singular_tol=singular_tol)
    return a, n_deg
