"""A small NumPy simulation loop for the reference laws, with sensing models.

Sensing models (per observer i, observed j != i, per step k; a robot always knows its
own position exactly):

* ``noise=sigma``: robot i observes ``X_j(k) + N(0, sigma^2 I)``, drawn independently
  per observer, observed robot and step;
* ``delay=D``: robot i observes ``X_j(k - D)`` (``X_j(0)`` for ``k < D``);
* the diagonal ``observed[:, i, i]`` is robot i's own exact position ``X_i(k - D)``
  (laws use it only with ``own="snapshot"``; by default they use ``X_i(k)``);
* ``loss=p``: each step, robot i's observation of j is refreshed with probability
  ``1 - p`` and otherwise held (zero-order hold); initially every table holds ``X(0)``.

They combine: the refreshed value is ``X_j(k - D) + noise``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["run", "pair_max_error"]


def pair_max_error(x: np.ndarray, distances: np.ndarray, adjacency: np.ndarray) -> np.ndarray:
    """Max over controlled pairs of ``| ||x_i - x_j|| - d_ij |``, ``(T, n, d) -> (T,)``."""
    n = x.shape[1]
    if n > 200:
        out = np.zeros(x.shape[0])
        for s in range(0, n, 100):
            dd = np.sqrt(((x[:, s : s + 100, None] - x[:, None]) ** 2).sum(-1))
            e = np.where(adjacency[None, s : s + 100], np.abs(dd - distances[None, s : s + 100]), 0.0)
            out = np.maximum(out, e.max(axis=(1, 2)))
        return out
    dd = np.sqrt(((x[:, :, None] - x[:, None]) ** 2).sum(-1))
    return np.where(adjacency[None], np.abs(dd - distances[None]), 0.0).max(axis=(1, 2))


def run(
    law,
    x0,
    template,
    distances,
    adjacency,
    *,
    n_steps: int,
    step_size: float = 0.01,
    noise: float = 0.0,
    delay: int = 0,
    loss: float = 0.0,
    tail: int = 200,
    seed: int = 0,
    stop_below: float | None = None,
    **law_kw,
):
    """Run ``law`` from ``x0 (T, n, d)``.

    Returns dict with ``max_error (T, n_steps + 1)``, ``final (T, n, d)``, ``tail (T, tail + 1, n, d)``
    (the last ``tail`` + 1 positions) and ``path (T, n)`` (distance travelled). With
    ``stop_below``, the run ends once every trial is below it (the remaining max errors are
    filled with the last value).
    """
    rng = np.random.default_rng(seed)
    x = np.array(x0, float)
    t_n, n, d = x.shape
    sensed = noise > 0 or delay > 0 or loss > 0
    hist = [x.copy()] if delay > 0 else None
    held = np.broadcast_to(x[:, None], (t_n, n, n, d)).copy() if loss > 0 else None
    err = np.empty((t_n, n_steps + 1))
    tail_buf = np.empty((t_n, tail + 1, n, d))
    path = np.zeros((t_n, n))
    last = n_steps
    for k in range(n_steps + 1):
        err[:, k] = pair_max_error(x, distances, adjacency)
        if k >= n_steps - tail:
            tail_buf[:, k - (n_steps - tail)] = x
        if k == n_steps:
            break
        if stop_below is not None and (err[:, k] < stop_below).all():
            last = k
            break
        obs = None
        if sensed:
            src = hist[max(0, len(hist) - 1 - delay)] if delay > 0 else x
            fresh = np.broadcast_to(src[:, None], (t_n, n, n, d))
            if noise > 0:
                fresh = fresh + rng.normal(scale=noise, size=(t_n, n, n, d))
            if loss > 0:
                upd = rng.random((t_n, n, n, 1)) >= loss
                held = np.where(upd, fresh, held)
                obs = held
            else:
                obs = np.array(fresh)
            # the diagonal: the robot's own position at the observations' time stamp (exact)
            obs[:, np.arange(n), np.arange(n)] = src
        disp = law(x, obs, template, distances, adjacency, step_size, **law_kw)
        path += np.sqrt((disp * disp).sum(-1))
        x = x + disp
        if delay > 0:
            hist.append(x.copy())
            if len(hist) > delay + 1:
                hist.pop(0)
    if last < n_steps:
        err[:, last + 1 :] = err[:, last : last + 1]
        tail_buf[:] = x[:, None]
    return {"max_error": err, "final": x, "tail": tail_buf, "path": path}
