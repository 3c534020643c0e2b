"""Animation of single-robot Newton navigation (eq. 9-10): the path grows one iterate per frame."""

from __future__ import annotations

from ..exceptions import InputError

__all__ = ["save_navigation_animation"]


def save_navigation_animation(result, path, *, fps: int = 2, dpi: int = 100, hold: int = 3):
    """Write the Newton path of a :class:`~newtonform.navigation.NavigationResult` as a GIF or HTML.

    The background is :func:`newtonform.plotting.navigation.plot_navigation` (the zero
    curves of the target function and the targets); frame ``k`` shows the path up to the
    iterate ``X(k)``. The last frame is repeated ``hold`` times so the end can be seen.
    MP4 works as in :func:`~newtonform.animation.save_animation`.
    """
    import matplotlib as mpl
    from matplotlib import animation

    from ..plotting.navigation import plot_navigation
    from .save import _compact_html_writer, _ffmpeg_exe, animation_figure, check_animation_path, freeze_static

    path, kind = check_animation_path(path)
    if result.target_function.n != 2:
        raise InputError(
            f"navigation animations are 2-D; this target function is {result.target_function.n}-D"
        )
    fig, ax = animation_figure(figsize=(6.0, 5.0))
    plot_navigation(result, ax=ax)
    line = next(ln for ln in ax.get_lines() if ln.get_label() == "Newton path")
    head = ax.scatter(*result.path[0], s=90, facecolors="none", edgecolors="tab:red", lw=1.5, zorder=7)
    counter = ax.text(
        0.02, 0.02, "", transform=ax.transAxes, family="monospace", fontsize=9,
        bbox=dict(boxstyle="round", facecolor="white", alpha=0.8, lw=0.5),
    )  # fmt: skip
    pts = result.path

    def update(k):
        line.set_data(pts[: k + 1, 0], pts[: k + 1, 1])
        head.set_offsets(pts[k : k + 1])
        counter.set_text(f"step {k} / {len(pts) - 1}  ||F(X)|| = {result.residual[k]:.3g}")
        return [line, head, counter]

    freeze_static(fig, [line, head, counter], dpi=dpi)
    frames = list(range(len(pts))) + [len(pts) - 1] * int(hold)
    anim = animation.FuncAnimation(fig, update, frames=frames, interval=1000.0 / fps, repeat=False)
    rc = {}
    if kind == "gif":
        writer = animation.PillowWriter(fps=fps)
    elif kind == "mp4":
        rc["animation.ffmpeg_path"] = _ffmpeg_exe()
        writer = animation.FFMpegWriter(fps=fps, codec="h264")
    else:
        writer = _compact_html_writer()(fps=fps, embed_frames=True, default_mode="once")
    from .._atomic import atomic_path

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as partial:  # whole or not at all
        with mpl.rc_context(rc):
            anim.save(str(partial), writer=writer, dpi=dpi)
        if kind == "html":
            from .save import offline_html

            partial.write_text(
                offline_html(partial.read_text(encoding="utf-8"), title="Newton navigation"),
                encoding="utf-8",
            )
    return path
