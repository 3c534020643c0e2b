"""Offscreen frames of a MuJoCo run: RGB images rendered by ``mujoco.Renderer``, headless.

MuJoCo renders with OpenGL; without a display it needs ``MUJOCO_GL=egl`` (the EGL of
Mesa or of a GPU driver) or ``MUJOCO_GL=osmesa`` (with ``PYOPENGL_PLATFORM=osmesa`` and
``libosmesa6``), and PyOpenGL (part of the ``mujoco`` extra). The variable is read when
``mujoco`` is first imported: :func:`newtonform.backends.mujoco.import_mujoco` sets it to
``egl`` when it is unset and an EGL library is found. :func:`offscreen_available` tells
whether rendering works here, and why not; :func:`render_frames` replays a
:class:`~newtonform.backends.mujoco.MujocoTrajectory` (its recorded centres and headings)
from a top-down camera that shows every recorded robot and every obstacle, over a floor
that covers the whole view, with a step counter in each frame.
:func:`newtonform.animation.save_images` writes the frames as a GIF or an MP4.

Frames: ``(height, width, 3)`` ``uint8`` arrays.
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import check_int
from ..exceptions import InputError, NewtonformError

__all__ = ["OffscreenUnavailableError", "offscreen_available", "render_frames", "draw_counter"]

_PROBE: tuple[bool, str] | None = None


class OffscreenUnavailableError(NewtonformError, RuntimeError):
    """No OpenGL context could be made for offscreen rendering (no EGL or OSMesa here)."""


def offscreen_available() -> tuple[bool, str]:
    """Whether ``mujoco.Renderer`` can draw here: ``(True, backend)`` or ``(False, reason)``.

    Makes a 16 x 16 renderer on a one-geom model, draws one frame and closes it; the
    answer is cached for the process. Never raises (without the ``mujoco`` extra the
    reason says so).
    """
    global _PROBE
    if _PROBE is not None:
        return _PROBE
    import os

    try:
        from .mujoco_model import import_mujoco

        mujoco = import_mujoco()
        model = mujoco.MjModel.from_xml_string(
            '<mujoco><worldbody><geom type="sphere" size="1"/></worldbody></mujoco>'
        )
        renderer = mujoco.Renderer(model, 16, 16)
        try:
            data = mujoco.MjData(model)
            mujoco.mj_forward(model, data)
            renderer.update_scene(data)
            renderer.render()
        finally:
            renderer.close()
        _PROBE = (True, os.environ.get("MUJOCO_GL") or "default")
    except Exception as exc:  # any failure of the GL stack means: not here
        gl = os.environ.get("MUJOCO_GL") or "unset"
        _PROBE = (False, f"offscreen rendering failed with MUJOCO_GL={gl}: {type(exc).__name__}: {exc}")
    return _PROBE


def _view(positions: np.ndarray, radius: float, world) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)``, shape ``(2,)`` each: the rectangle every recorded robot and every obstacle is in."""
    from .mujoco_model import obstacle_corners

    pts = np.concatenate([positions.reshape(-1, 2), obstacle_corners(world)])
    return pts.min(axis=0) - 2 * radius, pts.max(axis=0) + 2 * radius


def _camera(mujoco, lo, hi, fovy_deg: float, aspect: float):
    """A top-down free camera that shows the rectangle ``lo``-``hi`` in a frame of ``aspect`` (w / h)."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    centre = (lo + hi) / 2.0
    half = max(float(hi[0] - lo[0]) / aspect, float(hi[1] - lo[1])) / 2.0
    cam.lookat[:] = [centre[0], centre[1], 0.0]
    cam.distance = 1.05 * half / math.tan(math.radians(fovy_deg) / 2.0)
    cam.elevation = -90.0
    cam.azimuth = 90.0
    return cam, (half * aspect, half)


def _floor_over(model, mujoco, centre, half) -> None:
    """Widen the floor geom of ``model`` (a copy) to the rectangle ``centre +- half``, if it is smaller."""
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    if g < 0:
        return
    lo = np.minimum(model.geom_pos[g, :2] - model.geom_size[g, :2], centre - half)
    hi = np.maximum(model.geom_pos[g, :2] + model.geom_size[g, :2], centre + half)
    model.geom_pos[g, :2] = (lo + hi) / 2.0
    model.geom_size[g, :2] = (hi - lo) / 2.0


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: the fixed bitmap font
        return ImageFont.load_default()


def draw_counter(frame: np.ndarray, text: str) -> np.ndarray:
    """``frame`` ``(height, width, 3)`` uint8 with ``text`` in a white box at its top left (a new array)."""
    from PIL import Image, ImageDraw

    im = Image.fromarray(np.ascontiguousarray(frame, dtype=np.uint8))
    draw = ImageDraw.Draw(im)
    size = max(9, round(im.width / 40))
    font = _font(size)
    pad = max(2, size // 3)
    x0, y0, x1, y1 = draw.textbbox((2 * pad, 2 * pad), text, font=font)
    draw.rectangle((x0 - pad, y0 - pad, x1 + pad, y1 + pad), fill=(255, 255, 255), outline=(90, 90, 90))
    draw.text((2 * pad, 2 * pad), text, fill=(0, 0, 0), font=font)
    return np.asarray(im).copy()


def render_frames(
    traj,
    *,
    width: int = 480,
    height: int | None = None,
    max_frames: int | None = 200,
    counter: bool = True,
) -> list:
    """RGB frames of a MuJoCo run seen from above, one per selected control step.

    The view holds every recorded robot and every obstacle; the floor is widened to the
    whole view (in a copy of the model), so nothing is drawn over the empty background.

    Parameters
    ----------
    traj : MujocoTrajectory
        A result of :func:`newtonform.backends.mujoco.run_mujoco`; its model is replayed
        at the recorded ``positions`` ``(n_records, n_robots, 2)`` and ``headings``.
    width, height : int
        Pixels, at most the model's offscreen buffer (1280). Without ``height``, the
        view's aspect ratio sets it (an even number, at least 16).
    max_frames : int or None
        Evenly spaced records, first and last included
        (:func:`newtonform.animation.frame_indices`); None renders every record.
    counter : bool
        Write ``step k / n_steps`` at the top left of each frame (:func:`draw_counter`).

    Returns
    -------
    list of ndarray, each ``(height, width, 3)`` uint8

    Raises
    ------
    OffscreenUnavailableError
        When :func:`offscreen_available` says no (the message gives the reason).
    """
    import copy

    from ..animation.frames import frame_indices

    scene = getattr(traj, "scene", None)
    if scene is None or getattr(traj, "headings", None) is None:
        raise InputError("render_frames needs a MujocoTrajectory from run_mujoco (with its scene)")
    w = check_int(width, "width", "render_frames", low=16, high=1280)
    pos = np.asarray(traj.positions, dtype=float)
    lo, hi = _view(pos, scene.robot_radius, getattr(scene, "world", None))
    if height is None:
        ratio = float(hi[1] - lo[1]) / max(float(hi[0] - lo[0]), 1e-12)
        h = int(min(1280, max(16, 2 * round(w * ratio / 2))))
    else:
        h = check_int(height, "height", "render_frames", low=16, high=1280)
    ok, why = offscreen_available()
    if not ok:
        raise OffscreenUnavailableError(why)
    mujoco = scene.mujoco
    model = copy.copy(scene.model)  # the run's own model keeps its floor
    data = mujoco.MjData(model)
    heads = np.asarray(traj.headings, dtype=float)
    cam, half = _camera(mujoco, lo, hi, float(model.vis.global_.fovy), w / h)
    _floor_over(model, mujoco, (lo + hi) / 2.0, 1.1 * np.asarray(half))
    steps = np.asarray(getattr(traj, "steps", np.arange(pos.shape[0])))
    last = int(steps[-1])
    frames = []
    renderer = mujoco.Renderer(model, h, w)
    try:
        q = data.qpos.reshape(scene.n_robots, 3)
        for r in frame_indices(pos.shape[0], max_frames):
            q[:, :2] = pos[r] - scene.start
            q[:, 2] = heads[r]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            image = renderer.render().copy()
            if counter:
                image = draw_counter(image, f"step {int(steps[r]):>{len(str(last))}d} / {last}")
            frames.append(image)
    finally:
        renderer.close()
    return frames
