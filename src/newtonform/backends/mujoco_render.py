"""Offscreen frames of a MuJoCo run: RGB images rendered by ``mujoco.Renderer``, headless.

MuJoCo renders with OpenGL; without a display it needs ``MUJOCO_GL=egl`` (the EGL of
Mesa or of a GPU driver) or ``MUJOCO_GL=osmesa`` (with ``PYOPENGL_PLATFORM=osmesa`` and
``libosmesa6``), and PyOpenGL (part of the ``mujoco`` extra). The variable is read when
``mujoco`` is first imported: :func:`newtonform.backends.mujoco.import_mujoco` sets it to
``egl`` when it is unset and an EGL library is found. :func:`offscreen_available` tells
whether rendering works here, and why not; :func:`render_frames` replays a
:class:`~newtonform.backends.mujoco.MujocoTrajectory` (its recorded centres and headings)
from a top-down camera. :func:`newtonform.animation.save_images` writes the frames as a
GIF or an MP4.

Frames: ``(height, width, 3)`` ``uint8`` arrays.
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import check_int
from ..exceptions import InputError, NewtonformError

__all__ = ["OffscreenUnavailableError", "offscreen_available", "render_frames"]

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


def _camera(mujoco, positions: np.ndarray, radius: float, fovy_deg: float, aspect: float):
    """A top-down free camera that keeps every recorded robot in view."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    lo, hi = (
        positions.reshape(-1, 2).min(axis=0) - 2 * radius,
        positions.reshape(-1, 2).max(axis=0) + 2 * radius,
    )
    centre = (lo + hi) / 2.0
    half = max(float(hi[0] - lo[0]) / aspect, float(hi[1] - lo[1])) / 2.0
    cam.lookat[:] = [centre[0], centre[1], 0.0]
    cam.distance = 1.05 * half / math.tan(math.radians(fovy_deg) / 2.0)
    cam.elevation = -90.0
    cam.azimuth = 90.0
    return cam


def render_frames(traj, *, width: int = 480, height: int = 480, max_frames: int | None = 200) -> list:
    """RGB frames of a MuJoCo run seen from above, one per selected control step.

    Parameters
    ----------
    traj : MujocoTrajectory
        A result of :func:`newtonform.backends.mujoco.run_mujoco`; its model is replayed
        at the recorded ``positions`` ``(n_records, n_robots, 2)`` and ``headings``.
    width, height : int
        Pixels, at most the model's offscreen buffer (1280).
    max_frames : int or None
        Evenly spaced records, first and last included
        (:func:`newtonform.animation.frame_indices`); None renders every record.

    Returns
    -------
    list of ndarray, each ``(height, width, 3)`` uint8

    Raises
    ------
    OffscreenUnavailableError
        When :func:`offscreen_available` says no (the message gives the reason).
    """
    from ..animation.frames import frame_indices

    scene = getattr(traj, "scene", None)
    if scene is None or getattr(traj, "headings", None) is None:
        raise InputError("render_frames needs a MujocoTrajectory from run_mujoco (with its scene)")
    w = check_int(width, "width", "render_frames", low=16, high=1280)
    h = check_int(height, "height", "render_frames", low=16, high=1280)
    ok, why = offscreen_available()
    if not ok:
        raise OffscreenUnavailableError(why)
    mujoco = scene.mujoco
    model = scene.model
    data = mujoco.MjData(model)
    pos = np.asarray(traj.positions, dtype=float)
    heads = np.asarray(traj.headings, dtype=float)
    cam = _camera(mujoco, pos, scene.robot_radius, float(model.vis.global_.fovy), w / h)
    frames = []
    renderer = mujoco.Renderer(model, h, w)
    try:
        q = data.qpos.reshape(scene.n_robots, 3)
        for r in frame_indices(pos.shape[0], max_frames):
            q[:, :2] = pos[r] - scene.start
            q[:, 2] = heads[r]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    return frames
