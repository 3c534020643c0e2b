"""Figures of one run, like the paper's figs 3-11.

``plot_paths`` (figs 3, 9), ``plot_final`` (figs 4, 10), ``plot_distances``
(figs 5, 7, 11) and ``plot_distances_zoom`` (figs 6, 8). Each takes a
:class:`~newtonform.trajectory.Trajectory` and ``ax=None``.

In 2-D, ``plot_paths`` and ``plot_final`` also draw the scene of the run: robots of a
positive radius as discs (at the start and the end), the obstacles of its world and
its reference path (read from the files named in ``traj.params``, or given as
``world=`` / ``path=``). :func:`plot_world`, :func:`plot_reference` and
:func:`plot_discs` draw them on any axes.
"""

from __future__ import annotations

import numpy as np

from ..metrics import fit_template

__all__ = [
    "plot_paths",
    "plot_final",
    "plot_distances",
    "plot_distances_zoom",
    "plot_world",
    "plot_reference",
    "plot_discs",
    "zoom_figure",
    "save_run_figures",
    "new_axes",
    "save_figure",
    "RUN_FIGURES",
    "MAX_DRAWN_ROBOTS",
    "MAX_DRAWN_POINTS",
    "MAX_DRAWN_RECORDS",
    "MAX_DRAWN_PAIRS",
    "drawn_robots",
    "drawn_records",
    "drawn_pairs",
    "run_details",
]

#: Large runs are thinned in the figures: at most this many robots' paths (and, in the
#: final positions, lines to their places; the shape's edges only up to this many robots),
MAX_DRAWN_ROBOTS = 200
#: at most this many points of all curves together (curves x recorded steps; beyond it
#: each curve keeps ``max(MAX_DRAWN_RECORDS, MAX_DRAWN_POINTS // curves)`` evenly spaced
#: records, so a small run keeps every record),
MAX_DRAWN_POINTS = 100_000
#: never fewer than this many recorded steps per curve once thinned,
MAX_DRAWN_RECORDS = 500
#: and this many pairs' distances. The titles say when a figure is thinned.
MAX_DRAWN_PAIRS = 300


def _evenly(n: int, limit: int) -> np.ndarray:
    """``arange(n)``, or ``limit`` evenly spaced indices of it (first and last included)."""
    if n <= limit:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, limit)).astype(np.int64))


def drawn_robots(n_robots: int, limit: int = MAX_DRAWN_ROBOTS) -> np.ndarray:
    """Indices of the robots drawn: all, or ``limit`` evenly spaced ones; ``(min(n_robots, limit),)``."""
    return _evenly(n_robots, limit)


def drawn_records(n_records: int, n_curves: int = 1) -> np.ndarray:
    """Indices of the records drawn of ``n_curves`` curves (first and last included).

    All of them while ``n_curves * n_records <= MAX_DRAWN_POINTS``, else
    ``max(MAX_DRAWN_RECORDS, MAX_DRAWN_POINTS // n_curves)`` evenly spaced ones;
    shape ``(n_drawn,)``.
    """
    if n_records * max(int(n_curves), 1) <= MAX_DRAWN_POINTS:
        return np.arange(n_records)
    return _evenly(n_records, max(MAX_DRAWN_RECORDS, MAX_DRAWN_POINTS // max(int(n_curves), 1)))


def drawn_pairs(formation, limit: int = MAX_DRAWN_PAIRS) -> tuple[np.ndarray, np.ndarray]:
    """The controlled pairs ``(i, j)``, ``i < j``, whose distances are drawn: arrays ``(n_pairs,)``.

    Every edge when there are at most ``limit``; otherwise ``limit`` evenly spaced edges
    among those of the drawn robots (:func:`drawn_robots`), found without listing all the
    edges of a large formation.
    """
    n = formation.n_robots
    robots = drawn_robots(n)
    sub = np.triu(np.asarray(formation.adjacency[np.ix_(robots, robots)], dtype=bool), 1)
    a, b = np.nonzero(sub)
    i, j = robots[a], robots[b]
    keep = _evenly(len(i), limit)
    return i[keep], j[keep]


def _desired(formation, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """``d_ij`` of the pairs ``(i[k], j[k])``, shape ``(n_pairs,)``."""
    d = formation.distances
    return np.array([d[int(a), int(b)] for a, b in zip(i, j, strict=True)], dtype=float)


def _thinned_note(n_drawn: int, n_all: int, what: str) -> str:
    return "" if n_drawn >= n_all else f"{n_drawn} of {n_all} {what}"


def _with_notes(title: str, *notes: str) -> str:
    notes = [n for n in notes if n]
    return title if not notes else f"{title}\n(showing {', '.join(notes)})"


#: The figures of one run and their default file names.
RUN_FIGURES = {
    "paths": "paths.png",
    "final": "final.png",
    "distances": "distances.png",
    "zoom": "distances_zoom.png",
}


def new_axes(ax=None, *, figsize=(6.0, 5.0), projection=None):
    """``ax`` itself, or a new axes on a new (non-pyplot) figure."""
    if ax is not None:
        return ax
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    return fig.add_subplot(projection=projection)


def _colors(n: int):
    import matplotlib as mpl

    cmap = mpl.colormaps["tab10" if n <= 10 else "viridis"]
    if n <= 10:
        return [cmap(i) for i in range(n)]
    return [tuple(c) for c in cmap(np.arange(n) / max(n - 1, 1)).tolist()]


def _is_3d(ax) -> bool:
    return getattr(ax, "name", "") == "3d"


def plot_world(world, ax=None, *, color="0.55"):
    """The obstacles of a 2-D :class:`~newtonform.world.World` as filled patches, its arena as a
    rectangle's outline (other walls are not drawn); returns them."""
    from matplotlib.patches import Circle, Polygon, Rectangle

    ax = new_axes(ax)
    artists = []
    for o in world.obstacles:
        if o.kind == "circle":
            patch = Circle(o.center, o.radius)
        elif o.kind == "polygon":
            patch = Polygon(o.vertices, closed=True)
        elif o.kind == "box" and o.dim == 2:
            patch = Rectangle(o.lo, *(o.hi - o.lo))
        else:
            continue
        patch.set(facecolor=color, edgecolor="0.3", alpha=0.6, zorder=1)
        artists.append(ax.add_patch(patch))
    corners = []
    for o in world.obstacles:
        if o.kind == "circle":
            corners += [o.center - o.radius, o.center + o.radius]
        elif o.kind == "polygon":
            corners += list(o.vertices)
        elif o.kind == "box" and o.dim == 2:
            corners += [o.lo, o.hi]
    arena = getattr(world, "arena", None)
    if arena is not None and arena.dim == 2:
        patch = Rectangle(
            arena.lo, *(arena.hi - arena.lo), fill=False, edgecolor="0.3", linewidth=1.5, zorder=1
        )
        artists.append(ax.add_patch(patch))
        corners += [arena.lo, arena.hi]
    if corners:
        ax.update_datalim(np.array(corners))
    return artists


def plot_reference(points, ax=None, *, color="k"):
    """A reference path ``(n_points, 2)``: a dotted line, its start ``>`` and end ``*``."""
    ax = new_axes(ax)
    pts = np.asarray(points, dtype=float)
    artists = ax.plot(pts[:, 0], pts[:, 1], ls=":", lw=1.2, color=color, label="reference path")
    artists.append(ax.scatter(pts[:1, 0], pts[:1, 1], marker=">", color=color, s=40))
    artists.append(ax.scatter(pts[-1:, 0], pts[-1:, 1], marker="*", color=color, s=60))
    return artists


def plot_discs(positions, radius: float, ax=None, *, colors=None, alpha: float = 0.35):
    """Robots of radius ``radius`` at ``positions`` ``(n_robots, 2)`` as discs; returns the patches."""
    from matplotlib.patches import Circle

    ax = new_axes(ax)
    pos = np.asarray(positions, dtype=float)
    cols = colors or _colors(len(pos))
    out = [
        ax.add_patch(Circle(p[:2], radius, facecolor=c, edgecolor=c, alpha=alpha, zorder=2))
        for p, c in zip(pos, cols, strict=True)
    ]
    ax.update_datalim(np.r_[pos[:, :2] - radius, pos[:, :2] + radius])
    return out


def _scene_of(traj, world=None, path=None):
    """The run's world and reference points (from its params' files when not given), or None."""
    from pathlib import Path

    params = traj.params or {}
    if world is None and isinstance(params.get("world"), str) and Path(params["world"]).is_file():
        from ..world import World

        world = World.from_file(params["world"])
    ref = None
    if path is None and isinstance(params.get("path"), str) and Path(params["path"]).is_file():
        from ..reference import ReferencePath

        path = ReferencePath.from_file(params["path"])
    if path is not None:
        ref = path.waypoints if path.waypoints is not None else path.points(traj.n_steps, 0.0)
    return world, ref


def _draw_scene(traj, ax, world, path, which) -> list:
    if traj.dim != 2 or _is_3d(ax):
        return []
    world, ref = _scene_of(traj, world, path)
    artists = []
    if world is not None:
        artists += plot_world(world, ax)
    if ref is not None:
        artists += plot_reference(ref, ax)
    r = traj.formation.robot_radius
    if r > 0:
        cols = _colors(traj.n_robots)
        for k in which:
            artists += plot_discs(traj.positions[k], r, ax, colors=cols, alpha=0.15 if k == 0 else 0.35)
    return artists


def run_details(traj) -> str:
    """``vehicle (unless the paper's), step rule, seed`` of a run, for titles ("" when none is known).

    A MuJoCo run (``params["backend"] == "mujoco"``) names its base (``MuJoCo unicycle``)
    instead of the pipeline's vehicle stage, which its bodies replace.
    """
    params = getattr(traj, "params", None) or {}
    meta = getattr(traj, "meta", None) or {}
    parts = []
    if params.get("backend") == "mujoco":
        parts.append(f"MuJoCo {params.get('base', 'holonomic')}")
    else:
        vehicle = params.get("vehicle")
        if vehicle is not None and vehicle != "single-integrator":
            parts.append(str(vehicle))
    rule = params.get("step_rule")
    if rule is not None:
        parts.append(f"{rule} step")
    seed = meta.get("seed", params.get("seed"))
    if seed is not None:
        parts.append(f"seed {seed}")
    return ", ".join(str(p) for p in parts)


def _run_label(traj) -> str:
    """``formation, method, vehicle (unless the paper's), step rule, seed`` of a run, for titles."""
    details = run_details(traj)
    return ", ".join([traj.formation.name, traj.method, *([details] if details else [])])


def _marker_legend_handles():
    from matplotlib.lines import Line2D

    return [
        Line2D([], [], ls="", marker="o", color="0.3", label="start"),
        Line2D([], [], ls="", marker="x", color="0.3", label="end"),
    ]


def plot_paths(traj, ax=None, *, max_robots_labelled: int = 12, world=None, path=None):
    """Paths of the robots (first two coordinates; 3-D axes get three), start o, end x.

    A 1-D run is drawn as ``x1`` against the step. In 2-D also the scene (module
    docstring): discs at the start and the end, obstacles, path.
    """
    ax = new_axes(ax, projection="3d" if traj.dim == 3 else None)
    robots = drawn_robots(traj.n_robots)
    recs = drawn_records(len(traj.steps), len(robots))
    pos = traj.positions[recs]
    steps = np.asarray(traj.steps)[recs]
    cols = _colors(traj.n_robots)
    artists = _draw_scene(traj, ax, world, path, (0, -1))
    three = _is_3d(ax) and traj.dim >= 3
    one = traj.dim == 1
    for i in robots:
        if one:
            coords = [np.asarray(steps, dtype=float), pos[:, i, 0]]
        else:
            coords = [pos[:, i, k] for k in range(3 if three else 2)]
        label = f"robot {i}" if traj.n_robots <= max_robots_labelled else None
        artists += ax.plot(*coords, color=cols[i], lw=1.0, label=label)
        artists.append(ax.scatter(*[c[:1] for c in coords], color=cols[i], marker="o", s=25))
        artists.append(ax.scatter(*[c[-1:] for c in coords], color=cols[i], marker="x", s=40))
    if one:
        ax.set_xlabel("step")
        ax.set_ylabel("x1")
    else:
        ax.set_xlabel("x1")
        ax.set_ylabel("x2")
    if three:
        ax.set_zlabel("x3")
    elif not one:
        ax.set_aspect("equal", adjustable="datalim")
    notes = (
        _thinned_note(len(robots), traj.n_robots, "robots"),
        _thinned_note(len(recs), len(traj.steps), "recorded steps"),
    )
    if traj.dim > 3 or (traj.dim == 3 and not three):
        ax.set_title(_with_notes(f"Paths (x1-x2 projection): {_run_label(traj)}", *notes))
    else:
        ax.set_title(_with_notes(f"Paths: {_run_label(traj)}", *notes))
    handles = ax.get_legend_handles_labels()[0] if traj.n_robots <= max_robots_labelled else []
    ax.legend(handles=[*handles, *_marker_legend_handles()], fontsize="small", loc="best")
    return artists


def plot_final(traj, ax=None, *, world=None, path=None):
    """Final positions with the desired shape fitted over them (orthogonal Procrustes).

    The template is moved rigidly (reflection allowed) onto the final positions
    and drawn as open circles; dashed lines join template points at the shortest
    desired distance (the shape's outline; for sparse graphs, the graph's edges).
    When the run did not converge, a thin line joins each robot to its place in the
    fitted shape. A 1-D run is drawn on the ``x1`` axis; in 3-D and higher, the
    ``x1``-``x2`` projection (so labelled). In 2-D also the scene: the robots as
    discs, the obstacles and the path.
    """
    ax = new_axes(ax)
    final = traj.final_positions
    fitted = fit_template(final, traj.formation.template)
    if traj.dim == 1:  # draw on the line x2 = 0
        final = np.c_[final, np.zeros(len(final))]
        fitted = np.c_[fitted, np.zeros(len(fitted))]
    cols = _colors(traj.n_robots)
    artists = _draw_scene(traj, ax, world, path, (-1,))
    f = traj.formation
    small = f.n_robots <= MAX_DRAWN_ROBOTS
    edges = f.edges if small else []
    if f.is_complete and small:
        dmin = f.distances[f.adjacency].min()
        edges = [(i, j) for i, j in edges if f.distances[i, j] <= dmin * (1 + 1e-9)]
    for i, j in edges:
        artists += ax.plot(fitted[[i, j], 0], fitted[[i, j], 1], ls="--", lw=0.8, color="0.6")
    robots = drawn_robots(traj.n_robots)
    if traj.status != "converged":
        for i in robots:
            label = "to its place" if i == robots[0] else None
            artists += ax.plot(
                [final[i, 0], fitted[i, 0]], [final[i, 1], fitted[i, 1]], lw=0.7, color=cols[i], label=label
            )
    artists.append(
        ax.scatter(
            fitted[:, 0],
            fitted[:, 1],
            s=120,
            facecolors="none",
            edgecolors="0.3",
            label="desired shape (fitted)",
        )
    )
    artists.append(ax.scatter(final[:, 0], final[:, 1], c=cols, s=30, zorder=3, label="robots"))
    if traj.n_robots <= 20:
        for i, p in enumerate(final):
            artists.append(ax.annotate(str(i), p[:2], textcoords="offset points", xytext=(5, 5)))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x1")
    title = f"Final positions after {traj.n_steps} steps ({traj.status.replace('_', ' ')})"
    if not small:
        title += f"\n(edges not drawn above {MAX_DRAWN_ROBOTS} robots"
        if traj.status != "converged":
            title += f"; lines to their places for {len(robots)} of {traj.n_robots} robots"
        title += ")"
    if traj.dim == 1:
        ax.set_yticks([])
    else:
        ax.set_ylabel("x2")
    if traj.dim >= 3:
        title += f"\nx1-x2 projection of {traj.dim}-D positions"
    ax.set_title(title)
    ax.legend(fontsize="small", loc="best")
    return artists


def _pair_curves(traj, records: np.ndarray):
    """Distances of the drawn pairs at ``records``: ``(len(records), n_pairs)``, the pairs and a note."""
    f = traj.formation
    i, j = drawn_pairs(f)
    pos = traj.positions[records]
    d = np.sqrt(((pos[:, i, :] - pos[:, j, :]) ** 2).sum(axis=-1))
    n_edges = int(f.adjacency.sum()) // 2 if f.n_robots <= MAX_DRAWN_ROBOTS else None
    if n_edges is not None and len(i) >= n_edges:
        note = ""
    else:
        total = n_edges if n_edges is not None else "many"
        note = f"{len(i)} of {total} pairs"
    return d, (i, j), note


def _distinct(traj, pairs, note: str) -> np.ndarray:
    """The desired distances drawn: all distinct ones, or those of the drawn pairs when thinned."""
    if not note:
        return traj.formation.distinct_distances()
    return np.unique(np.round(_desired(traj.formation, *pairs), 9))


def plot_distances(traj, ax=None, *, steps: slice | None = None):
    """Inter-robot distances over steps, the desired values dashed.

    Large runs are thinned (at most :data:`MAX_DRAWN_PAIRS` pairs, and the records
    of :func:`drawn_records`; the title says so).
    """
    ax = new_axes(ax, figsize=(7.0, 4.5))
    sel = np.arange(len(traj.steps))[slice(None) if steps is None else steps]
    recs = sel[drawn_records(len(sel), len(drawn_pairs(traj.formation)[0]))]
    d, pairs, note = _pair_curves(traj, recs)
    t = np.asarray(traj.steps)[recs]
    artists = []
    marker = "o" if len(t) == 1 else None  # one record (a run of 0 steps): a line of one point is invisible
    for k in range(d.shape[1]):
        artists += ax.plot(t, d[:, k], lw=0.8, marker=marker, ms=4)
    for v in _distinct(traj, pairs, note):
        artists.append(ax.axhline(v, ls="--", color="k", lw=0.8))
    if marker is not None:
        ax.set_xticks(t)
    ax.set_xlabel("step")
    ax.set_ylabel("distance between robots")
    mode = "adaptive step" if traj.adaptive else "fixed step"
    ax.set_title(
        _with_notes(
            f"Inter-robot distances: {traj.formation.name}, {mode}",
            note,
            _thinned_note(len(recs), len(sel), "recorded steps"),
        )
    )
    return artists


def plot_distances_zoom(
    traj, ax=None, *, around: float | None = None, span: float | None = None, last: int = 100
):
    """Zoom on the distances near one desired value over the last ``last`` steps (figs 6, 8).

    Parameters
    ----------
    around : float, optional
        The desired distance to zoom on; default the largest.
    span : float, optional
        Half-height of the window; default ``6 * lambda`` (initial step size).
    """
    ax = new_axes(ax, figsize=(7.0, 4.5))
    start = max(int(traj.steps[-1]) - last, 0)
    sel = np.flatnonzero(traj.steps >= start)
    recs = sel[drawn_records(len(sel), len(drawn_pairs(traj.formation)[0]))]
    d, pairs, note = _pair_curves(traj, recs)
    values = _distinct(traj, pairs, note)
    around = float(values.max()) if around is None else float(around)
    span = 6.0 * float(traj.step_sizes[0].max()) if span is None else float(span)
    t = np.asarray(traj.steps)[recs]
    artists = []
    for k in range(d.shape[1]):
        artists += ax.plot(t, d[:, k], lw=0.8)
    artists.append(ax.axhline(around, ls="--", color="k", lw=0.8))
    ax.set_ylim(around - span, around + span)
    if t[-1] > t[0]:  # a run of 0 steps has one record: let matplotlib pad the single point
        ax.set_xlim(t[0], t[-1])
    ax.set_xlabel("step")
    ax.set_ylabel("distance between robots")
    ax.set_title(_with_notes(f"Zoom near d = {around:.4g} (last {len(t) - 1} steps)", note))
    return artists


def save_figure(ax, path, *, dpi: int = 120) -> None:
    """Save the figure holding ``ax`` to ``path``."""
    ax.figure.savefig(path, dpi=dpi)


def zoom_figure(traj, *, max_panels: int = 4, last: int = 100):
    """A figure of zoom panels (:func:`plot_distances_zoom`), one per desired distance.

    With more distinct desired distances than ``max_panels``, evenly spaced ones
    (smallest and largest included) are shown. Returns the figure.
    """
    from matplotlib.figure import Figure

    _, pairs, note = _pair_curves(traj, np.arange(1))
    values = _distinct(traj, pairs, note)
    if len(values) > max_panels:
        values = values[np.unique(np.linspace(0, len(values) - 1, max_panels).round().astype(int))]
    fig = Figure(figsize=(4.0 * len(values), 3.8), layout="constrained")
    for ax, v in zip(fig.subplots(1, len(values), squeeze=False)[0], values, strict=True):
        plot_distances_zoom(traj, ax=ax, around=float(v), last=last)
    return fig


def save_run_figures(traj, directory, filenames: dict | None = None) -> dict:
    """Write the figures of one run into ``directory``.

    Parameters
    ----------
    traj : Trajectory
    directory : path-like
    filenames : dict, optional
        Figure kind (keys of :data:`RUN_FIGURES`) to file name; kinds left out are
        not drawn. Default :data:`RUN_FIGURES`.

    Returns
    -------
    dict
        Kind to the path written. A run of 0 steps has no zoom figure (there are no
        last steps to zoom on): it is not drawn, and one left in ``directory`` by an
        earlier run is deleted.
    """
    from pathlib import Path

    directory = Path(directory)
    filenames = RUN_FIGURES if filenames is None else filenames
    plotters = {"paths": plot_paths, "final": plot_final, "distances": plot_distances}
    written = {}
    for kind, name in filenames.items():
        if kind == "zoom" and len(traj.steps) < 2:
            (directory / name).unlink(missing_ok=True)  # it would show another run
            continue
        if kind == "zoom":
            fig = zoom_figure(traj)
        else:
            ax = new_axes(projection="3d" if kind == "paths" and traj.dim == 3 else None)
            plotters[kind](traj, ax=ax)
            fig = ax.figure
        fig.savefig(directory / name, dpi=120)
        written[kind] = directory / name
    return written
