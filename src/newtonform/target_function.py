"""Erkmen's target function and its Newton-Raphson step (paper eq. 1-10, 13-14).

For targets ``Z`` (shape ``(m, n)``, ``m >= 1``, ``n >= 2``) the target function is

    f_1(x) = x_1 x_2 - [x_1 P_2(x_1) - prod_i (x_1 - z_{i,1})]          (eq. 2)
    f_j(x) = x_j - P_j(x_{j-1}),   j = 2..n                              (eq. 3)

where ``P_j`` is the degree ``m - 1`` polynomial through the ``m`` points
``(z_{i,j-1}, z_{i,j})``. Every target is a root of ``F``. The Jacobian is

    J[0, 0] = x_2 - P_2(x_1) - x_1 P_2'(x_1) + Q'(x_1),  J[0, 1] = x_1,
    J[j, j-1] = -P_{j+1}'(x_j),  J[j, j] = 1   (0-based rows j >= 1),

with ``Q(x) = prod_i (x - z_{i,1})``; its determinant is
``x_2 - P_2(x_1) + Q'(x_1)``.

Coordinates are 1-based in these formulas (as in the paper) and 0-based in code.
"""

from __future__ import annotations

import numpy as np

from ._tolerances import DEFAULT_SINGULAR_TOL, MAX_COORDINATE
from ._validation import check_array, check_float
from .exceptions import InputError, SingularJacobianError, TargetFunctionError

__all__ = ["TargetFunction", "pairwise_newton_step"]


class TargetFunction:
    """Erkmen's target function ``F_A`` for a set of stationary targets (eq. 1-8).

    Parameters
    ----------
    targets : array_like, shape (m, n)
        The target points ``Z_1..Z_m`` as rows, ``m >= 1``, ``n >= 2``.
    distinct_tol : float, default 0.0
        Two targets whose coordinate ``j - 1`` (used as interpolation node for
        ``P_j``) differs by at most this are rejected.

    Raises
    ------
    TargetFunctionError
        If the targets are not a finite ``(m, n)`` array with ``n >= 2``, or two
        targets share a coordinate that the interpolation needs distinct.

    Attributes
    ----------
    targets : ndarray, shape (m, n)
        Read-only copy of the targets.
    lagrange_weights : ndarray, shape (n - 1, m)
        ``lagrange_weights[j - 2, i]`` is the coefficient of
        ``prod_{k != i} (x_{j-1} - z_{k,j-1})`` in ``P_j`` (the paper's ``c``
        coefficients of eq. 4, indexed by the target left out of the product's
        complement: for the worked example ``[0.5, -3, 4]`` are the paper's
        ``c_2, c_3, c_1``).
    poly_coeffs : ndarray, shape (n - 1, m)
        Power-basis coefficients of ``P_2..P_n``, highest degree first
        (``numpy.polyval`` order).
    f1_coeffs : ndarray, shape (m + 1,)
        Power-basis coefficients of ``x_1 P_2(x_1) - Q(x_1)`` (the paper's ``P_1``
        of eq. 5), highest degree first.
    """

    def __init__(self, targets, *, distinct_tol: float = 0.0):
        from ._validation import real_array

        try:
            z = real_array(targets, "targets", "TargetFunction")
        except InputError as exc:
            raise TargetFunctionError(str(exc)) from None
        if z.ndim == 1:
            z = z[None, :]
        if z.ndim != 2 or z.shape[1] < 2 or z.shape[0] < 1:
            raise TargetFunctionError(
                f"targets must be an array of shape (m, n) with m >= 1 and n >= 2; got shape {z.shape}"
            )
        if not np.all(np.isfinite(z)):
            raise TargetFunctionError(f"targets must be finite; got {z.tolist()}")
        if float(np.abs(z).max()) > MAX_COORDINATE:
            k = int(np.argmax(np.abs(z).max(axis=1)))
            raise TargetFunctionError(
                f"The 'targets' parameter of TargetFunction must have coordinates of magnitude at most "
                f"{MAX_COORDINATE:g} (beyond it the target function overflows). Got Z_{k + 1} = "
                f"{z[k].tolist()} instead."
            )
        distinct_tol = check_float(distinct_tol, "distinct_tol", "TargetFunction", low=0.0)
        m, n = z.shape
        # The nodes of P_j are coordinate j-1 (0-based: column c-1 for P of column c).
        for c in range(1, n):
            nodes = z[:, c - 1]
            gaps = np.abs(nodes[:, None] - nodes[None, :])
            gaps[np.diag_indices(m)] = np.inf
            if np.any(gaps <= distinct_tol):
                a, b = np.unravel_index(np.argmin(gaps), gaps.shape)
                raise TargetFunctionError(  # numbered Z_1..Z_m, as in the paper
                    f"targets Z_{a + 1} {z[a].tolist()} and Z_{b + 1} {z[b].tolist()} share coordinate "
                    f"x{c} = {float(nodes[a])!r}; the interpolating polynomial P_{c + 1} needs distinct "
                    f"x{c} values (eq. 2-4)"
                )
        self.targets = z.copy()
        self.targets.flags.writeable = False
        self.m, self.n = m, n
        weights = np.empty((n - 1, m))
        coeffs = np.zeros((n - 1, m))
        try:
            with np.errstate(over="raise", invalid="raise"):
                for c in range(1, n):
                    nodes, values = z[:, c - 1], z[:, c]
                    for i in range(m):
                        others = np.delete(nodes, i)
                        weights[c - 1, i] = values[i] / np.prod(nodes[i] - others)
                        coeffs[c - 1] += weights[c - 1, i] * np.atleast_1d(np.poly(others))
                q = np.poly(z[:, 0])  # Q(x) = prod (x - z_{i,1}), degree m
                self.f1_coeffs = np.polysub(np.polymul(coeffs[0], [1.0, 0.0]), q)
        except FloatingPointError:
            raise TargetFunctionError(
                f"the polynomials of the target function overflow for the targets {z.tolist()} "
                "(products of their coordinates exceed float64); rescale the targets"
            ) from None
        self.lagrange_weights = weights
        self.poly_coeffs = coeffs
        self._q = q
        for arr in (self.lagrange_weights, self.poly_coeffs, self.f1_coeffs, self._q):
            arr.flags.writeable = False

    def __repr__(self) -> str:
        return f"TargetFunction(m={self.m}, n={self.n}, targets={self.targets.tolist()})"

    def _check_x(self, x) -> np.ndarray:
        return check_array(x, "x", "TargetFunction", shape=(self.n,))

    def _poly(self, c: int, t: float) -> tuple[float, float]:
        """Value and derivative of ``P_{c+1}`` (0-based column ``c``) at ``t``."""
        p = self.poly_coeffs[c - 1]
        return float(np.polyval(p, t)), float(np.polyval(np.polyder(p), t)) if self.m > 1 else 0.0

    def __call__(self, x) -> np.ndarray:
        """Evaluate ``F(x)`` (eq. 3).

        Parameters
        ----------
        x : array_like, shape (n,)

        Returns
        -------
        ndarray, shape (n,)
        """
        x = self._check_x(x)
        f = np.empty(self.n)
        f[0] = x[0] * x[1] - np.polyval(self.f1_coeffs, x[0])
        for c in range(1, self.n):
            f[c] = x[c] - self._poly(c, x[c - 1])[0]
        return f

    def jacobian(self, x) -> np.ndarray:
        """Analytic Jacobian ``dF/dx`` at ``x``.

        Parameters
        ----------
        x : array_like, shape (n,)

        Returns
        -------
        ndarray, shape (n, n)
        """
        x = self._check_x(x)
        jac = np.eye(self.n)
        p2, dp2 = self._poly(1, x[0])
        dq = np.polyval(np.polyder(self._q), x[0])
        jac[0, 0] = x[1] - p2 - x[0] * dp2 + dq
        jac[0, 1] = x[0]
        for c in range(1, self.n):
            jac[c, c - 1] -= self._poly(c, x[c - 1])[1]
        return jac

    def is_singular(self, x, *, tol: float = DEFAULT_SINGULAR_TOL) -> bool:
        """Whether the Jacobian at ``x`` is singular to within ``tol``.

        The test is ``|det J| <= tol * (1 + |J[0,0]| + |J[0,1] J[1,0]|)``; the
        determinant of this structured Jacobian is ``J[0,0] - J[0,1] J[1,0]``.
        """
        jac = self.jacobian(x)
        det = jac[0, 0] - jac[0, 1] * jac[1, 0]
        return bool(abs(det) <= tol * (1.0 + abs(jac[0, 0]) + abs(jac[0, 1] * jac[1, 0])))

    def newton_step(self, x, *, singular_tol: float = DEFAULT_SINGULAR_TOL) -> np.ndarray:
        """The Newton-Raphson step ``A = -J(x)^{-1} F(x)`` (eq. 10).

        Parameters
        ----------
        x : array_like, shape (n,)
        singular_tol : float
            See :meth:`is_singular`.

        Returns
        -------
        ndarray, shape (n,)

        Raises
        ------
        SingularJacobianError
            If the Jacobian at ``x`` is singular.
        """
        x = self._check_x(x)
        if self.is_singular(x, tol=singular_tol):
            raise SingularJacobianError(
                f"the Jacobian of the target function is singular at x = {x.tolist()} "
                f"(det J = {np.linalg.det(self.jacobian(x)):.3g})"
            )
        return -np.linalg.solve(self.jacobian(x), self(x))

    def nearest_target(self, x) -> tuple[int, float]:
        """Index of the target closest to ``x`` and its Euclidean distance."""
        x = self._check_x(x)
        with np.errstate(over="ignore"):
            d = np.linalg.norm(self.targets - x, axis=1)
        i = int(np.argmin(d))
        return i, float(d[i])


def pairwise_newton_step(x, z, *, singular_tol: float = DEFAULT_SINGULAR_TOL) -> np.ndarray:
    """Closed-form Newton step of the single-target function (eq. 13-14).

    With ``e = z - x`` the step of eq. 13's target function is
    ``A = [e_1 / (1 - e_2), e_2, ..., e_n]`` (1-based components). It equals
    ``TargetFunction([z]).newton_step(x)``; the Jacobian is singular where
    ``e_2 = 1``, i.e. where the target lies exactly one unit above the robot
    along the second axis.

    Parameters
    ----------
    x, z : array_like, shape (..., n)
        Robot positions and targets (broadcast together), ``n >= 2``.
    singular_tol : float
        ``|1 - e_2| <= singular_tol`` counts as singular.

    Returns
    -------
    ndarray, shape (..., n)

    Raises
    ------
    SingularJacobianError
        If any of the Jacobians is singular.
    """
    e = np.asarray(z, dtype=float) - np.asarray(x, dtype=float)
    den = 1.0 - e[..., 1]
    if np.any(np.abs(den) <= singular_tol):
        raise SingularJacobianError(
            "the Jacobian of the single-target function is singular: the target is one unit "
            "above the robot along x2 (1 - (z2 - x2) = 0)"
        )
    a = e.copy()
    a[..., 0] = e[..., 0] / den
    return a
