"""Writing a run as an animation: GIF, MP4 or a self-contained HTML player.

The format follows the file's extension (:data:`FORMATS`):

``.gif``
    Pillow, through :class:`matplotlib.animation.PillowWriter`; always available.
``.mp4``
    H.264 (``yuv420p``) through :class:`matplotlib.animation.FFMpegWriter`, with the
    ffmpeg binary of the ``imageio-ffmpeg`` package (``pip install 'newtonform[video]'``),
    so no system ffmpeg is needed.
``.html``
    matplotlib's JavaScript player (:class:`matplotlib.animation.HTMLWriter`, the writer
    behind ``to_jshtml``) with every frame embedded as a base64 PNG: one file that plays
    offline, with a slider and first / previous / play / next / last buttons. matplotlib's
    template loads its button icons from a CDN stylesheet; that link is removed and the
    icons are replaced by plain characters, so the page makes no network request.

Runs with more records than ``max_frames`` are thinned (:func:`~.frames.frame_indices`),
always keeping the first and the last step.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from .._atomic import atomic_path, writing
from ..exceptions import InputError, NewtonformError
from .frames import DEFAULT_MAX_FRAMES, FormationFrames, frame_indices

__all__ = [
    "save_animation",
    "animation_figure",
    "fit_frame",
    "freeze_static",
    "check_animation_path",
    "offline_html",
    "MissingDependencyError",
    "FORMATS",
    "DEFAULT_FPS",
    "DEFAULT_DPI",
]

#: Extension to format name.
FORMATS = {".gif": "gif", ".mp4": "mp4", ".html": "html", ".htm": "html"}
DEFAULT_FPS = 20
DEFAULT_DPI = 100
#: Frame sizes in inches (:func:`fit_frame`): the width of a square arena's frame, and the bounds.
FRAME_WIDTH = 6.4
FRAME_WIDTH_RANGE = (4.8, 9.6)
FRAME_HEIGHT_RANGE = (3.2, 7.2)
#: Largest embedded HTML player, in MB (matplotlib's own default, 20 MB, drops frames silently).
HTML_EMBED_LIMIT_MB = 1024

_ICONS = {
    "fa-minus": "&minus;",
    "fa-fast-backward": "|&#9664;&#9664;",
    "fa-step-backward": "|&#9664;",
    "fa-play fa-flip-horizontal": "&#9664;",
    "fa-pause": "||",
    "fa-play": "&#9654;",
    "fa-step-forward": "&#9654;|",
    "fa-fast-forward": "&#9654;&#9654;|",
    "fa-plus": "+",
}


class MissingDependencyError(NewtonformError, ImportError):
    """An optional dependency (an extra of newtonform) is not installed."""


def check_animation_path(path) -> tuple[Path, str]:
    """The output path and its format, or an :class:`InputError` for an unknown extension.

    Also checks that the ``video`` extra is installed for ``.mp4``, so that a run can
    refuse a bad ``--animation`` before it simulates.
    """
    path = Path(path)
    kind = FORMATS.get(path.suffix.lower())
    if kind is None:
        raise InputError(
            f"cannot write an animation to {str(path)!r}: the file name must end in .gif, .mp4 or .html "
            f"(got {path.suffix or 'no extension'!r})"
        )
    if kind == "mp4":
        _ffmpeg_exe()
    _check_writable_parent(path)
    return path, kind


def _check_writable_parent(path: Path) -> None:
    """Refuse ``path`` unless its nearest existing ancestor is a writable directory.

    Missing parent directories are created when the animation is written (as for an
    output directory); a parent that is a file is refused here, before any drawing.
    """
    import os

    if path.is_dir():
        raise InputError(f"cannot write an animation to {str(path)!r}: it is a directory")
    probe = path.parent
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(f"cannot write an animation to {str(path)!r}: {str(probe)!r} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(f"cannot write an animation to {str(path)!r}: permission denied on {str(probe)!r}")


def _ffmpeg_exe() -> str:
    try:
        import imageio_ffmpeg
    except ImportError:
        raise MissingDependencyError(
            "writing .mp4 needs the 'video' extra (imageio-ffmpeg): pip install 'newtonform[video]'; "
            "or write .gif or .html"
        ) from None
    return imageio_ffmpeg.get_ffmpeg_exe()


def freeze_static(fig, dynamic, *, dpi: int, settle: bool = True) -> None:
    """Prepare ``fig`` for fast frames: draw everything but ``dynamic`` once, as a background image.

    Sets the figure to ``dpi`` and to an even number of pixels each way (what H.264 needs,
    so FFMpegWriter does not resize it), fixes the layout of this draw (no layout engine,
    no jitter between frames; with ``settle``, after one layout pass without pixels, since a
    figure's first pass places the axis labels before it has measured the tick labels), then
    renders the axes, ticks, labels, colour bar and obstacles into an image placed behind
    the figure and hides them: each frame then
    draws only the artists in ``dynamic`` over that image. The frames are the full redraws
    pixel for pixel (a test checks it) and take about 40 % of their time (the axes' ticks
    and text dominate a redraw).
    """
    import matplotlib as mpl
    import numpy as np

    w, h = fig.get_size_inches()
    fig.set_dpi(dpi)
    if settle:  # the first layout misplaces the labels of ticks it had not measured
        fig.draw_without_rendering()
    fig.set_size_inches(2 * round(w * dpi / 2) / dpi, 2 * round(h * dpi / 2) / dpi)
    dynamic = list(dynamic)
    for a in dynamic:
        a.set_visible(False)
    fig.canvas.draw()
    with mpl.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
        fig.set_layout_engine(None)  # axes keep the positions of this draw
    background = np.asarray(fig.canvas.buffer_rgba()).copy()
    for a in dynamic:
        a.set_visible(True)
    hosts = {a.axes for a in dynamic}
    for child in fig.get_children():
        if child in hosts:
            for c in child.get_children():
                if not any(c is a for a in dynamic):
                    c.set_visible(False)
        else:
            child.set_visible(False)
    fig.figimage(background, zorder=-10, origin="upper")


def fit_frame(fig, frames, *, width: float = FRAME_WIDTH) -> tuple[float, float]:
    """Size ``fig`` so that the arena of ``frames`` (a :class:`FormationFrames`) fills its axes.

    Starting ``width`` inches wide, the height is what the arena's aspect ratio needs
    once the title, labels and colour bar have their room, within
    :data:`FRAME_HEIGHT_RANGE`; a wide arena that would need less widens the frame, a
    tall one that would need more narrows it (within :data:`FRAME_WIDTH_RANGE`). What
    the bounds leave over is filled by widening the limits along one axis (the arena
    stays centred, :meth:`FormationFrames.reset_limits`). Returns the size
    ``(width, height)`` in inches.
    """
    x0, x1, y0, y1 = frames.extent
    aspect = (y1 - y0) / max(x1 - x0, 1e-12)
    w, h = float(width), float(fig.get_size_inches()[1])
    fig.set_size_inches(w, h)
    frames.reset_limits()
    deco_w, deco_h = _decorations(fig, frames.ax)  # a first layout: the axis labels a little off
    h = (w - deco_w) * aspect + deco_h
    if h < FRAME_HEIGHT_RANGE[0]:
        h = FRAME_HEIGHT_RANGE[0]
        w = min((h - deco_h) / aspect + deco_w, FRAME_WIDTH_RANGE[1])
    elif h > FRAME_HEIGHT_RANGE[1]:
        h = FRAME_HEIGHT_RANGE[1]
        w = max((h - deco_h) / aspect + deco_w, FRAME_WIDTH_RANGE[0])
    fig.set_size_inches(w, h)
    deco_w, deco_h = _decorations(fig, frames.ax)  # settled, at this size (the colour bar's follows it)
    frames.reset_limits(box_aspect=(h - deco_h) / max(w - deco_w, 1e-9))
    return w, h


def _decorations(fig, ax) -> tuple[float, float]:
    """Inches across and up the figure taken by all but the axes' box (titles, labels, colour bar, pads).

    Across: everything the figure draws (the colour bar sits right of the axes); up: the
    axes' own title, labels and ticks (the colour bar spans the axes' slot, not its box).
    """
    fig.draw_without_rendering()
    renderer = fig.canvas.get_renderer()
    tight = fig.get_tightbbox(renderer)  # inches
    own = ax.get_tightbbox(renderer)  # pixels
    w, h = fig.get_size_inches()
    box = ax.get_position()
    engine = fig.get_layout_engine()
    pads = engine.get() if engine is not None and hasattr(engine, "get") else {}
    pad_w, pad_h = 2.0 * pads.get("w_pad", 0.0), 2.0 * pads.get("h_pad", 0.0)
    deco_w = (box.x0 * w - tight.x0) + (tight.x1 - box.x1 * w) + pad_w
    deco_h = (box.y0 * h - own.y0 / fig.dpi) + (own.y1 / fig.dpi - box.y1 * h) + pad_h
    return float(deco_w), float(deco_h)


def animation_figure(*, figsize=(6.4, 5.6)):
    """A new figure with an Agg canvas and one axes, outside pyplot. Returns ``(fig, ax)``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def save_animation(
    traj,
    path,
    *,
    fps: int = DEFAULT_FPS,
    dpi: int = DEFAULT_DPI,
    max_frames: int | None = DEFAULT_MAX_FRAMES,
    world=None,
    radius: float | None = None,
    trail: int | None = None,
    progress: bool = False,
) -> Path:
    """Write the run ``traj`` as an animation to ``path`` (``.gif``, ``.mp4`` or ``.html``).

    Parameters
    ----------
    traj : Trajectory
        ``positions`` of shape ``(n_records, n_robots, dim)``; see
        :class:`~newtonform.animation.FormationFrames` for what is drawn.
    path : path-like
        Its extension chooses the format (:data:`FORMATS`); missing folders are created.
    fps : int
        Frames per second.
    dpi : int
        Pixels per inch of the frames: 6.4 inches wide and as tall as the arena needs
        (:func:`fit_frame`: 3.2 to 7.2 inches; wide arenas up to 9.6 inches wide).
    max_frames : int or None
        Frame budget; longer runs are thinned to evenly spaced records, first and last
        included. None draws every record.
    world, radius, trail
        Passed to :class:`~newtonform.animation.FormationFrames`.
    progress : bool
        Show a progress bar on stderr when the write lasts more than a second.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    InputError
        For an unknown extension or bad options.
    MissingDependencyError
        For ``.mp4`` without the ``video`` extra.
    """
    import matplotlib as mpl
    from matplotlib import animation
    from tqdm.auto import tqdm

    path, kind = check_animation_path(path)
    fps = _positive_int(fps, "fps")
    dpi = _positive_int(dpi, "dpi")
    frames = frame_indices(int(traj.positions.shape[0]), max_frames)
    fig, ax = animation_figure()
    drawer = FormationFrames(traj, ax, world=world, radius=radius, trail=trail)
    fit_frame(fig, drawer)  # has laid the figure out: no need to settle it again
    freeze_static(fig, drawer.artists, dpi=dpi, settle=False)
    anim = animation.FuncAnimation(
        fig, drawer.update, frames=frames, interval=1000.0 / fps, repeat=False, cache_frame_data=False
    )
    rc = {}
    if kind == "gif":
        writer = animation.PillowWriter(fps=fps)
    elif kind == "mp4":
        rc["animation.ffmpeg_path"] = _ffmpeg_exe()
        writer = animation.FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])
    else:
        writer = _compact_html_writer()(
            fps=fps, embed_frames=True, default_mode="once", embed_limit=HTML_EMBED_LIMIT_MB
        )
    with writing(path):
        path.parent.mkdir(parents=True, exist_ok=True)
    bar = tqdm(
        total=len(frames),
        desc=f"writing {path.name}",
        unit="frame",
        delay=1.0,
        disable=not progress,
        file=sys.stderr,
        leave=False,
    )
    with atomic_path(path) as partial:  # the file appears once complete; an earlier one is kept until then
        with mpl.rc_context(rc), bar:
            anim.save(str(partial), writer=writer, dpi=dpi, progress_callback=lambda i, n: bar.update(1))
        if kind == "html":
            title = f"{getattr(traj.formation, 'name', 'run')}: {len(frames)} frames"
            partial.write_text(
                offline_html(partial.read_text(encoding="utf-8"), title=title), encoding="utf-8"
            )
    return path


def _compact_html_writer():
    """matplotlib's HTMLWriter embedding 256-colour PNG frames (about a third of the size of RGBA ones).

    Falls back to the stock frames if matplotlib's writer no longer keeps them in
    ``_saved_frames``.
    """
    import base64
    from io import BytesIO

    from matplotlib import animation
    from PIL import Image

    class CompactHTMLWriter(animation.HTMLWriter):
        def grab_frame(self, **savefig_kwargs):
            if not (self.embed_frames and hasattr(self, "_saved_frames") and hasattr(self, "_bytes_limit")):
                return super().grab_frame(**savefig_kwargs)
            if self._hit_limit:
                return None
            buf = BytesIO()
            self.fig.savefig(buf, format="rgba", dpi=self.dpi, **savefig_kwargs)
            im = Image.frombuffer("RGBA", self.frame_size, buf.getbuffer(), "raw", "RGBA", 0, 1)
            im = im.convert("RGB").quantize(256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
            png = BytesIO()
            im.save(png, format="png")
            data = base64.encodebytes(png.getvalue()).decode("ascii")
            self._total_bytes += len(data)
            if self._total_bytes >= self._bytes_limit:
                raise InputError(
                    f"the HTML player would exceed {self._bytes_limit / 2**20:.0f} MB; "
                    "lower --max-frames or --dpi"
                )
            self._saved_frames.append(data)
            return None

    return CompactHTMLWriter


def offline_html(player: str, *, title: str = "newtonform animation") -> str:
    """A full HTML page around matplotlib's player that needs no network.

    Removes the player's CDN stylesheet link (font-awesome icons) and writes the button
    icons as plain characters; adds a doctype, a UTF-8 charset and an empty favicon.
    """
    player = re.sub(r"<link\b[^>]*font-awesome[^>]*>\s*", "", player, flags=re.IGNORECASE | re.DOTALL)

    def icon(m: re.Match) -> str:
        cls = m.group(1).replace("fa ", "", 1).strip()
        return _ICONS.get(cls, "&middot;")

    player = re.sub(r'<i class="(fa [^"]*)"></i>', icon, player)
    external = re.findall(r"""(?:src|href)\s*=\s*["']?(?:https?:)?//[^"' >]+""", player, flags=re.IGNORECASE)
    if external:  # a matplotlib template this code does not know
        raise NewtonformError(f"the HTML player still loads {external[0]!r}; please report this")
    esc = title.replace("&", "&amp;").replace("<", "&lt;")
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f'<link rel="icon" href="data:,">\n<title>{esc}</title>\n'
        "<style>body { font-family: sans-serif; margin: 1em; }\n"
        ".anim-buttons button { width: 44px; }</style>\n"
        f"</head>\n<body>\n{player}\n</body>\n</html>\n"
    )


def _positive_int(v, name: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise InputError(f"The {name!r} parameter of save_animation must be an int >= 1. Got {v!r} instead.")
    return v
