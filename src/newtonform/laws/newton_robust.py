"""``newton-robust``: the Newton step of eq. 13 towards a Procrustes-fitted target.

Robot ``i`` holds an observation table ``Y_j`` of its visible neighbours ``j``
(true, noisy, delayed or held: the sensing stage) and of itself (``Y_i``: its present
position, or under delay its own position at the observations' time stamp, the
``snapshot``). With the formation's template ``c`` (``Formation.template``: the points
a formation was built from, or the classical MDS realisation of its distances) it fits
the template to its table by least squares over rotations *and* reflections,

    (R_i, t_i) = argmin_{R in O(d), t} sum_{j in N_i + {i}} ||Y_j - R c_j - t||^2

(orthogonal Procrustes: ``M = sum_j (c_j - cbar)(Y_j - ybar)^T = U S V^T``,
``R_i^T = U V^T``, ``t_i = ybar - R_i cbar``), and takes its own template point under
that fit as its single moving target, ``Z_i = R_i c_i + t_i``. That is the paper's
single-target function (eq. 13, eq. 1-8 with m = 1) written in the frame whose first
axis points from the robot to its target, where its Newton step (eq. 14) is exactly
``A_i = Z_i - X_i``. The move caps it at ``lambda_i`` (eq. 15-16 far from the target, a
damped Newton step near it):

    X_i(k + 1) = X_i(k) + min(lambda_i, g ||A_i||) A_i / ||A_i||,   g = robust_gain.

Each robot's move depends only on its own position and its own observations, in
relative coordinates (``Y_j - X_i``): the law is distributed and needs no common
frame. Noise-free with shared observations every fixed point is a formation and
``min_{R, t} sum_j ||X_j - R c_j - t||^2`` decreases every step from every start
(``research/robust_law/REPORT.md`` section 1). On a sparse graph robot ``i`` fits only
its neighbours and itself; the fits then differ between robots and that argument no
longer applies (``docs/methods.md`` measures a k-nearest-neighbour graph).

In 2-D the fit is closed form: for ``M = [[a, b], [c, d]]`` the best rotation has
``(cos, sin)`` along ``(a + d, c - b)`` with value ``p = ||(a + d, c - b)||``, the best
reflection along ``(a - d, b + c)`` with value ``q``; the larger wins (the rotation on a
tie). Higher dimensions use the SVD. A robot that sees no neighbour, or whose
observations all coincide (``M = 0``), keeps the identity fit; the first does not move.

``step`` runs the compiled kernel (:mod:`newtonform.kernels`); ``_step_numpy`` is the
NumPy reference it is tested against.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..options import Option
from ._geometry import clipped_moves, pair_geometry, pair_summaries
from .base import CompiledLaw, StepOutput

__all__ = ["NewtonRobust", "OWN_POSITIONS", "procrustes_targets"]

#: Choices of ``own_position``: which position of itself a robot fits with its observations.
OWN_POSITIONS = ("snapshot", "current")


def _best_orthogonal(m: np.ndarray) -> np.ndarray:
    """``argmax_{Q in O(d)} tr(Q M^T)`` for a batch ``m`` of shape ``(..., d, d)`` (the polar factor).

    The placement of template rows ``c`` is ``c @ Q``. 1-D: the sign of ``m`` (+1 at 0);
    2-D: the closed form of the module docstring; higher: ``U V^T`` of the SVD.
    """
    d = m.shape[-1]
    if d == 1:
        return np.where(m >= 0.0, 1.0, -1.0)
    if d == 2:
        a, b, c, e = m[..., 0, 0], m[..., 0, 1], m[..., 1, 0], m[..., 1, 1]
        rc, rs = a + e, c - b
        fc, fs = a - e, b + c
        p = np.sqrt(rc * rc + rs * rs)  # not np.hypot: the compiled kernels' form (it vectorizes)
        q = np.sqrt(fc * fc + fs * fs)
        rot = p >= q
        r = np.where(rot, p, q)
        zero = r <= 0.0
        safe = np.where(zero, 1.0, r)
        cos = np.where(zero, 1.0, np.where(rot, rc, fc) / safe)
        sin = np.where(zero, 0.0, np.where(rot, rs, fs) / safe)
        out = np.empty(m.shape)
        out[..., 0, 0] = cos
        out[..., 0, 1] = np.where(rot, -sin, sin)
        out[..., 1, 0] = sin
        out[..., 1, 1] = np.where(rot, cos, -cos)
        return out
    u, _, vt = np.linalg.svd(m)
    return u @ vt


def procrustes_targets(
    positions: np.ndarray,
    template: np.ndarray,
    weights: np.ndarray,
    *,
    observed: np.ndarray | None = None,
    own: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``A_i = Z_i - X_i``: every robot's offset to its own point of its own fit.

    Parameters
    ----------
    positions : (n_trials, n, dim)
        True positions ``X_i``.
    template : (n, dim)
        The template points ``c_j``.
    weights : (n_trials, n, n) bool or float
        ``weights[t, i, j]``: robot ``i`` fits robot ``j`` (its visible neighbours);
        the diagonal is ignored (a robot always fits itself).
    observed : (n_trials, n, n, dim), optional
        Robot ``i``'s knowledge of robot ``j`` (default the true positions).
    own : (n_trials, n, dim), optional
        The position of itself each robot fits (default ``positions``).

    Returns
    -------
    a : (n_trials, n, dim)
        ``Z_i - X_i`` (zero for a robot that fits no neighbour).
    degenerate : (n_trials, n) bool
        Robots whose cross-covariance is zero (all fitted points coincide).
    """
    t, n, dim = positions.shape
    other = positions[:, None, :, :] if observed is None else observed
    rel = np.broadcast_to(other, (t, n, n, dim)) - positions[:, :, None, :]  # Y_j - X_i
    rel = rel.copy()
    idx = np.arange(n)
    rel[:, idx, idx] = 0.0 if own is None else own - positions
    w = np.asarray(weights, dtype=float).copy()
    w[:, idx, idx] = 1.0
    wsum = w.sum(axis=2)
    c = template - template.mean(axis=0)
    cbar = np.einsum("tij,jk->tik", w, c) / wsum[..., None]
    rbar = np.einsum("tij,tijk->tik", w, rel) / wsum[..., None]
    cc = c[None, None] - cbar[:, :, None, :]
    rr = rel - rbar[:, :, None, :]
    m = np.einsum("tij,tija,tijb->tiab", w, cc, rr)
    q = _best_orthogonal(m)
    own_c = c[None] - cbar  # c_i - cbar, (t, n, dim)
    a = np.einsum("tia,tiab->tib", own_c, q) + rbar
    a = np.where((wsum > 1.0)[..., None], a, 0.0)
    degenerate = (wsum > 1.0) & ~np.any(m != 0.0, axis=(2, 3))
    return a, degenerate


class NewtonRobust(CompiledLaw):
    """``newton-robust``: capped Newton steps towards each robot's Procrustes-fitted target.

    Parameters
    ----------
    formation : Formation
    robust_gain : float in (0, 1], default 0.1
        ``g``: the move is ``min(lambda_i, g ||A_i||)`` long; ``g = 1`` is the full
        Newton step, smaller values average sensing noise over about ``1/g`` steps.
    own_position : {"snapshot", "current"}, default "snapshot"
        The position of itself a robot fits with its observations: ``snapshot`` its own
        position at their time stamp (under ``delay_steps`` D, ``X_i(k - D)``; the same as
        ``current`` without delay; observations held after lost updates are older, and the
        snapshot does not follow them), ``current`` its present one.
    """

    name: ClassVar[str] = "newton-robust"
    options: ClassVar[tuple] = (
        Option(
            "robust_gain",
            float,
            0.1,
            "the move is min(lambda, robust_gain * |A_i|) (1: the full Newton step)",
            low=0.0,
            high=1.0,
            low_open=True,
        ),
        Option(
            "own_position",
            str,
            "snapshot",
            "fit the robot's own position at its observations' time stamp (snapshot) "
            "or its present one (current)",
            choices=OWN_POSITIONS,
        ),
    )

    @property
    def gain(self) -> float:
        return self.values["robust_gain"]

    @property
    def snapshot(self) -> bool:
        return self.values["own_position"] == "snapshot"

    def kernel(self):
        from ..kernels.step import LawSpec

        return LawSpec.robust(self.formation.template, self.gain, self.snapshot)

    def _step(self, positions, step_sizes, observed, visible, own=None) -> StepOutput:
        from ..kernels.step import kernel_step

        out = kernel_step(
            self.kernel(),
            positions,
            step_sizes,
            self.formation,
            observed=observed,
            visible=visible,
            own=own if self.snapshot else None,
        )
        return StepOutput(out.displacement, out.max_error, out.min_distance, out.n_degenerate)

    def _step_numpy(self, positions, step_sizes, observed=None, visible=None, own=None) -> StepOutput:
        """The NumPy step, the reference for tests and benchmarks of :meth:`_step`.

        ``own`` (``(n_trials, n_robots, dim)``): each robot's position at the time stamp
        of its observations (used with ``own_position="snapshot"``).
        """
        f = self.formation
        adj = np.broadcast_to(f.adjacency[None], positions.shape[:1] + f.adjacency.shape)
        adj = adj if visible is None else visible
        a, degenerate = procrustes_targets(
            positions,
            np.asarray(f.template, dtype=float),
            adj,
            observed=observed,
            own=own if self.snapshot else None,
        )
        g = pair_geometry(positions, self.distance_matrix, observed)
        max_err, min_dist = pair_summaries(g, adj)
        return StepOutput(clipped_moves(a, self.gain, step_sizes), max_err, min_dist, degenerate.sum(axis=1))
