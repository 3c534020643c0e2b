"""Distance-based gradient formation laws (baselines beside the Newton methods).

``gradient-squared`` (Krick, Broucke and Francis 2009; Oh, Park and Ahn 2015):

    u_i = -sum_j (||p_i - p_j||^2 - d_ij^2) (p_i - p_j)

the negative gradient of ``V = 1/4 sum_{i<j} (||p_i - p_j||^2 - d_ij^2)^2``.

``gradient-distance``:

    u_i = sum_j (d_ij - ||p_i - p_j||) (p_i - p_j) / ||p_i - p_j||

the negative gradient of ``V = 1/2 sum_{i<j} (||p_i - p_j|| - d_ij)^2``.

Each robot moves ``gain * u_i``, shortened to ``lambda_i`` when longer (the
Newton methods' step length, so all laws share one top speed). The default gain
(``gain_rule="gershgorin"``) is ``1 / L`` with ``L`` a Gershgorin bound on the
Hessian of ``V`` at the formation (``4 deg d_max^2`` and ``2 deg`` respectively,
``deg`` the largest number of neighbours): the unclipped, linearized step then
contracts. ``gain_rule="stability-bound"`` takes ``0.9 * 2 / lambda_max(H)`` with
``H`` the Hessian of ``V`` at the template: ``2 R^T R`` (squared) and ``Rn^T Rn``
(distance), ``R`` the rigidity matrix and ``Rn`` its rows divided by ``d_ij``. The
linearized iteration ``x <- x - k H x`` is stable exactly for ``k < 2 / lambda_max``;
the bound's gain is 4-5 times the Gershgorin one on the paper's shapes, which shortens
the slow end of the convergence (``docs/methods.md``).

``step`` runs the compiled kernel (:mod:`newtonform.kernels`); ``_step_numpy`` is the
NumPy-vectorized reference it is tested and benchmarked against.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..exceptions import InputError
from ..formation import Formation
from ..options import Option
from ._geometry import clipped_moves, pair_geometry, pair_summaries
from ._graph_sums import max_degree, max_neighbour_distance
from .base import GAIN_OPTION, CompiledLaw, StepOutput

__all__ = ["GradientSquared", "GradientDistance", "GAIN_RULES", "template_hessian", "stability_gain"]

#: Choices of ``gain_rule``: how a gradient law's gain is chosen when ``gain`` is not given.
GAIN_RULES = ("gershgorin", "stability-bound")

#: The fraction of the stability bound ``2 / lambda_max`` that ``stability-bound`` takes.
STABILITY_FRACTION = 0.9


#: Largest ``n_robots * dim`` for which ``gain_rule="stability-bound"`` is computed (a dense
#: eigenvalue problem of that order: 4000 takes about 0.5 GB and seconds).
MAX_HESSIAN_ORDER = 4000


def template_hessian(formation: Formation, kind: str) -> np.ndarray:
    """The Hessian of a gradient law's potential at the formation's template.

    Parameters
    ----------
    formation : Formation
    kind : {"squared", "distance"}
        ``V = 1/4 sum (||p_i - p_j||^2 - d^2)^2`` (``H = 2 R^T R``) or
        ``V = 1/2 sum (||p_i - p_j|| - d)^2`` (``H = Rn^T Rn``), sums over the edges,
        ``R`` the rigidity matrix (:func:`newtonform.rigidity.rigidity_matrix`) and ``Rn``
        its rows divided by ``d_ij``.

    Returns
    -------
    ndarray, shape (n_robots * dim, n_robots * dim)
        Robot-major (``p_0x, p_0y, p_1x, ...``), assembled block by block (``R`` itself,
        ``n_edges x n_robots dim``, is never formed).

    Raises
    ------
    InputError
        ``kind`` is unknown, or ``n_robots * dim`` exceeds :data:`MAX_HESSIAN_ORDER`.
    """
    if kind not in ("squared", "distance"):
        raise InputError(f"kind must be 'squared' or 'distance'; got {kind!r}")
    c = np.asarray(formation.template, dtype=float)
    n, dim = c.shape
    if n * dim > MAX_HESSIAN_ORDER:
        raise InputError(
            f"gain_rule='stability-bound' needs n_robots * dim <= {MAX_HESSIAN_ORDER} (a dense Hessian); "
            f"this formation has {n} x {dim}: give gain instead"
        )
    diff = c[:, None, :] - c[None, :, :]  # (n, n, dim)
    w = formation.adjacency.astype(float)
    if kind == "squared":
        w = 2.0 * w
    else:
        sq = np.einsum("ijk,ijk->ij", diff, diff)
        w = np.divide(w, sq, out=np.zeros_like(w), where=sq > 0)
    blocks = -w[:, :, None, None] * diff[:, :, :, None] * diff[:, :, None, :]  # (n, n, dim, dim)
    idx = np.arange(n)
    blocks[idx, idx] = -blocks.sum(axis=1)
    return blocks.transpose(0, 2, 1, 3).reshape(n * dim, n * dim)


def stability_gain(formation: Formation, kind: str) -> float:
    """``0.9 * 2 / lambda_max(H)``, ``H`` = :func:`template_hessian` (``kind`` squared or distance)."""
    lmax = float(np.linalg.eigvalsh(template_hessian(formation, kind))[-1])
    return STABILITY_FRACTION * 2.0 / lmax


class _GradientLaw(CompiledLaw):
    options: ClassVar[tuple] = (
        GAIN_OPTION,
        Option(
            "gain_rule",
            str,
            "gershgorin",
            "the gain when gain is not given: 1 / a Gershgorin bound on the Hessian "
            "(gershgorin) or 0.9 * 2 / its largest eigenvalue at the template (stability-bound)",
            choices=GAIN_RULES,
        ),
    )
    _potential: ClassVar[str] = ""

    def __init__(self, formation: Formation, **options):
        super().__init__(formation, **options)
        rule = self.values["gain_rule"]
        if self.values["gain"] is None:
            if rule == "stability-bound":
                self.values["gain"] = stability_gain(formation, self._potential)
            else:
                self.values["gain"] = self.default_gain(formation)
        elif rule != "gershgorin":
            raise InputError(
                f"{self.name}: give gain or gain_rule={rule!r}, not both (got gain={self.values['gain']:g})"
            )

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
    gain_rule : {"gershgorin", "stability-bound"}, default "gershgorin"
        The gain when ``gain`` is not given (see the module docstring).
    """

    name: ClassVar[str] = "gradient-squared"
    _potential: ClassVar[str] = "squared"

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
    gain_rule : {"gershgorin", "stability-bound"}, default "gershgorin"
        The gain when ``gain`` is not given (see the module docstring).
    """

    name: ClassVar[str] = "gradient-distance"
    _potential: ClassVar[str] = "distance"

    @staticmethod
    def default_gain(formation: Formation) -> float:
        return 1.0 / (2.0 * max_degree(formation))

    def _pair_terms(self, g, d):
        return d[None] - g.delta
