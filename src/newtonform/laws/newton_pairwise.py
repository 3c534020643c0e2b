"""The paper's pairwise Newton controller (eq. 12-19, docs/paper-reading.md section 3).

Robot ``i``'s target due to robot ``j`` is ``Z_ij = X_j + d_ij u_ij`` with
``u_ij`` the unit vector from ``X_j`` to ``X_i``. With ``e = Z_ij - X_i`` the
Newton step of eq. 13's single-target function is (eq. 14)

    A_ij = [e_1 / (1 - e_2), e_2, ..., e_n]

and robot ``i`` combines them into

    sum      A_i = sum_j A_ij                               (eq. 12/14)
    inverse  A_i = sum_j A_ij / ||A_ij||^2                  (eq. 17)
    error    A_i = sum_j xi_ij A_ij / ||A_ij||^2            (eq. 19, the paper's)

then moves ``lambda_i A_i / ||A_i||`` (eq. 15-16).

Degenerate cases, handled the same way by every implementation:

* coincident robots (``delta_ij < COINCIDE_TOL``): ``u_ij = +e_1`` if ``i > j``
  else ``-e_1``; counted as degenerate;
* singular Jacobian (``|1 - e_2| <= singular_tol``): the pair contributes
  nothing; counted as degenerate;
* robot on target (``||A_ij|| <= ON_TARGET_TOL``): the pair contributes nothing;
* ``A_i = 0``: the robot does not move.

:meth:`NewtonPairwise.step` runs the compiled kernel
(:func:`newtonform.kernels.newton_pairwise_step`); :func:`pairwise_directions_numpy`
and ``NewtonPairwise._step_numpy`` are the NumPy-vectorized reference it is
tested and benchmarked against.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from .._tolerances import DEFAULT_SINGULAR_TOL, ON_TARGET_TOL
from ..options import Option
from ._geometry import normalized_moves, pair_geometry, pair_summaries
from .base import CompiledLaw, StepOutput

__all__ = ["NewtonPairwise", "WEIGHTINGS", "pairwise_directions_numpy"]

#: Weighting names and the equation each implements.
WEIGHTINGS = {"error": "eq. 19", "inverse": "eq. 17", "sum": "eq. 12/14"}


def pairwise_directions_numpy(
    positions: np.ndarray,
    distances: np.ndarray,
    adjacency: np.ndarray,
    weighting: str,
    singular_tol: float = DEFAULT_SINGULAR_TOL,
    *,
    observed: np.ndarray | None = None,
    visible: np.ndarray | None = None,
):
    """Un-normalized ``A_i`` of every robot, vectorized over trials and pairs.

    Parameters
    ----------
    positions : (n_trials, n, dim)
    distances : (n, n)
    adjacency : (n, n) bool
    weighting : {"error", "inverse", "sum"}
    observed : (n_trials, n, n, dim), optional
        What each robot knows of the others (default: the true positions).
    visible : (n_trials, n, n) bool, optional
        Pairs used this step (default: ``adjacency``).

    Returns
    -------
    a : (n_trials, n, dim)
    max_error : (n_trials, n)
    min_distance : (n_trials,)
    n_degenerate : (n_trials,) int
    """
    g = pair_geometry(positions, distances, observed)
    adjacency = adjacency[None] if visible is None else visible
    e = g.to_target
    den = 1.0 - e[..., 1]
    singular = (np.abs(den) <= singular_tol) & adjacency
    a = e.copy()
    a[..., 0] = e[..., 0] / np.where(singular, 1.0, den)
    norm2 = np.einsum("tijk,tijk->tij", a, a)
    use = adjacency & ~singular & (norm2 > ON_TARGET_TOL**2)
    safe2 = np.where(use, norm2, 1.0)
    if weighting == "sum":
        w = np.ones_like(norm2)
    elif weighting == "inverse":
        w = 1.0 / safe2
    else:
        w = g.xi / safe2
    w = np.where(use, w, 0.0)
    a_i = np.einsum("tij,tijk->tik", w, a)
    max_err, min_dist = pair_summaries(g, adjacency)
    n_deg = (singular | (g.coincident & adjacency)).sum(axis=(1, 2))
    return a_i, max_err, min_dist, n_deg


class NewtonPairwise(CompiledLaw):
    """``newton-pairwise``: one target function per pair (eq. 12-19).

    Parameters
    ----------
    formation : Formation
        Needs ``dim >= 2`` (eq. 13 uses the second coordinate).
    weighting : {"error", "inverse", "sum"}, default "error"
        How ``A_ij`` are combined (eq. 19, 17, 12/14).
    singular_tol : float, default 1e-12
        ``|1 - e_2| <= singular_tol`` marks the pair's Jacobian singular.
    """

    name: ClassVar[str] = "newton-pairwise"
    min_dim: ClassVar[int] = 2
    options: ClassVar[tuple] = (
        Option(
            "weighting",
            str,
            "error",
            "how the pairs' Newton steps are combined: error (eq. 19), inverse (eq. 17), sum (eq. 12/14)",
            choices=tuple(WEIGHTINGS),
        ),
        Option(
            "singular_tol",
            float,
            DEFAULT_SINGULAR_TOL,
            "|1 - e_2| at or below this marks a pair's Jacobian singular",
            low=0.0,
        ),
    )

    @property
    def weighting(self) -> str:
        return self.values["weighting"]

    @property
    def singular_tol(self) -> float:
        return self.values["singular_tol"]

    def kernel(self):
        from ..kernels.step import LawSpec

        return LawSpec.newton(self.weighting, self.singular_tol)

    def _step_numpy(self, positions, step_sizes, observed=None, visible=None) -> StepOutput:
        """The NumPy-vectorized step, the reference for tests and benchmarks of :meth:`_step`."""
        f = self.formation
        a, max_err, min_dist, n_deg = pairwise_directions_numpy(
            positions,
            self.distance_matrix,
            f.adjacency,
            self.weighting,
            self.singular_tol,
            observed=observed,
            visible=visible,
        )
        return StepOutput(normalized_moves(a, step_sizes), max_err, min_dist, n_deg)
