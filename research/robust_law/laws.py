"""NumPy reference implementations of the candidate Newton-family laws.

Every law is a pure function

    step(positions (T, n, d), observed (T, n, n, d) or None, template (n, d),
         distances (n, n), adjacency (n, n) bool, step_size) -> displacement (T, n, d)

``observed[t, i, j]`` is what robot ``i`` believes robot ``j``'s position is (noisy,
delayed or held); ``observed[t, i, i]`` is ignored and replaced by ``positions[t, i]``
(a robot knows where it is). ``None`` means every robot observes the true positions.
Robot ``i``'s move depends only on ``positions[t, i]`` and ``observed[t, i, :]``:
the laws are distributed. Every move has length ``<= step_size``.

Building block (the paper's eq. 13-16 for one target, m = 1): the single-target
function ``F(X) = [x1 x2 - x1 z2 + (x1 - z1), x2 - z2, ..., xn - zn]`` has the Newton
step ``A = [e1 / (1 - e2), e2, ..., en]`` with ``e = Z - X`` (eq. 14). Written in a
frame whose first axis points from the robot to its target (the paper fixes no frame),
``e2 = ... = en = 0`` and the Newton step is exactly ``A = Z - X``: Newton's method
reaches the target in one full step, and the capped move ``min(lambda, g ||A||) A/||A||``
is a straight line at full speed. ``newton_step_to`` implements that; the candidates
differ in how the robot's target ``Z_i`` is built from its observations.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "LAWS",
    "procrustes_target",
    "minimax_target",
    "procrustes_newton",
    "minimax_newton",
    "lm_squared",
    "pairwise_squared",
    "newton_step_to",
    "cap",
]


# ----------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------
def cap(a: np.ndarray, step_size, gain: float = 1.0) -> np.ndarray:
    """``min(step_size, gain ||a||) a / ||a||`` per robot (zero stays zero)."""
    v = gain * a
    nrm = np.sqrt((v * v).sum(-1, keepdims=True))
    scale = np.where(nrm > step_size, step_size / np.where(nrm > 0, nrm, 1.0), 1.0)
    return v * scale


def newton_step_to(target: np.ndarray, positions: np.ndarray, step_size, gain: float = 1.0):
    """Capped Newton step of eq. 13 (m = 1) towards ``target``, in the target-aligned frame."""
    return cap(target - positions, step_size, gain)


def _observations(positions, observed, own="current"):
    """``(T, n_obs, n, d)`` observation table with the robot's own position on the diagonal.

    ``own="current"``: the diagonal is the robot's present position. ``own="snapshot"``: the
    diagonal of ``observed`` is kept (the robot's own recorded position at the time stamp of
    its observations, which the sensing model puts there).
    """
    if observed is None:
        return positions[:, None]  # one shared table (every robot sees the truth)
    if own == "snapshot":
        return observed
    y = observed.copy()
    n = positions.shape[1]
    y[:, np.arange(n), np.arange(n)] = positions
    return y


def _weighted_fit(y, c, w):
    """Best orthogonal placement (reflections allowed) of template ``c`` onto ``y``.

    y : (..., n, d), c : (n, d), w : (..., n) >= 0.
    Returns rot (..., d, d) and shift (..., d) with placement ``c @ rot + shift``.
    """
    ws = w / w.sum(-1, keepdims=True)
    ybar = np.einsum("...j,...jk->...k", ws, y)
    cbar = np.einsum("...j,jk->...k", ws, c)
    cc = c - cbar[..., None, :]
    m = np.einsum("...j,...ja,...jb->...ab", ws, cc, y - ybar[..., None, :])
    u, _, vt = np.linalg.svd(m)
    rot = u @ vt
    shift = ybar - np.einsum("...a,...ab->...b", cbar, rot)
    return rot, shift


def _targets_from_fit(rot, shift, template, n):
    """Robot i's target = its own template point under its own placement."""
    if rot.shape[-3] == 1:  # shared fit
        return np.einsum("na,tab->tnb", template, rot[:, 0]) + shift[:, 0, None, :]
    return np.einsum("na,tnab->tnb", template, rot) + shift


def _fit_weights(adjacency, shape):
    n = adjacency.shape[0]
    w = (adjacency | np.eye(n, dtype=bool)).astype(float)  # robot i uses itself and its neighbours
    if shape[1] == 1:
        if not adjacency[~np.eye(n, dtype=bool)].all():
            raise ValueError("shared observations need a complete graph")
        w = w[:1]
    return np.broadcast_to(w, shape[:2] + (n,)).copy()


# ----------------------------------------------------------------------------------------
# targets
# ----------------------------------------------------------------------------------------
def procrustes_target(positions, observed, template, adjacency, own="current"):
    """Each robot's point of the template least-squares aligned onto its observations."""
    y = _observations(positions, observed, own)
    w = _fit_weights(adjacency, y.shape)
    rot, shift = _weighted_fit(y, template, w)
    return _targets_from_fit(rot, shift, template, positions.shape[1])


def minimax_target(positions, observed, template, adjacency, n_iter: int = 40):
    """Each robot's point of the template minimax-aligned (Lawson IRLS) onto its observations.

    Lawson's iteration for the Chebyshev problem: weighted Procrustes fits with weights
    ``w_j <- w_j r_j / sum_k w_k r_k``, ``r_j`` the residual of point j, from uniform
    weights. Converges to the placement minimizing ``max_j r_j``.
    """
    y = _observations(positions, observed)
    w = _fit_weights(adjacency, y.shape)
    mask = w > 0
    for _ in range(n_iter):
        rot, shift = _weighted_fit(y, template, w)
        fit = np.einsum("na,...ab->...nb", template, rot) + shift[..., None, :]
        r = np.sqrt(((y - fit) ** 2).sum(-1))
        w = np.where(mask, w * (r + 1e-12), 0.0)
        w = w / w.sum(-1, keepdims=True)
    rot, shift = _weighted_fit(y, template, w)
    return _targets_from_fit(rot, shift, template, positions.shape[1])


# ----------------------------------------------------------------------------------------
# laws
# ----------------------------------------------------------------------------------------
def procrustes_newton(positions, observed, template, distances, adjacency, step_size, gain=1.0, own="current"):
    """Capped Newton step (eq. 13, target frame) towards the LS-Procrustes target."""
    z = procrustes_target(positions, observed, template, adjacency, own)
    return newton_step_to(z, positions, step_size, gain)


def minimax_newton(positions, observed, template, distances, adjacency, step_size, gain=1.0, n_iter=40):
    """Capped Newton step (eq. 13, target frame) towards the minimax (Lawson) target."""
    z = minimax_target(positions, observed, template, adjacency, n_iter)
    return newton_step_to(z, positions, step_size, gain)


def lm_squared(positions, observed, template, distances, adjacency, step_size, gain=1.0):
    """Per-robot Levenberg-Marquardt step on robot i's squared-residual target function.

    Robot i's target function (approach 1, eq. 11, one function over all its targets) is
    ``F_i(x) = (||x - Y_ij||^2 - d_ij^2)_j`` (zero exactly on its target set). Its Jacobian
    ``J_i`` has rows ``2 (x - Y_ij)``; the damped Newton (LM) step is
    ``A_i = -(J_i^T J_i + mu_i I)^-1 J_i^T F_i`` with ``mu_i = ||F_i||``, capped at lambda.
    """
    y = _observations(positions, observed)
    if y.shape[1] == 1:
        y = np.broadcast_to(y, (y.shape[0], y.shape[2]) + y.shape[2:])
    n, d = positions.shape[1:]
    diff = positions[:, :, None, :] - y  # (T, n, n, d)
    adj = adjacency[None].astype(float)
    f = ((diff**2).sum(-1) - distances[None] ** 2) * adj
    jac = 2.0 * diff * adj[..., None]
    jtj = np.einsum("tija,tijb->tiab", jac, jac)
    jtf = np.einsum("tija,tij->tia", jac, f)
    mu = np.sqrt((f**2).sum(-1))
    a = -np.linalg.solve(jtj + mu[..., None, None] * np.eye(d), jtf[..., None])[..., 0]
    return cap(a, step_size, gain)


def pairwise_squared(positions, observed, template, distances, adjacency, step_size, gain=None):
    """The paper's eq. 19 with squared-residual error weights, normalized as eq. 16.

    ``A_i = sum_j |delta_ij^2 - d_ij^2| A_ij / ||A_ij||^2`` with the eq. 14 steps
    ``A_ij = [e1 / (1 - e2), e2]``, ``e = Z_ij - X_i``, and ``X_i += lambda A_i/||A_i||``.
    """
    y = _observations(positions, observed)
    if y.shape[1] == 1:
        y = np.broadcast_to(y, (y.shape[0], y.shape[2]) + y.shape[2:])
    n = positions.shape[1]
    diff = positions[:, :, None, :] - y
    delta = np.sqrt((diff**2).sum(-1))
    off = ~np.eye(n, dtype=bool)
    unit = diff / np.where(off & (delta > 1e-12), delta, 1.0)[..., None]
    e = (distances[None] - delta)[..., None] * unit
    den = 1.0 - e[..., 1]
    sing = np.abs(den) <= 1e-12
    a = e.copy()
    a[..., 0] = e[..., 0] / np.where(sing, 1.0, den)
    n2 = (a * a).sum(-1)
    use = adjacency[None] & off & ~sing & (n2 > 1e-24)
    w = np.where(use, np.abs(delta**2 - distances[None] ** 2) / np.where(use, n2, 1.0), 0.0)
    ai = np.einsum("tij,tijk->tik", w, a)
    nrm = np.sqrt((ai * ai).sum(-1, keepdims=True))
    return np.where(nrm > 0, step_size * ai / np.where(nrm > 0, nrm, 1.0), 0.0)


LAWS = {
    "procrustes-newton": procrustes_newton,
    "minimax-newton": minimax_newton,
    "lm-squared": lm_squared,
    "pairwise-squared": pairwise_squared,
}


def gradient_squared(positions, observed, template, distances, adjacency, step_size, gain=0.005):
    """Baseline: ``u_i = -gain sum_j (||p_i - Y_ij||^2 - d_ij^2)(p_i - Y_ij)``, capped at lambda."""
    y = _observations(positions, observed)
    if y.shape[1] == 1:
        y = np.broadcast_to(y, (y.shape[0], y.shape[2]) + y.shape[2:])
    diff = positions[:, :, None, :] - y
    g = ((diff**2).sum(-1) - distances[None] ** 2) * adjacency[None]
    return cap(-np.einsum("tij,tijk->tik", g, diff), step_size, gain)


def fixed_targets(targets):
    """Reference (centralized, not a distributed law): capped straight moves to fixed targets."""

    def step(positions, observed, template, distances, adjacency, step_size, gain=1.0):
        return newton_step_to(targets, positions, step_size, gain)

    return step


LAWS["gradient-squared-np"] = gradient_squared
