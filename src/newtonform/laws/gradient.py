"""Distance-based gradient formation laws (baselines beside the Newton methods).

``gradient-squared`` (Krick, Broucke and Francis 2009; Oh, Park and Ahn 2015):

    u_i = -sum_j (||p_i - p_j||^2 - d_ij^2) (p_i - p_j)

the negative gradient of ``V = 1/4 sum_{i<j} (||p_i - p_j||^2 - d_ij^2)^2``.

``gradient-distance``:

    u_i = sum_j (d_ij - ||p_i - p_j||) (p_i - p_j) / ||p_i - p_j||

the negative gradient of ``V = 1/2 sum_{i<j} (||p_i - p_j|| - d_ij)^2``.

Each robot moves ``gain * u_i``, shortened to ``lambda_i`` when longer (the
Newton methods' step length, so all laws share one top speed). The default gain
is ``1 / L`` with ``L`` a Gershgorin bound on the Hessian of ``V`` at the
formation (``4 deg d_max^2`` and ``2 deg`` respectively, ``deg`` the largest
number of neighbours): the unclipped, linearized step then contracts.

``step`` runs the compiled kernel (:mod:`newtonform.kernels`); ``_step_numpy`` is the
NumPy-vectorized reference it is tested and benchmarked against.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..formation import Formation
from ._geometry import clipped_moves, pair_geometry, pair_summaries
from ._graph_sums import max_degree, max_neighbour_distance
from .base import GAIN_OPTION, CompiledLaw, StepOutput

__all__ = ["GradientSquared", "GradientDistance"]


class _GradientLaw(CompiledLaw):
    options: ClassVar[tuple] = (GAIN_OPTION,)

    def __init__(self, formation: Formation, **options):
        super().__init__(formation, **options)
        if self.values["gain"] is None:
            self.values["gain"] = self.default_gain(formation)

    @property
    def gain(self) -> float:
        return self.values["gain"]

    @staticmethod
    def default_gain(formation: Formation) -> float:  # pragma: no cover - overridden
        raise TypeError

    def _pair_terms(self, geom, d) -> np.ndarray:  # pragma: no cover - overridden
        raise TypeError

    def kernel(self):
        from ..kernels.step import LawSpec

        return LawSpec.gradient(self.name, self.gain)

    def _step_numpy(self, positions, step_sizes, observed=None, visible=None) -> StepOutput:
        """The NumPy-vectorized step, the reference for tests and benchmarks of :meth:`_step`."""
        f = self.formation
        adj = f.adjacency[None] if visible is None else visible
        d = self.distance_matrix
        g = pair_geometry(positions, d, observed)
        coeff = np.where(adj, self._pair_terms(g, d), 0.0)
        u = np.einsum("tij,tijk->tik", coeff, g.unit)
        max_err, min_dist = pair_summaries(g, adj)
        n_deg = (g.coincident & adj).sum(axis=(1, 2))
        return StepOutput(clipped_moves(u, self.gain, step_sizes), max_err, min_dist, n_deg)


class GradientSquared(_GradientLaw):
    """``gradient-squared``: the squared-distance-error gradient law.

    Parameters
    ----------
    formation : Formation
    gain : float, optional
        Default ``1 / (4 deg d_max^2)``.
    """

    name: ClassVar[str] = "gradient-squared"

    @staticmethod
    def default_gain(formation: Formation) -> float:
        return 1.0 / (4.0 * max_degree(formation) * max_neighbour_distance(formation) ** 2)

    def _pair_terms(self, g, d):
        # -(delta^2 - d^2)(p_i - p_j) = -(delta^2 - d^2) delta * unit
        return -(g.delta**2 - d[None] ** 2) * g.delta


class GradientDistance(_GradientLaw):
    """``gradient-distance``: the distance-error gradient law.

    Parameters
    ----------
    formation : Formation
    gain : float, optional
        Default ``1 / (2 deg)``.
    """

    name: ClassVar[str] = "gradient-distance"

    @staticmethod
    def default_gain(formation: Formation) -> float:
        return 1.0 / (2.0 * max_degree(formation))

    def _pair_terms(self, g, d):
        return d[None] - g.delta
