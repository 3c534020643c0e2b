"""Figure of single-robot navigation: the target function's zero curves and the path."""

from __future__ import annotations

import numpy as np

from .trajectory import new_axes

__all__ = ["plot_navigation"]


def plot_navigation(result, ax=None, *, margin: float = 1.5, resolution: int = 400):
    """Zero curves of ``f_1`` and ``f_2`` (eq. 3) with the robot's Newton path (eq. 9-10).

    Parameters
    ----------
    result : NavigationResult
        From :func:`newtonform.navigate`; only 2-D target functions are drawn.
    """
    tf = result.target_function
    if tf.n != 2:
        from ..exceptions import InputError

        raise InputError(f"plot_navigation draws 2-D target functions; this one is {tf.n}-D")
    ax = new_axes(ax)
    pts = np.vstack([tf.targets, result.path])
    lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
    x1, x2 = np.meshgrid(np.linspace(lo[0], hi[0], resolution), np.linspace(lo[1], hi[1], resolution))
    f1 = x1 * x2 - np.polyval(tf.f1_coeffs, x1)
    f2 = x2 - np.polyval(tf.poly_coeffs[0], x1)
    artists = [
        ax.contour(x1, x2, f1, levels=[0.0], colors="tab:blue", linewidths=1.2),
        ax.contour(x1, x2, f2, levels=[0.0], colors="tab:orange", linewidths=1.2),
    ]
    artists += ax.plot([], [], color="tab:blue", label="f1 = 0")
    artists += ax.plot([], [], color="tab:orange", label="f2 = 0")
    artists.append(
        ax.scatter(
            tf.targets[:, 0],
            tf.targets[:, 1],
            marker="*",
            s=150,
            color="gold",
            edgecolors="k",
            zorder=4,
            label="targets",
        )
    )
    artists += ax.plot(
        result.path[:, 0], result.path[:, 1], "-o", color="tab:red", ms=3, lw=1, zorder=5, label="Newton path"
    )
    artists.append(ax.scatter(*result.path[0], color="tab:red", marker="s", s=40, zorder=6, label="start"))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x1")
    ax.set_ylabel("x2")
    ax.set_title(f"Newton navigation: {result.message.split(' (')[0]}")
    ax.legend(fontsize="small", loc="best")
    return artists
