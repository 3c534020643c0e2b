"""``newtonform animate``: a run directory as a GIF, an MP4 or an offline HTML player."""

from __future__ import annotations

from pathlib import Path

from ..exceptions import InputError
from ..options import Option
from ._common import nonneg_int, option_type, positive_float
from ._progress import add_progress_argument, progress_enabled

__all__ = ["add_parser", "run", "MAX_DPI"]

#: Largest ``--dpi``: the frames are 6.4 x 5.6 inches, so 300 dpi is 1920 x 1680 pixels, and a
#: GIF or MP4 holds up to ``--max-frames`` of them.
MAX_DPI = 300

_max_frames = option_type(Option("max_frames", int, None, "", low=2))
_fps = option_type(Option("fps", int, None, "", low=1, high=1000))
_dpi = option_type(Option("dpi", int, None, "", low=10, high=MAX_DPI))


def add_parser(sub) -> None:
    from ..animation import DEFAULT_DPI, DEFAULT_FPS, DEFAULT_MAX_FRAMES

    p = sub.add_parser(
        "animate",
        help="animate a simulate run as .gif, .mp4 or .html",
        description="Draw a 'newtonform simulate' run (robots as numbered discs, edges coloured by "
        "their error, trails, obstacles, step counter) and write a GIF, an MP4 (needs the 'video' extra: "
        "pip install 'newtonform[video]') or a self-contained HTML player that works offline. The format "
        "follows the extension of --output.",
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="a 'newtonform simulate' output directory")
    p.add_argument(
        "--output",
        metavar="FILE",
        default=None,
        help="FILE.gif, FILE.mp4 or FILE.html (default: RUN_DIR/animation.gif)",
    )
    p.add_argument(
        "--max-frames",
        type=_max_frames,
        default=DEFAULT_MAX_FRAMES,
        metavar="N",
        help="thin longer runs to N evenly spaced steps, first and last included "
        f"(default: {DEFAULT_MAX_FRAMES})",
    )
    p.add_argument(
        "--fps", type=_fps, default=DEFAULT_FPS, help=f"frames per second (default: {DEFAULT_FPS})"
    )
    p.add_argument(
        "--dpi",
        type=_dpi,
        default=DEFAULT_DPI,
        help="pixels per inch of the frames, 6.4 inches wide and as tall as the arena needs (3.2 to 7.2 "
        f"inches; wide arenas up to 9.6 inches wide), 10 to {MAX_DPI} (default: {DEFAULT_DPI})",
    )
    p.add_argument(
        "--trail",
        type=nonneg_int,
        default=None,
        metavar="N",
        help="recorded steps of trail behind each robot, 0 for none (default: the whole path so far)",
    )
    p.add_argument(
        "--robot-radius",
        type=positive_float,
        default=None,
        metavar="R",
        help="radius of the robots' discs (default: the run's robot radius, else 4%% of the formation's "
        "largest desired distance)",
    )
    p.add_argument(
        "--world",
        metavar="FILE.yaml",
        default=None,
        help="obstacles to draw (world file; default: RUN_DIR/world.yaml when present, else the run's "
        "own --world file if it still exists)",
    )
    add_progress_argument(p)
    p.set_defaults(run=run)


def run(args) -> int:
    from ..animation import check_animation_path, load_run, load_world, save_animation

    output = Path(args.run_dir) / "animation.gif" if args.output is None else Path(args.output)
    check_animation_path(output)  # an unknown extension or a missing extra fails before any work
    traj = load_run(args.run_dir)
    if args.world is not None:
        from ..world import World

        world = World.from_file(args.world)
    else:
        world = getattr(traj, "world", None)
        if world is None:
            world = load_world(args.run_dir)
    dim = traj.positions.shape[-1]
    if world is not None and world.dim != dim:  # as simulate refuses the same pair
        raise InputError(f"the world is {world.dim}-D but the run in {args.run_dir!r} is {dim}-D")
    path = save_animation(
        traj,
        output,
        fps=args.fps,
        dpi=args.dpi,
        max_frames=args.max_frames,
        world=world,
        radius=args.robot_radius,
        trail=args.trail,
        progress=progress_enabled(args),
    )
    print(f"wrote {path}")
    return 0
