"""Displacement-based consensus (the reference that knows more than distances).

    u_i = sum_j ((p_j - p_i) - (c_j - c_i))

with ``c`` the formation's template. It needs a common frame (every robot knows
the template's orientation), so it converges to a translate of the template and
its success is the ceiling a distance-only law can hope for. Each robot moves
``gain * u_i``, shortened to ``lambda_i``; the default gain is ``1 / (2 deg)``,
the inverse of a Gershgorin bound on the graph Laplacian.

``step`` runs the compiled kernel (:mod:`newtonform.kernels`); ``_step_numpy`` is the
NumPy-vectorized reference it is tested and benchmarked against.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..formation import Formation
from ._geometry import clipped_moves, pair_geometry, pair_summaries
from ._graph_sums import consensus_offset, max_degree
from .base import GAIN_OPTION, CompiledLaw, StepOutput

__all__ = ["Consensus"]


class Consensus(CompiledLaw):
    """``consensus``: displacement-based formation consensus.

    Parameters
    ----------
    formation : Formation
    gain : float, optional
        Default ``1 / (2 deg)``.
    """

    name: ClassVar[str] = "consensus"
    options: ClassVar[tuple] = (GAIN_OPTION,)

    def __init__(self, formation: Formation, **options):
        super().__init__(formation, **options)
        if self.values["gain"] is None:
            self.values["gain"] = 1.0 / (2.0 * max_degree(formation))
        # sum_j a_ij (c_i - c_j), (n_robots, dim), with no (n_robots, n_robots) float array
        self.offset = consensus_offset(formation)
        self._laplacian_matrix = None

    @property
    def _laplacian(self) -> np.ndarray:
        """The graph Laplacian ``(n_robots, n_robots)``, built when the NumPy reference first needs it."""
        if self._laplacian_matrix is None:
            adj = self.formation.adjacency.astype(float)
            self._laplacian_matrix = np.diag(adj.sum(axis=1)) - adj
        return self._laplacian_matrix

    @property
    def gain(self) -> float:
        return self.values["gain"]

    def kernel(self):
        from ..kernels.step import LawSpec

        return LawSpec.consensus(self.offset, self.gain)

    def _step_numpy(self, positions, step_sizes, observed=None, visible=None) -> StepOutput:
        """The NumPy-vectorized step, the reference for tests and benchmarks of :meth:`_step`."""
        f = self.formation
        g = pair_geometry(positions, self.distance_matrix, observed)
        if observed is None and visible is None:
            # u_i = sum_j (p_j - p_i) - sum_j (c_j - c_i) = -(L p)_i + (L c)_i
            u = -np.einsum("ij,tjk->tik", self._laplacian, positions) + self.offset[None]
        else:
            adj = f.adjacency[None] if visible is None else visible
            other = positions[:, None] if observed is None else observed
            diff = positions[:, :, None, :] - other  # X_i - (what i knows of) X_j
            tdiff = f.template[:, None, :] - f.template[None, :, :]  # c_i - c_j
            u = np.einsum("tij,tijk->tik", adj.astype(float), tdiff[None] - diff)
        max_err, min_dist = pair_summaries(g, f.adjacency if visible is None else visible)
        n_deg = np.zeros(positions.shape[0], dtype=np.int64)
        return StepOutput(clipped_moves(u, self.gain, step_sizes), max_err, min_dist, n_deg)
