"""Single-robot navigation to stationary targets (paper eq. 9-10).

The robot iterates ``X(k+1) = X(k) + A(k)`` with the Newton step
``A(k) = -J(X(k))^{-1} F(X(k))`` of Erkmen's target function, either in full
(``step_size=None``) or limited to length ``step_size`` (the step is scaled down
when longer, as the formation controllers' ``lambda`` limits theirs). It stops
when it is within ``tolerance`` of a target.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._memory import check_fits
from ._tolerances import DEFAULT_SINGULAR_TOL, MAX_COORDINATE
from ._validation import check_array, check_float, check_int
from .exceptions import InputError, SingularJacobianError
from .target_function import TargetFunction

__all__ = ["navigate", "NavigationResult"]


@dataclass
class NavigationResult:
    """Outcome of :func:`navigate`.

    Attributes
    ----------
    path : ndarray, shape (n_steps + 1, n)
        Positions, starting at the initial one.
    status : str
        ``"reached"``, ``"max_steps"``, ``"singular"`` (the Jacobian became
        singular; the path ends there) or ``"diverged"`` (the next Newton iterate
        or its residual overflowed; the path ends before it).
    target_index : int or None
        The 0-based index into ``targets`` of the target reached (``status == "reached"``),
        else of the nearest one. Messages number the targets from 1 like the paper:
        index ``k`` is ``Z_{k+1}`` (:attr:`target_label`).
    distance : float
        Final distance to that target.
    residual : ndarray, shape (n_steps + 1,)
        ``||F(X(k))||`` along the path.
    target_function : TargetFunction
    """

    path: np.ndarray
    status: str
    target_index: int | None
    distance: float
    residual: np.ndarray
    target_function: TargetFunction

    @property
    def n_steps(self) -> int:
        return int(self.path.shape[0] - 1)

    @property
    def target_label(self) -> str | None:
        """The paper's name of :attr:`target_index`: ``"Z_1"`` for index 0, ..., ``"Z_m"``."""
        return None if self.target_index is None else f"Z_{self.target_index + 1}"

    @property
    def message(self) -> str:
        if self.status == "reached":
            return (
                f"reached target {self.target_label} "
                f"{self.target_function.targets[self.target_index].tolist()} in {self.n_steps} "
                f"steps (distance {self.distance:.3g})"
            )
        if self.status == "diverged":
            return (
                f"stopped after {self.n_steps} steps: the Newton iteration diverged (the next "
                f"iterate overflows) from {self.path[-1].tolist()}; start elsewhere or limit the "
                "step size"
            )
        if self.status == "singular":
            return (
                f"stopped after {self.n_steps} steps: the Jacobian is singular at "
                f"{self.path[-1].tolist()}; start elsewhere"
            )
        return (
            f"no target within tolerance after {self.n_steps} steps (nearest: target "
            f"{self.target_label} at distance {self.distance:.3g}); allow more steps"
        )


def _check_magnitude(a, what: str) -> None:
    big = np.abs(np.asarray(a, dtype=float))
    if big.size and float(big.max()) > MAX_COORDINATE:
        raise InputError(
            f"The '{what}' parameter of navigate must have coordinates of magnitude at most "
            f"{MAX_COORDINATE:g} (beyond it the target function overflows). Got {float(big.max()):g} instead."
        )


def navigate(
    targets,
    start,
    *,
    step_size: float | None = None,
    tolerance: float = 1e-9,
    max_steps: int = 100,
    singular_tol: float = DEFAULT_SINGULAR_TOL,
) -> NavigationResult:
    """Move one robot to a stationary target by Newton-Raphson iteration (eq. 9-10).

    Parameters
    ----------
    targets : array_like, shape (m, n) or TargetFunction
    start : array_like, shape (n,)
    step_size : float, optional
        Limit each step to this length; full Newton steps when None.
    tolerance : float
        Stop when the robot is within this distance of a target.
    max_steps : int

    Returns
    -------
    NavigationResult
    """
    tf = targets if isinstance(targets, TargetFunction) else TargetFunction(targets)
    x = check_array(start, "start", "navigate", shape=(tf.n,)).copy()
    if step_size is not None:
        step_size = check_float(step_size, "step_size", "navigate", low=0.0, low_open=True)
    tolerance = check_float(tolerance, "tolerance", "navigate", low=0.0, low_open=True)
    max_steps = check_int(max_steps, "max_steps", "navigate", low=0)
    _check_magnitude(tf.targets, "targets")
    _check_magnitude(x, "start")
    if step_size is not None and float(np.abs(x).max()) + max_steps * step_size > MAX_COORDINATE:
        raise InputError(
            f"The 'step_size' parameter of navigate is too large: {step_size:g} x {max_steps} steps could "
            f"carry the robot beyond the limit {MAX_COORDINATE:g} on coordinates (the target function "
            "overflows there); use a smaller step size or fewer steps"
        )
    # the path is kept in memory: one row of n floats (and its residual) per step, with
    # the overhead of a Python list entry and array object
    check_fits(
        (max_steps + 1) * (8 * (tf.n + 1) + 2 * 112),
        f"a navigation path of up to max_steps = {max_steps} steps",
        "use fewer --max-steps (or a larger --step-size)",
    )
    with np.errstate(over="ignore", invalid="ignore"):
        res0 = float(np.linalg.norm(tf(x)))
    path, res = [x.copy()], [res0]
    status = "max_steps"
    for _ in range(max_steps + 1):
        idx, dist = tf.nearest_target(x)
        if dist <= tolerance:
            status = "reached"
            break
        if len(path) > max_steps:
            break
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                a = tf.newton_step(x, singular_tol=singular_tol)
        except (SingularJacobianError, np.linalg.LinAlgError):
            status = "singular"
            break
        if not np.all(np.isfinite(a)):
            status = "diverged"
            break
        with np.errstate(over="ignore", invalid="ignore"):
            norm = float(np.linalg.norm(a))
            if step_size is not None and norm > step_size:
                a = a * (step_size / norm)
            x_next = x + a
            r_next = float(np.linalg.norm(tf(x_next))) if np.all(np.isfinite(x_next)) else np.inf
        if not (np.all(np.isfinite(x_next)) and np.isfinite(r_next)):
            status = "diverged"
            break
        x = x_next
        path.append(x.copy())
        res.append(r_next)
    idx, dist = tf.nearest_target(x)
    return NavigationResult(
        path=np.array(path),
        status=status,
        target_index=idx,
        distance=dist,
        residual=np.array(res),
        target_function=tf,
    )
