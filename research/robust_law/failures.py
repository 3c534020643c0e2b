"""Classifier of runs that end above tolerance, and shape errors up to rigid motion.

Inputs: the per-step max pair error ``e (T, K + 1)`` (``e[:, k] = max_ij |delta_ij(k) - d_ij|``)
and the tail positions ``tail (T, W + 1, n, d)``, the last ``W + 1`` positions (``W`` =
``window``, default 200 steps), plus the step size ``lambda``.

Per trial, over the final window (steps ``K - W .. K``):

* ``path``  = max over robots of the distance travelled in the window;
* ``net``   = max over robots of ``||x_i(K) - x_i(K - W)||``;
* ``drop``  = ``e(K - W) - e(K)`` (progress of the max error over the window);
* ``swing`` = ``max e - min e`` over the window.

Classes (first match wins):

``converged``      ``e(K) < tol``.
``still-moving``   ``drop > rel_drop * e(K - W)`` (default 2 %): the error is still falling;
                   more steps would likely finish.
``local-minimum``  the configuration has stopped and the error plateaus: ``net < stop_frac * W *
                   lambda`` (default 5 %, i.e. 0.1 length units over 200 steps at lambda =
                   0.01) and ``|drop| <= rel_drop * e(K - W)``. Sub-flag ``chatter``: the
                   robots still travel (``path >= stop_frac * W * lambda``), e.g. the
                   normalized eq. 16 step jittering at amplitude lambda around the stuck
                   configuration.
``oscillation``    no progress, the robots travel (``path >= stop_frac * W * lambda``) and go
                   back and forth (``net < osc_frac * path``, default 0.5) with a net motion
                   above the local-minimum threshold.
``drift``          anything else: the robots keep moving (mostly one way) without reducing
                   the error, e.g. a rigid drift or rotation in a wrong configuration.

Shape errors (of the final positions): ``shape_error_o`` = RMS Procrustes residual over
O(d) (rotations and reflections), ``shape_error_so`` = over SO(d) (rotations only);
``mirrored`` = ``shape_error_so - shape_error_o > mirror_tol`` (default 1e-6): the
configuration is closer to the mirror image of the template (with the robots' labels)
than to the template itself. Shape errors are zero exactly for a formed shape (up to a
reflection for ``shape_error_o``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["classify", "shape_errors", "CLASSES", "summarize"]

CLASSES = ("converged", "still-moving", "local-minimum", "oscillation", "drift")


def shape_errors(positions: np.ndarray, template: np.ndarray):
    """``(shape_error_o, shape_error_so)`` of ``positions (..., n, d)``."""
    p = positions - positions.mean(axis=-2, keepdims=True)
    c = template - template.mean(axis=0)
    m = np.swapaxes(c, -1, -2) @ p
    u, s, vt = np.linalg.svd(m)
    r_o = u @ vt
    det = np.linalg.det(r_o)
    dfix = np.ones(s.shape)
    dfix[..., -1] = np.sign(det)
    r_so = (u * dfix[..., None, :]) @ vt
    e_o = np.sqrt(((c @ r_o - p) ** 2).sum(-1).mean(-1))
    e_so = np.sqrt(((c @ r_so - p) ** 2).sum(-1).mean(-1))
    return e_o, e_so


def classify(
    max_error,
    tail,
    template,
    step_size: float,
    tol: float = 0.05,
    *,
    rel_drop: float = 0.02,
    stop_frac: float = 0.05,
    osc_frac: float = 0.5,
    mirror_tol: float = 1e-6,
):
    """Classify every trial; returns a dict of per-trial arrays (``class`` as strings)."""
    e = np.asarray(max_error)
    w = tail.shape[1] - 1
    steps = np.sqrt((np.diff(tail, axis=1) ** 2).sum(-1))  # (T, W, n)
    path = steps.sum(1).max(-1)
    net = np.sqrt(((tail[:, -1] - tail[:, 0]) ** 2).sum(-1)).max(-1)
    e0, e1 = e[:, -1 - w], e[:, -1]
    drop = e0 - e1
    swing = e[:, -1 - w :].max(1) - e[:, -1 - w :].min(1)
    cls = np.full(e.shape[0], "drift", dtype=object)
    thr = stop_frac * w * step_size
    moving = path >= thr
    plateau = np.abs(drop) <= rel_drop * e0
    cls[moving & (drop <= rel_drop * e0) & (net < osc_frac * path)] = "oscillation"
    cls[(net < thr) & plateau] = "local-minimum"
    cls[drop > rel_drop * e0] = "still-moving"
    cls[e1 < tol] = "converged"
    chatter = (cls == "local-minimum") & moving
    e_o, e_so = shape_errors(tail[:, -1], template)
    return {
        "class": cls,
        "path": path,
        "net": net,
        "drop": drop,
        "swing": swing,
        "final_error": e1,
        "shape_error_o": e_o,
        "shape_error_so": e_so,
        "mirrored": (e_so - e_o) > mirror_tol,
        "chatter": chatter,
    }


def summarize(res) -> str:
    """``class: count`` for the failures, plus the typical final error of the local minima."""
    cls = res["class"]
    parts = []
    for c in CLASSES[1:]:
        k = int((cls == c).sum())
        if k:
            sel = cls == c
            extra = f", chatter {int(res['chatter'][sel].sum())}" if c == "local-minimum" else ""
            parts.append(f"{c} {k} (final max err med {np.median(res['final_error'][sel]):.3f}{extra})")
    return "; ".join(parts) if parts else "none"
