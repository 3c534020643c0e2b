"""One frame of a run, drawn once and updated in place: the artists behind every animation.

A :class:`FormationFrames` draws, on one 2-D axes,

* the robots as discs of radius :func:`robot_radius` (in data units), coloured as in
  :func:`newtonform.plotting.trajectory.plot_paths`;
* their headings as short arrows, when the trajectory has a ``headings`` array of shape
  ``(n_records, n_robots)`` (angles in radians from the ``x1`` axis; skipped when absent);
* the formation's controlled edges, coloured by their error ``|‖X_i − X_j‖ − d_ij|``
  (eq. 18) on a logarithmic scale, with a colour bar marking the convergence tolerance;
* each robot's trail (its path up to the frame);
* the obstacles of a world (:func:`draw_obstacles`), when there is one;
* the robots' numbers (0 to ``n_robots - 1``, the rows of the formation), one small
  label beside each disc, for runs of at most :data:`MAX_LABELLED_ROBOTS` robots;
* a step counter with the largest pair error at that step.

The title names the formation, the law, the vehicle (or the MuJoCo base), the step rule
and the seed (:func:`frame_title`).

``update(r)`` moves every artist to record ``r`` of the trajectory and returns them, which
is what :class:`matplotlib.animation.FuncAnimation` calls. 3-D runs are drawn projected on
their first two coordinates, and the axes title says so. Runs of more than
``MAX_DRAWN_ROBOTS`` (200) robots are thinned, as the title says too: no edges, and the
trails of 200 evenly chosen robots.

Arrays: ``positions`` ``(n_records, n_robots, dim)``, ``steps`` ``(n_records,)``.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import InputError

__all__ = [
    "FormationFrames",
    "frame_indices",
    "robot_radius",
    "draw_obstacles",
    "edge_arrays",
    "DEFAULT_MAX_FRAMES",
    "DEFAULT_RADIUS_FRACTION",
    "MAX_LABELLED_ROBOTS",
    "frame_title",
]

#: Frame budget of an animation: longer runs are thinned to this many frames.
DEFAULT_MAX_FRAMES = 200
#: Robot radius, when the run has none, as a fraction of the formation's largest desired distance.
DEFAULT_RADIUS_FRACTION = 0.04
#: Runs of up to this many robots get a number beside each robot (as the final-positions figure).
MAX_LABELLED_ROBOTS = 20


def frame_indices(n_records: int, max_frames: int | None = DEFAULT_MAX_FRAMES) -> np.ndarray:
    """Records to draw: all of them, or ``max_frames`` evenly spaced ones.

    The first and the last record are always included; the indices are strictly
    increasing, so no record is drawn twice.

    Parameters
    ----------
    n_records : int
        ``>= 1``.
    max_frames : int or None
        ``>= 2``; None keeps every record.

    Returns
    -------
    ndarray of int, shape (n_frames,)
        ``n_frames = min(n_records, max_frames)``.
    """
    if isinstance(n_records, bool) or not isinstance(n_records, (int, np.integer)) or n_records < 1:
        raise InputError(
            f"The 'n_records' parameter of frame_indices must be an int >= 1. Got {n_records!r}."
        )
    if max_frames is None or n_records <= max_frames:
        return np.arange(n_records)
    if isinstance(max_frames, bool) or not isinstance(max_frames, (int, np.integer)) or max_frames < 2:
        raise InputError(
            f"The 'max_frames' parameter of frame_indices must be an int >= 2 or None. Got {max_frames!r}."
        )
    # round(linspace) of n_records - 1 >= max_frames - 1 gaps: consecutive values differ by >= 1
    return np.round(np.linspace(0, n_records - 1, int(max_frames))).astype(np.int64)


def robot_radius(traj, default: float | None = None) -> float:
    """The radius of the robots' discs, in the run's length unit.

    The first of: ``traj.robot_radius``, ``traj.params["robot_radius"]``,
    ``traj.formation.robot_radius`` and ``traj.meta["robot_radius"]`` that is a number
    > 0; otherwise ``default``, and without one :data:`DEFAULT_RADIUS_FRACTION` times the
    formation's largest desired distance (a drawing size, not a physical one).
    """
    candidates = [
        getattr(traj, "robot_radius", None),
        (getattr(traj, "params", None) or {}).get("robot_radius"),
        getattr(getattr(traj, "formation", None), "robot_radius", None),
        (getattr(traj, "meta", None) or {}).get("robot_radius"),
        default,
    ]
    for r in candidates:
        if isinstance(r, (int, float, np.integer, np.floating)) and not isinstance(r, bool):
            if np.isfinite(r) and r > 0:
                return float(r)
    size = float(traj.formation.distances.max())
    return DEFAULT_RADIUS_FRACTION * size if size > 0 else 0.1


def draw_obstacles(ax, world) -> list:
    """Draw the obstacles of ``world`` on ``ax`` (first two coordinates) and return the patches.

    ``world`` is None (nothing is drawn) or any object with an ``obstacles`` sequence, as
    :class:`newtonform.world.World`. Each obstacle is drawn by its own ``draw(ax)`` method
    when it has one (returning its artists), otherwise by its shape: ``center`` and
    ``radius`` (a circle, or a sphere's equatorial disc), ``vertices`` (a polygon) or
    ``lo`` and ``hi`` (an axis-aligned box).
    """
    if world is None:
        return []
    from matplotlib.patches import Circle, Polygon, Rectangle

    style = dict(facecolor="0.75", edgecolor="0.35", lw=1.0, zorder=1)
    artists = []
    for k, ob in enumerate(getattr(world, "obstacles", ())):
        if callable(getattr(ob, "draw", None)):
            drawn = ob.draw(ax)
            artists += list(drawn) if isinstance(drawn, (list, tuple)) else [drawn]
            continue
        if hasattr(ob, "center") and hasattr(ob, "radius"):
            c = np.asarray(ob.center, dtype=float)
            patch = Circle((c[0], c[1]), float(ob.radius), **style)
        elif hasattr(ob, "vertices"):
            patch = Polygon(np.asarray(ob.vertices, dtype=float)[:, :2], closed=True, **style)
        elif hasattr(ob, "lo") and hasattr(ob, "hi"):
            lo, hi = np.asarray(ob.lo, dtype=float), np.asarray(ob.hi, dtype=float)
            patch = Rectangle((lo[0], lo[1]), hi[0] - lo[0], hi[1] - lo[1], **style)
        else:
            raise InputError(
                f"cannot draw obstacle {k} ({type(ob).__name__}): it needs a draw(ax) method, "
                "center and radius, vertices, or lo and hi"
            )
        artists.append(ax.add_patch(patch))
    return artists


def _world_extent(world) -> np.ndarray | None:
    """``[[x_lo, y_lo], [x_hi, y_hi]]`` of the obstacles, or None."""
    pts = []
    for ob in getattr(world, "obstacles", ()) if world is not None else ():
        if hasattr(ob, "center") and hasattr(ob, "radius"):
            c, r = np.asarray(ob.center, dtype=float)[:2], float(ob.radius)
            pts += [c - r, c + r]
        elif hasattr(ob, "vertices"):
            pts += list(np.asarray(ob.vertices, dtype=float)[:, :2])
        elif hasattr(ob, "lo") and hasattr(ob, "hi"):
            pts += [np.asarray(ob.lo, dtype=float)[:2], np.asarray(ob.hi, dtype=float)[:2]]
    return np.array([np.min(pts, axis=0), np.max(pts, axis=0)]) if pts else None


def frame_title(traj) -> str:
    """The title of an animation: ``formation, law`` and a line with the vehicle, step rule and seed.

    The vehicle is left out for single integrators (the paper's robots); a MuJoCo run
    (``params["backend"] == "mujoco"``) names its base instead. A run without parameters
    (no step rule recorded) gets the first line only.
    """
    from ..plotting.trajectory import run_details

    name = getattr(traj.formation, "name", "formation")
    method = getattr(traj, "method", "")
    head = f"{name}, {method}" if method else name
    details = run_details(traj)
    return f"{head}\n{details}" if details else head


def _run_world(traj):
    """``traj.world``, else the world file named in ``traj.params["world"]`` when it exists, else None."""
    world = getattr(traj, "world", None)
    if world is not None:
        return world
    name = (getattr(traj, "params", None) or {}).get("world")
    if isinstance(name, str):
        from pathlib import Path

        if Path(name).is_file():
            from ..world import World

            return World.from_file(name)
    return None


def edge_arrays(formation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The controlled pairs ``i < j`` and their desired distances: ``(I, J, d)``, each ``(n_edges,)``."""
    ii, jj = np.nonzero(np.triu(formation.adjacency))
    if isinstance(formation.distances, np.ndarray):
        d = np.asarray(formation.distances)[ii, jj]
    else:  # template-defined formation: never build the (n, n) matrix
        t = np.asarray(formation.template, dtype=float)
        d = np.linalg.norm(t[ii] - t[jj], axis=1)
    return ii.astype(np.int64), jj.astype(np.int64), np.asarray(d, dtype=float)


class FormationFrames:
    """The artists of one run on one axes, updated to any recorded step.

    Parameters
    ----------
    traj : Trajectory
        Or any object with ``positions`` ``(n_records, n_robots, dim)``, ``steps``
        ``(n_records,)``, ``formation``, ``max_error`` ``(n_steps + 1,)`` and
        ``tolerance``; optional ``headings`` ``(n_records, n_robots)`` and ``world``.
    ax : matplotlib Axes, optional
        A 2-D axes; a new figure when omitted (see :func:`new_figure`).
    world : optional
        Obstacles to draw (:func:`draw_obstacles`); default ``traj.world`` if present, else
        the world file of the run's parameters (``params["world"]``, as ``--world``) when
        it still exists.
    radius : float, optional
        Disc radius; default :func:`robot_radius`.
    trail : int or None
        Records of trail behind each robot; None draws the whole path so far, 0 none.
    colorbar : bool
        Add the edge-error colour bar to the axes' figure.
    """

    def __init__(self, traj, ax=None, *, world=None, radius=None, trail=None, colorbar=True):
        from matplotlib.collections import EllipseCollection, LineCollection
        from matplotlib.colors import LogNorm

        from ..plotting.trajectory import MAX_DRAWN_ROBOTS, _colors, drawn_robots, new_axes

        self.traj = traj
        self.ax = ax = new_axes(ax, figsize=(6.4, 5.6))
        pos = np.asarray(traj.positions, dtype=float)
        if pos.ndim != 3:
            raise InputError(f"positions must have shape (n_records, n_robots, dim). Got {pos.shape}.")
        self.positions = pos
        # a 1-D run moves along the x1 axis (x2 = 0)
        self.xy = pos[..., :2] if pos.shape[-1] >= 2 else np.concatenate([pos, np.zeros_like(pos)], axis=-1)
        self.steps = np.asarray(traj.steps)
        n_rec, n, dim = pos.shape
        self.world = _run_world(traj) if world is None else world
        self.radius = robot_radius(traj) if radius is None else float(radius)
        self.trail = trail
        headings = getattr(traj, "headings", None)
        self.headings = None if headings is None else np.asarray(headings, dtype=float)
        if self.headings is not None and self.headings.shape != (n_rec, n):
            raise InputError(
                f"headings must have shape (n_records, n_robots) = {(n_rec, n)}. Got {self.headings.shape}."
            )
        # large runs: no edges (a complete graph of N robots has N(N-1)/2), trails of some robots
        self.thinned = n > MAX_DRAWN_ROBOTS
        if self.thinned:
            self.ii = self.jj = np.zeros(0, dtype=np.int64)
            self.desired = np.zeros(0)
        else:
            self.ii, self.jj, self.desired = edge_arrays(traj.formation)
        self.trail_robots = drawn_robots(n)
        tol = float(getattr(traj, "tolerance", 0.05))
        self.tolerance = tol
        self._max_error = np.asarray(getattr(traj, "max_error", np.zeros(0)), dtype=float)

        cols = _colors(n)
        self.obstacles = draw_obstacles(ax, self.world)
        self.trails = (
            [ax.plot([], [], color=cols[i], lw=0.8, alpha=0.7, zorder=2)[0] for i in self.trail_robots]
            if trail != 0
            else []
        )
        errs = self.edge_errors(0)
        sample = frame_indices(n_rec, DEFAULT_MAX_FRAMES)
        vmax = max(float(np.max(self.edge_errors(sample))) if len(self.ii) else tol, 10.0 * tol)
        self.norm = LogNorm(vmin=tol / 10.0, vmax=vmax)
        self.edges = LineCollection(
            self._segments(0), cmap="plasma", norm=self.norm, linewidths=1.6, alpha=0.9, zorder=3
        )
        self.edges.set_array(np.maximum(errs, self.norm.vmin))
        ax.add_collection(self.edges)
        d = 2.0 * self.radius
        self.discs = EllipseCollection(
            np.full(n, d),
            np.full(n, d),
            np.zeros(n),
            units="xy",
            offsets=self.xy[0],
            offset_transform=ax.transData,
            facecolors=cols,
            edgecolors="k",
            linewidths=0.6,
            zorder=4,
        )
        ax.add_collection(self.discs)
        self.arrows = None
        if self.headings is not None:
            u, v = self._heading_vectors(0)
            self.arrows = ax.quiver(
                self.xy[0, :, 0],
                self.xy[0, :, 1],
                u,
                v,
                angles="xy",
                scale_units="xy",
                scale=1.0,
                width=0.004,
                color="k",
                zorder=5,
            )
        self.labels = []
        if n <= MAX_LABELLED_ROBOTS:
            self.labels = [
                ax.text(0.0, 0.0, str(i), fontsize=8, ha="left", va="bottom", color="0.1", zorder=6)
                for i in range(n)
            ]
        self.counter = ax.text(
            0.02, 0.98, "", transform=ax.transAxes, va="top", ha="left", family="monospace", fontsize=9,
            bbox=dict(boxstyle="round", facecolor="white", alpha=0.8, lw=0.5), zorder=6,
        )  # fmt: skip
        self._limits()
        ax.set_aspect("equal", adjustable="box")
        ax.set_title(frame_title(traj), fontsize=10)
        if self.thinned:
            ax.set_title(
                f"{ax.get_title()}\n(no edges above {MAX_DRAWN_ROBOTS} robots; trails of "
                f"{len(self.trail_robots)} of {n} robots)"
            )
        if dim > 2:
            ax.set_xlabel(
                "x1 (projection of the 3-D run on x1-x2)" if dim == 3 else "x1 (projection on x1-x2)"
            )
            ax.set_ylabel("x2")
            ax.set_title(f"{ax.get_title()}: {dim}-D run projected on x1-x2")
        elif dim == 2:
            ax.set_xlabel("x1")
            ax.set_ylabel("x2")
        else:
            ax.set_xlabel("x1")
            ax.set_yticks([])
            ax.set_title(f"{ax.get_title()}: 1-D run on the x1 axis")
        self.colorbar = None
        if colorbar and len(self.ii):
            self.colorbar = ax.figure.colorbar(self.edges, ax=ax, shrink=0.85, pad=0.02)
            self.colorbar.set_label("edge error |‖Xi − Xj‖ − dij|")
            self.colorbar.ax.axhline(tol, color="k", lw=1.2)
            self.colorbar.ax.text(
                -0.2, tol, f"tol {tol:g}", transform=self.colorbar.ax.get_yaxis_transform(),
                ha="right", va="center", fontsize=7,
            )  # fmt: skip
        self.update(0)

    # -- geometry ---------------------------------------------------------------
    def edge_errors(self, r) -> np.ndarray:
        """``|‖X_i − X_j‖ − d_ij|`` of the controlled edges at record(s) ``r`` (full dimension)."""
        p = self.positions[r]
        dist = np.linalg.norm(p[..., self.ii, :] - p[..., self.jj, :], axis=-1)
        return np.abs(dist - self.desired)

    def _segments(self, r) -> np.ndarray:
        return np.stack([self.xy[r, self.ii], self.xy[r, self.jj]], axis=1)

    def label_position(self, r: int, i: int) -> tuple[float, float]:
        """Where robot ``i``'s number sits at record ``r``: beside its disc, up and to the right."""
        off = 0.75 * self.radius
        return float(self.xy[r, i, 0] + off), float(self.xy[r, i, 1] + off)

    def _heading_vectors(self, r):
        length = 1.6 * self.radius
        th = self.headings[r]
        return length * np.cos(th), length * np.sin(th)

    def _limits(self) -> None:
        lo = self.xy.reshape(-1, 2).min(axis=0) - self.radius
        hi = self.xy.reshape(-1, 2).max(axis=0) + self.radius
        ext = _world_extent(self.world)
        if ext is not None:
            lo, hi = np.minimum(lo, ext[0]), np.maximum(hi, ext[1])
        if self.positions.shape[-1] == 1:  # the x1 axis in a band of a third of its length
            lo[1], hi[1] = -(hi[0] - lo[0]) / 6.0, (hi[0] - lo[0]) / 6.0
        pad = 0.05 * max(float(np.max(hi - lo)), 1e-9)
        #: ``(x_lo, x_hi, y_lo, y_hi)``: the arena drawn, every recorded robot and obstacle in it
        self.extent = (lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad)
        self.reset_limits()

    def reset_limits(self, box_aspect: float | None = None) -> None:
        """Set the axes' limits to :attr:`extent`, widened about its centre to ``box_aspect``.

        ``box_aspect`` is the height / width of the axes' box; with it one range grows so
        that the arena, at equal scales, fills the whole box.
        """
        x0, x1, y0, y1 = self.extent
        if box_aspect is not None and box_aspect > 0:
            w, h = x1 - x0, y1 - y0
            if h < box_aspect * w:
                grow = (box_aspect * w - h) / 2.0
                y0, y1 = y0 - grow, y1 + grow
            else:
                grow = (h / box_aspect - w) / 2.0
                x0, x1 = x0 - grow, x1 + grow
        self.ax.set_xlim(x0, x1)
        self.ax.set_ylim(y0, y1)

    # -- animation --------------------------------------------------------------
    @property
    def artists(self) -> list:
        """The artists that :meth:`update` moves (the obstacles and the axes stay)."""
        out = [*self.trails, self.edges, self.discs, *self.labels, self.counter]
        return out + ([self.arrows] if self.arrows is not None else [])

    def update(self, r: int) -> list:
        """Move every artist to record ``r``; returns the artists that changed."""
        r = int(r)
        self.discs.set_offsets(self.xy[r])
        if len(self.ii):
            self.edges.set_segments(self._segments(r))
            self.edges.set_array(np.maximum(self.edge_errors(r), self.norm.vmin))
        if self.trails:
            start = 0 if self.trail is None else max(0, r - int(self.trail))
            for i, line in zip(self.trail_robots, self.trails, strict=True):
                line.set_data(self.xy[start : r + 1, i, 0], self.xy[start : r + 1, i, 1])
        for i, label in enumerate(self.labels):
            label.set_position(self.label_position(r, i))
        if self.arrows is not None:
            self.arrows.set_offsets(self.xy[r])
            self.arrows.set_UVC(*self._heading_vectors(r))
        step = int(self.steps[r])
        text = f"step {step:>{len(str(int(self.steps[-1])))}d} / {int(self.steps[-1])}"
        if 0 <= step < len(self._max_error) and np.isfinite(self._max_error[step]):
            text += f"\nmax error {self._max_error[step]:.3g}"
        self.counter.set_text(text)
        return self.artists
