"""The paper's explanatory figures: the shape (fig. 1) and the moving targets (fig. 2).

``plot_formation_shape`` draws a formation's template with its robots numbered and its
desired distances written on the edges. ``plot_moving_targets`` draws, for one robot
``i`` at one configuration, its moving targets ``Z_ij = X_j + d_ij (X_i − X_j)/‖X_i − X_j‖``
(docs/paper-reading.md section 2; :func:`newtonform.laws.literal.moving_target`): the point at the
desired distance ``d_ij`` from each neighbour ``j`` on the line joining ``j`` to ``i``,
marked as a star. ``moving_targets_figure`` puts one such panel per robot.
"""

from __future__ import annotations

import numpy as np

from .trajectory import _colors, new_axes

__all__ = ["plot_formation_shape", "plot_moving_targets", "moving_targets_figure"]


def plot_formation_shape(formation, ax=None, *, label_distances: bool = True, max_labels: int = 30):
    """The desired shape: template points as numbered robots, controlled edges, their lengths (fig. 1).

    For a complete graph only the shortest edges of each robot are drawn as solid lines
    (the outline); the others are dotted. 3-D templates are drawn on their first two
    coordinates.
    """
    ax = new_axes(ax)
    p = np.asarray(formation.template, dtype=float)[:, :2]
    full = np.asarray(formation.template, dtype=float)
    cols = _colors(formation.n_robots)
    artists = []
    edges = formation.edges
    dmin = min((float(np.linalg.norm(full[i] - full[j])) for i, j in edges), default=0.0)
    shown = 0
    for i, j in edges:
        d = float(np.linalg.norm(full[i] - full[j]))
        outline = d <= dmin * (1 + 1e-9) or not formation.is_complete
        artists += ax.plot(
            p[[i, j], 0],
            p[[i, j], 1],
            ls="-" if outline else ":",
            lw=1.4 if outline else 0.8,
            color="0.25" if outline else "0.6",
            zorder=1,
        )
        if label_distances and outline and shown < max_labels:
            mid = p[[i, j]].mean(axis=0)
            artists.append(
                ax.annotate(
                    f"{d:.3g}",
                    mid,
                    textcoords="offset points",
                    xytext=(0, 4),
                    ha="center",
                    fontsize=8,
                    color="0.25",
                )
            )
            shown += 1
    artists.append(ax.scatter(p[:, 0], p[:, 1], s=180, c=cols, edgecolors="k", zorder=3))
    for i, q in enumerate(p):
        artists.append(ax.annotate(str(i), q, ha="center", va="center", fontsize=8, color="w", zorder=4))
    ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.12)
    ax.set_xlabel("x1")
    ax.set_ylabel("x2")
    distinct = ", ".join(f"{v:.4g}" for v in formation.distinct_distances()[:6])
    ax.set_title(f"Desired shape: {formation.name} ({formation.n_robots} robots; d = {distinct})")
    return artists


def plot_moving_targets(positions, formation, robot: int, ax=None):
    """Robot ``robot``'s moving targets at the configuration ``positions`` ``(n_robots, dim)`` (fig. 2).

    Every robot is a dot; the thin lines join ``robot`` to its neighbours; each star is
    the target ``Z_ij`` due to neighbour ``j``, at distance ``d_ij`` from ``j`` on that line.
    """
    from ..laws.literal import moving_target

    ax = new_axes(ax)
    x = np.asarray(positions, dtype=float)
    i = int(robot)
    cols = _colors(formation.n_robots)
    artists = []
    neighbours = np.flatnonzero(formation.adjacency[i])
    targets = np.array(
        [moving_target(x[i], x[j], float(formation.distances[i, j]), i, int(j))[0] for j in neighbours]
    )
    for j, z in zip(neighbours, targets, strict=True):
        far = z if np.linalg.norm(z - x[j]) > np.linalg.norm(x[i] - x[j]) else x[i]
        artists += ax.plot([x[j, 0], far[0]], [x[j, 1], far[1]], color="0.6", lw=0.8, zorder=1)
    artists.append(ax.scatter(x[:, 0], x[:, 1], s=40, c=cols, edgecolors="k", zorder=3))
    artists.append(ax.scatter(x[i, 0], x[i, 1], s=140, c=[cols[i]], edgecolors="k", lw=1.5, zorder=4))
    for k, q in enumerate(x):
        artists.append(
            ax.annotate(str(k), q[:2], textcoords="offset points", xytext=(-9, -11), fontsize=7, color="0.2")
        )
    artists.append(
        ax.scatter(
            targets[:, 0],
            targets[:, 1],
            marker="*",
            s=140,
            c=[cols[int(j)] for j in neighbours],
            edgecolors="k",
            lw=0.6,
            zorder=5,
            label=f"targets of robot {i}",
        )
    )
    for j, z in zip(neighbours, targets, strict=True):
        artists.append(ax.annotate(f"Z{i}{j}", z[:2], textcoords="offset points", xytext=(4, 4), fontsize=7))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x1")
    ax.set_ylabel("x2")
    ax.set_title(f"Robot {i} and its moving targets", fontsize=10)
    return artists


def moving_targets_figure(positions, formation, *, step: int | None = None, ncols: int = 3):
    """One :func:`plot_moving_targets` panel per robot, on a new figure. Returns the figure."""
    from matplotlib.figure import Figure

    n = formation.n_robots
    nrows = -(-n // ncols)
    fig = Figure(figsize=(3.6 * ncols, 3.4 * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for i in range(n):
        plot_moving_targets(positions, formation, i, ax=axes[i])
    for ax in axes[n:]:
        ax.set_axis_off()
    when = f" at step {step}" if step is not None else ""
    fig.suptitle(
        f"Moving targets{when}: Z_ij = X_j + d_ij (X_i - X_j)/||X_i - X_j||, star coloured as robot j"
    )
    return fig
