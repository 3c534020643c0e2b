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

from .._validation import check_float
from ..formation import Formation
from ..kernels import consensus_step
from ._geometry import clipped_moves, pair_geometry, pair_summaries
from .base import Law, StepOutput

__all__ = ["Consensus"]


class Consensus(Law):
    """``consensus``: displacement-based formation consensus.

    Parameters
    ----------
    formation : Formation
    gain : float, optional
        Default ``1 / (2 deg)``.
    """

    name: ClassVar[str] = "consensus"
    options: ClassVar[dict] = {"gain": None}

    def __init__(self, formation: Formation, *, gain: float | None = None):
        super().__init__(formation)
        deg = int(formation.adjacency.sum(axis=1).max())
        self.gain = (
            1.0 / (2.0 * deg)
            if gain is None
            else check_float(gain, "gain", self.name, low=0.0, low_open=True)
        )
        adj = formation.adjacency.astype(float)
        self._laplacian = np.diag(adj.sum(axis=1)) - adj
        self._offset = self._laplacian @ formation.template  # sum_j (c_i - c_j)

    @property
    def config(self) -> dict:
        return {"gain": self.gain}

    def _step(self, positions, step_sizes) -> StepOutput:
        out = consensus_step(positions, step_sizes, self.formation, offset=self._offset, gain=self.gain)
        return StepOutput(out.displacement, out.max_error, out.min_distance, out.n_degenerate)

    def _step_numpy(self, positions, step_sizes) -> StepOutput:
        """The NumPy-vectorized step, the reference for tests and benchmarks of :meth:`_step`."""
        f = self.formation
        # u_i = sum_j (p_j - p_i) - sum_j (c_j - c_i) = -(L p)_i + (L c)_i
        u = -np.einsum("ij,tjk->tik", self._laplacian, positions) + self._offset[None]
        g = pair_geometry(positions, f.distances)
        max_err, min_dist = pair_summaries(g, f.adjacency)
        n_deg = np.zeros(positions.shape[0], dtype=np.int64)
        return StepOutput(clipped_moves(u, self.gain, step_sizes), max_err, min_dist, n_deg)
