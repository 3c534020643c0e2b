"""NumPy reference of the frame-consensus Newton law and the sparse-graph baselines.

Problem: robot ``i`` senses the relative positions of its graph neighbours ``N_i`` only
(a k-nearest-neighbour graph of the template, or the robots within a sensing radius).
``newton-robust`` fits the template to ``N_i + {i}`` alone; on a sparse graph those local
fits disagree (each robot's fit has its own rotation) and the robots drift.

Frame consensus (candidate ``frames``): robot ``i`` keeps a *frame*, a placement
``x = c @ R_i + t_i`` of the whole template (``R_i`` orthogonal, reflections allowed), and
sends it to its neighbours once per step (one message of ``d^2 + d`` numbers per robot
and step). Each step it re-fits its frame by weighted orthogonal Procrustes to

* what it senses: the pairs ``(c_j, Y_j)``, ``j in N_i + {i}``, weight 1 each;
* what its neighbours say: for each neighbour ``j`` and each point ``k in N_i + {i}``,
  the pair ``(c_k, c_k @ R_j + t_j)`` (robot ``j``'s frame evaluated at the points robot
  ``i`` knows), weight ``mu / (|N_i| + 1)`` each, so that a neighbour's frame weighs
  ``mu`` times one observation;

and takes the capped Newton step of eq. 13 (m = 1, in the target-aligned frame:
``A_i = Z_i - X_i``) towards its own template point under its own frame,
``Z_i = c_i @ R_i + t_i``, moving ``min(lambda, g ||A_i||)`` as newton-robust does.

A fixed point has every frame equal (on a connected graph) and every robot on its point of
that common placement: the whole shape, not only the sensed edges. With ``mu = 0`` the law
is newton-robust on the graph.
"""

from __future__ import annotations

import numpy as np

__all__ = ["neighbour_table", "frames_run", "cap"]


def cap(a: np.ndarray, step_size: float, gain: float) -> np.ndarray:
    """``min(step_size, gain ||a||) a / ||a||`` along the last axis (zero stays zero)."""
    v = gain * a
    nrm = np.sqrt((v * v).sum(-1, keepdims=True))
    return v * np.where(nrm > step_size, step_size / np.where(nrm > 0, nrm, 1.0), 1.0)


def neighbour_table(n: int, edges) -> tuple[np.ndarray, np.ndarray]:
    """Padded neighbour lists ``(n, m)`` and their mask, ``m`` the largest degree."""
    nb = [[] for _ in range(n)]
    for i, j in edges:
        nb[i].append(j)
        nb[j].append(i)
    m = max(len(v) for v in nb)
    idx = np.zeros((n, m), dtype=np.intp)
    mask = np.zeros((n, m), dtype=bool)
    for i, v in enumerate(nb):
        idx[i, : len(v)] = sorted(v)
        mask[i, : len(v)] = True
    return idx, mask


def _fit(src, dst, w, hand=None):
    """Weighted orthogonal Procrustes, batched: ``dst ~ src @ R + t``.

    src, dst : (..., p, d); w : (..., p) >= 0; hand : None, or (...) of +-1, the sign that
    ``det R`` must have (the best rotation, or the best reflection). Returns R (..., d, d),
    t (..., d) and the evidence ``(...)`` of the unconstrained fit's handedness:
    ``sign(det) * s_min / sum(s)`` of the weighted cross-covariance (how much worse, relative
    to the fit, the other handedness would be).
    """
    ws = w / w.sum(-1, keepdims=True)
    sbar = np.einsum("...p,...pd->...d", ws, src)
    dbar = np.einsum("...p,...pd->...d", ws, dst)
    m = np.einsum("...p,...pa,...pb->...ab", ws, src - sbar[..., None, :], dst - dbar[..., None, :])
    u, sv, vt = np.linalg.svd(m)
    det = np.sign(np.linalg.det(u @ vt))
    evidence = det * sv[..., -1] / np.maximum(sv.sum(-1), 1e-300)
    if hand is not None:
        u = u.copy()
        u[..., :, -1] *= (hand * det)[..., None]
    r = u @ vt
    return r, dbar - np.einsum("...a,...ab->...b", sbar, r), evidence


def _project(q, hand):
    """The orthogonal matrix nearest ``q`` (..., d, d), of determinant ``hand`` when given."""
    u, _, vt = np.linalg.svd(q)
    if hand is not None:
        det = np.sign(np.linalg.det(u @ vt))
        u = u.copy()
        u[..., :, -1] *= (hand * det)[..., None]
    return u @ vt


def _mix(q, idx, mask, src, obs, w_obs, hand, mu):
    """One linear mixing step: ``((R, Q_new), t)``; see ``frames_run(mixing="linear")``."""
    r_loc, _, _ = _fit(src, obs, w_obs, hand)
    nb = (q[:, idx] * mask[..., None, None]).sum(2)  # (T, n, d, d)
    q_new = (r_loc + mu * nb) / (1.0 + mu * mask.sum(-1))[..., None, None]
    r = _project(q_new, hand)
    ws = w_obs / w_obs.sum(-1, keepdims=True)
    sbar = np.einsum("...p,...pd->...d", ws, src)
    obar = np.einsum("...p,...pd->...d", ws, obs)
    return (r, q_new), obar - np.einsum("...a,...ab->...b", sbar, r)


def frames_run(
    x0: np.ndarray,
    template: np.ndarray,
    edges=None,
    *,
    n_steps: int,
    step_size: float = 0.01,
    mu: float = 4.0,
    gain: float = 0.1,
    stop_below: float | None = None,
    handedness: str = "flood",
    sensing_radius: float | None = None,
    mixing: str = "linear",
) -> dict:
    """Run the frame-consensus law from ``x0 (T, n, d)``.

    The graph is ``edges`` (fixed), or, with ``sensing_radius``, the robots within that
    distance of each other at each step (then ``edges`` is ignored).

    Returns ``all_pairs (T, n_steps + 1)``, the max over ALL pairs of
    ``| ||x_i - x_j|| - d_ij |`` (the whole shape), ``edges (T, n_steps + 1)`` the same over
    the fixed graph's edges (all pairs with a radius), ``final (T, n, d)``, the last frames
    ``rot``, ``shift`` and ``steps`` (the number of steps run: one frame message of
    ``d^2 + d + 2`` numbers per robot and step). With ``stop_below`` the run ends once every
    trial's all-pairs error is below it (later entries repeat the last value).

    ``handedness``: ``"free"`` lets each fit choose rotation or reflection (neighbouring
    frames can then settle in opposite handedness, a stable split); ``"flood"``: every robot
    starts with the handedness and evidence of its own local fit and adopts, each step, the
    handedness of the strongest evidence among itself and its neighbours (max-consensus: two
    more numbers per message), after which every fit is constrained to that handedness;
    ``"rotation"``: rotations only.

    ``mixing``: ``"procrustes"`` fits the frame to the observations and the neighbours'
    frames together, projecting onto the orthogonal matrices at every robot and step (the
    rotations then can settle *twisted* around a cycle of the graph, each robot's frame
    turned a little against its neighbours', a stable state that is not the shape);
    ``"linear"`` keeps an unconstrained ``d x d`` estimate ``Q_i`` per robot, mixed linearly
    with the neighbours' (``Q_i <- (R_i^loc + mu sum_j Q_j) / (1 + mu |N_i|)``, ``R_i^loc``
    robot i's own Procrustes rotation of its neighbourhood), and projects it onto the
    orthogonal matrices of the agreed handedness only to place its target, the auxiliary-
    variable device of orientation alignment (Oh and Ahn 2014) that leaves no twisted state;
    the translation is robot i's local fit under that rotation.
    """
    x = np.array(x0, dtype=float)
    t_n, n, d = x.shape
    c = np.asarray(template, dtype=float)
    if sensing_radius is None:
        idx, fixed = neighbour_table(n, edges)
        e = np.asarray(edges)
    else:
        idx = np.array([[j for j in range(n) if j != i] for i in range(n)], dtype=np.intp)
        e = np.array(np.triu_indices(n, 1)).T
    m = idx.shape[1]
    pts = np.concatenate([np.arange(n)[:, None], idx], axis=1)  # (n, m+1): i then N_i
    cp = c[pts]  # (n, m+1, d)
    dist = np.sqrt(((c[:, None] - c[None]) ** 2).sum(-1))
    src = np.concatenate([cp, np.repeat(cp[:, None], m, axis=1).reshape(n, m * (m + 1), d)], axis=1)
    src = np.broadcast_to(src, (t_n,) + src.shape)

    def neighbours(x):
        if sensing_radius is None:
            return np.broadcast_to(fixed, (t_n, n, m))
        gap = np.sqrt(((x[:, :, None] - x[:, idx]) ** 2).sum(-1))  # (T, n, m)
        return gap <= sensing_radius

    def weights(mask):
        """Observations (weight 1), then neighbour j's frame at robot i's m + 1 points."""
        pmask = np.concatenate([np.ones((t_n, n, 1), bool), mask], axis=-1)
        w_nb = (mu / pmask.sum(-1))[..., None, None] * (mask[..., :, None] & pmask[..., None, :])
        return pmask.astype(float), np.concatenate(
            [pmask.astype(float), w_nb.reshape(t_n, n, m * (m + 1))], axis=-1
        )

    # initial frames: the local fits (mu = 0)
    mask = neighbours(x)
    w_obs, w = weights(mask)
    rot, shift, ev = _fit(src[:, :, : m + 1], x[:, pts], w_obs)
    strength, hand = np.abs(ev), np.where(ev < 0, -1.0, 1.0)
    if handedness == "rotation":
        hand = np.ones_like(hand)
    if handedness != "free":
        rot, shift, _ = _fit(src[:, :, : m + 1], x[:, pts], w_obs, hand)
    q = rot.copy()  # the linear estimates start at the local fits
    all_err = np.empty((t_n, n_steps + 1))
    edge_err = np.empty((t_n, n_steps + 1))
    iu = np.triu_indices(n, 1)

    def errors(x):
        dd = np.sqrt(((x[:, :, None] - x[:, None]) ** 2).sum(-1))
        a = np.abs(dd - dist)
        return a[:, iu[0], iu[1]].max(-1), a[:, e[:, 0], e[:, 1]].max(-1)

    last = n_steps
    for k in range(n_steps + 1):
        all_err[:, k], edge_err[:, k] = errors(x)
        if k == n_steps or (stop_below is not None and (all_err[:, k] < stop_below).all()):
            last = k
            break
        if sensing_radius is not None:
            mask = neighbours(x)
            w_obs, w = weights(mask)
        # neighbour frames (sent last step) evaluated at robot i's points
        rj, tj = rot[:, idx], shift[:, idx]  # (T, n, m, d, d), (T, n, m, d)
        pred = np.einsum("npa,tnmab->tnmpb", cp, rj) + tj[:, :, :, None, :]
        dst = np.concatenate([x[:, pts], pred.reshape(t_n, n, m * (m + 1), d)], axis=2)
        if handedness == "flood":
            cand = np.where(mask, strength[:, idx], -1.0)  # (T, n, m)
            best = cand.argmax(-1)[..., None]
            nb_strength = np.take_along_axis(cand, best, -1)[..., 0]
            take = nb_strength > strength
            hand = np.where(take, np.take_along_axis(hand[:, idx], best, -1)[..., 0], hand)
            strength = np.where(take, nb_strength, strength)
        h = None if handedness == "free" else hand
        if mixing == "linear":
            rot, shift = _mix(q, idx, mask, src[:, :, : m + 1], x[:, pts], w_obs, h, mu)
            q = rot[1]
            rot, shift = rot[0], shift
        else:
            rot, shift, _ = _fit(src, dst, w, h)
        z = np.einsum("na,tnab->tnb", c, rot) + shift
        x = x + cap(z - x, step_size, gain)
    all_err[:, last + 1 :] = all_err[:, last : last + 1]
    edge_err[:, last + 1 :] = edge_err[:, last : last + 1]
    return {"all_pairs": all_err, "edges": edge_err, "final": x, "rot": rot, "shift": shift, "steps": last}
