"""Numerical tolerances shared by every implementation of the laws (a neutral module).

Every fast path, the NumPy references and the literal oracle read these, so that
degenerate cases are decided the same way everywhere.
"""

__all__ = [
    "COINCIDE_TOL",
    "ON_TARGET_TOL",
    "DEFAULT_SINGULAR_TOL",
    "DEFAULT_TOLERANCE",
    "FINE_TOLERANCE",
    "MAX_COORDINATE",
]

#: Two robots closer than this are treated as coincident: the line through them
#: is undefined, so robot ``i`` takes the direction ``+e_1`` from robot ``j``
#: when ``i > j`` and ``-e_1`` when ``i < j`` (they separate along the first axis).
COINCIDE_TOL = 1e-12

#: A pairwise Newton step shorter than this means the robot is on that target:
#: the pair contributes nothing (the weights of eq. 17 and 19 divide by its norm).
ON_TARGET_TOL = 1e-12

#: A Jacobian whose determinant is at most this (relative to its entries, see
#: :meth:`newtonform.TargetFunction.is_singular`) is treated as singular.
DEFAULT_SINGULAR_TOL = 1e-12

#: Default convergence tolerance on the max pair error: five times the paper's
#: ``lambda = 0.01``, above the fixed-step oscillation of about ``lambda``.
DEFAULT_TOLERANCE = 0.05

#: The fine tolerance of the ``fine_convergence_step`` results column: the first step
#: from which the max pair error stays below 1e-6 (the shape formed to numerical
#: precision, not just to the tolerance).
FINE_TOLERANCE = 1e-6

#: Largest coordinate or desired distance the compiled kernels accept. The pair
#: formulas form products of up to eight lengths, which stay finite in float64
#: below this bound.
MAX_COORDINATE = 1e30
