"""Approach 1 of the paper: one target function over all of a robot's targets (eq. 11).

Robot ``i`` builds Erkmen's target function (eq. 1-8) over its moving targets
``Z_ij`` (one per neighbour ``j``), takes the Newton step ``A_i`` of eq. 11 and
moves ``lambda_i A_i / ||A_i||`` (eq. 15-16). As docs/paper-reading.md section 3
expects, this drives a robot towards one of its targets rather than into a formation.

Degenerate cases (robot holds still this step, counted as degenerate): two
targets whose interpolation nodes coincide within ``distinct_tol`` relative to
the targets' spread, or a singular Jacobian (``TargetFunction.is_singular``).
Coincident robots follow the rule of :data:`~newtonform.laws.base.COINCIDE_TOL`.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from .._tolerances import DEFAULT_SINGULAR_TOL
from ..formation import Formation
from ..options import Option
from ._geometry import normalized_moves, pair_geometry, pair_summaries
from .base import Law, StepOutput

__all__ = ["NewtonSingle", "batched_erkmen_step"]


def _lagrange(a: np.ndarray, b: np.ndarray, x: np.ndarray):
    """Value and derivative at ``x`` of the polynomial through ``(a_k, b_k)``.

    Parameters
    ----------
    a, b : (batch, m)   nodes and values
    x : (batch,)

    Returns
    -------
    p, dp : (batch,)
    basis_sum_derivative_free : (batch,) ``sum_k prod_{l != k} (x - a_l)``, which is ``Q'(x)``
    q : (batch,) ``prod_l (x - a_l)``
    """
    m = a.shape[1]
    eye = np.eye(m, dtype=bool)
    t = x[:, None] - a  # (B, m)
    gaps = np.where(eye, 1.0, a[:, :, None] - a[:, None, :])  # a_k - a_l
    denom = _ordered_prod(gaps)
    num = _ordered_prod(np.where(eye, 1.0, t[:, None, :]))  # N_k = prod_{l!=k} t_l
    # dN_k = sum_{p != k} prod_{l not in {k, p}} t_l
    excl = eye[:, None, :] | eye[None, :, :]  # (k, p, l): l == k or l == p
    s = _ordered_prod(np.where(excl[None], 1.0, t[:, None, None, :]))  # (B, k, p)
    dnum = np.stack([_ordered_sum(r) for r in np.moveaxis(np.where(eye[None], 0.0, s), 1, 0)], axis=1)
    w = b / denom
    return _ordered_sum(w * num), _ordered_sum(w * dnum), _ordered_sum(num), _ordered_prod(t)


def _ordered_prod(a: np.ndarray) -> np.ndarray:
    """``a.prod(axis=-1)`` multiplied in index order (see :func:`_ordered_sum`)."""
    out = a[..., 0].copy()
    for k in range(1, a.shape[-1]):
        out *= a[..., k]
    return out


def _ordered_sum(a: np.ndarray) -> np.ndarray:
    """``a.sum(axis=1)`` added in index order, so a row's sum never depends on the batch size.

    NumPy's reductions pick pairwise or vectorized orders by memory layout (for
    instance a batch of one trial against many), which changes the last bits.
    """
    out = a[:, 0].copy()
    for k in range(1, a.shape[1]):
        out += a[:, k]
    return out


def batched_erkmen_step(x: np.ndarray, z: np.ndarray, singular_tol: float, distinct_tol: float):
    """Newton step of Erkmen's target function, vectorized over a batch (eq. 1-10).

    Parameters
    ----------
    x : (batch, n)   evaluation points
    z : (batch, m, n)   targets

    Returns
    -------
    step : (batch, n)   ``-J^{-1} F``, zero where degenerate
    degenerate : (batch,) bool
    """
    bsz, m, n = z.shape
    degenerate = np.zeros(bsz, dtype=bool)
    spread = np.ptp(z, axis=1).max(axis=1) + 1.0
    for c in range(1, n):
        nodes = z[:, :, c - 1]
        gaps = np.where(np.eye(m, dtype=bool), np.inf, np.abs(nodes[:, :, None] - nodes[:, None, :]))
        degenerate |= gaps.min(axis=(1, 2), initial=np.inf) <= distinct_tol * spread
    p = np.empty((bsz, n))
    dp = np.empty((bsz, n))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for c in range(1, n):
            vals = _lagrange(z[:, :, c - 1], z[:, :, c], x[:, c - 1])
            p[:, c], dp[:, c] = vals[0], vals[1]
            if c == 1:
                dq, q = vals[2], vals[3]
        f = np.empty((bsz, n))
        f[:, 0] = x[:, 0] * x[:, 1] - (x[:, 0] * p[:, 1] - q)
        f[:, 1:] = x[:, 1:] - p[:, 1:]
        j00 = x[:, 1] - p[:, 1] - x[:, 0] * dp[:, 1] + dq
        cross = x[:, 0] * dp[:, 1]  # -J01 * J10
        det = j00 + cross
        degenerate |= ~np.isfinite(det) | (np.abs(det) <= singular_tol * (1 + np.abs(j00) + np.abs(cross)))
        step = np.empty((bsz, n))
        step[:, 0] = (x[:, 0] * f[:, 1] - f[:, 0]) / np.where(degenerate, 1.0, det)
        for c in range(1, n):
            step[:, c] = -f[:, c] + dp[:, c] * step[:, c - 1]
    degenerate |= ~np.all(np.isfinite(step), axis=1)
    step[degenerate] = 0.0
    return step, degenerate


class NewtonSingle(Law):
    """``newton-single``: one target function over all N-1 moving targets (eq. 11).

    Parameters
    ----------
    formation : Formation
        Needs ``dim >= 2``.
    singular_tol : float, default 1e-12
        Relative singularity threshold (see ``TargetFunction.is_singular``).
    distinct_tol : float, default 1e-12
        Interpolation nodes closer than this (relative to the targets' spread
        plus one) make the step degenerate.
    """

    name: ClassVar[str] = "newton-single"
    min_dim: ClassVar[int] = 2
    options: ClassVar[tuple] = (
        Option(
            "singular_tol",
            float,
            DEFAULT_SINGULAR_TOL,
            "|1 - e_2| at or below this marks a pair's Jacobian singular",
            low=0.0,
        ),
        Option(
            "distinct_tol",
            float,
            1e-12,
            "interpolation nodes closer than this (relative to the "
            "targets' spread plus one) make newton-single's step degenerate",
            low=0.0,
        ),
    )

    def __init__(self, formation: Formation, **options):
        super().__init__(formation, **options)
        self.singular_tol = self.values["singular_tol"]
        self.distinct_tol = self.values["distinct_tol"]

    def numpy_step_bytes(self, n_trials: int) -> float:
        """The pair arrays (:meth:`Law.numpy_step_bytes`) and the interpolation's temporaries.

        Robot ``i``'s Lagrange derivative over its ``m = n_robots - 1`` targets forms
        ``(n_trials, m, m, m)`` arrays (about three float64 ones and a bool mask).
        """
        m = float(self.formation.n_robots - 1)
        return super().numpy_step_bytes(n_trials) + 25.0 * n_trials * m**3

    def _step(self, positions, step_sizes, observed, visible) -> StepOutput:
        f = self.formation
        g = pair_geometry(positions, self.distance_matrix, observed)
        adj = np.broadcast_to(f.adjacency[None], g.xi.shape) if visible is None else visible
        n_trials, n, dim = positions.shape
        a = np.zeros_like(positions)
        n_deg = (g.coincident & adj).sum(axis=(1, 2))
        for i in range(n):
            # robots whose neighbour sets differ (limited sensing) are stepped in groups
            groups, which = np.unique(adj[:, i, :], axis=0, return_inverse=True)
            for gi, row in enumerate(groups):
                nb = np.flatnonzero(row)
                sel = np.flatnonzero(which.ravel() == gi)
                if len(nb) == 0:
                    continue
                targets = positions[sel, i, None, :] + g.to_target[sel][:, i, nb, :]  # (T, m, dim)
                step, deg = batched_erkmen_step(
                    positions[sel, i, :], targets, self.singular_tol, self.distinct_tol
                )
                a[sel, i] = step
                n_deg[sel] += deg
        max_err, min_dist = pair_summaries(g, adj)
        return StepOutput(normalized_moves(a, step_sizes), max_err, min_dist, n_deg)
