"""Animations of a run: GIF, MP4 and a self-contained HTML player.

``save_animation(traj, "run.gif")`` writes one; the format follows the extension
(:mod:`.save`). :class:`FormationFrames` holds the artists of one frame (robots as
discs, headings, edges coloured by their error, trails, obstacles, step counter) and
can be used on any axes; :func:`save_images` writes the RGB frames of another
renderer (MuJoCo's) as a GIF or an MP4; :func:`draw_obstacles` is the hook that draws a world's
obstacles; :func:`load_run` reads a ``newtonform simulate`` output directory.
matplotlib is imported only when something is drawn.
"""

from .frames import (
    DEFAULT_MAX_FRAMES,
    DEFAULT_RADIUS_FRACTION,
    MAX_LABELLED_ROBOTS,
    FormationFrames,
    draw_obstacles,
    edge_arrays,
    frame_indices,
    frame_title,
    robot_radius,
)
from .images import save_images
from .rundir import RUN_TRAJECTORY, RUN_WORLD, load_run, load_world
from .save import (
    DEFAULT_DPI,
    DEFAULT_FPS,
    FORMATS,
    MissingDependencyError,
    animation_figure,
    check_animation_path,
    fit_frame,
    freeze_static,
    offline_html,
    save_animation,
)

__all__ = [
    "save_animation",
    "save_images",
    "FormationFrames",
    "frame_indices",
    "robot_radius",
    "draw_obstacles",
    "edge_arrays",
    "load_run",
    "load_world",
    "animation_figure",
    "fit_frame",
    "frame_title",
    "MAX_LABELLED_ROBOTS",
    "check_animation_path",
    "freeze_static",
    "offline_html",
    "MissingDependencyError",
    "FORMATS",
    "DEFAULT_FPS",
    "DEFAULT_DPI",
    "DEFAULT_MAX_FRAMES",
    "DEFAULT_RADIUS_FRACTION",
    "RUN_TRAJECTORY",
    "RUN_WORLD",
]
