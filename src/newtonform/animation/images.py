"""Writing a sequence of RGB images (frames of another renderer) as a GIF or an MP4.

``.gif`` through Pillow; ``.mp4`` as H.264 (``yuv420p``) through the ffmpeg binary of
``imageio-ffmpeg`` (the ``video`` extra). Frames: ``(height, width, 3)`` ``uint8``
arrays, all of one size; an MP4 needs an even width and height.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..exceptions import InputError
from .save import DEFAULT_FPS, _ffmpeg_exe

__all__ = ["save_images"]


def save_images(frames, path, *, fps: int = DEFAULT_FPS) -> Path:
    """Write ``frames`` (a sequence of ``(height, width, 3)`` uint8 arrays) to ``path``.

    The extension chooses the format: ``.gif`` or ``.mp4``. Missing folders are created;
    the file appears only once complete.

    Raises
    ------
    InputError
        No frames, frames of different or odd (MP4) sizes, or another extension.
    MissingDependencyError
        ``.mp4`` without the ``video`` extra.
    """
    path = Path(path)
    kind = path.suffix.lower()
    if kind not in (".gif", ".mp4"):
        raise InputError(f"save_images writes .gif or .mp4; got {str(path)!r}")
    if isinstance(fps, bool) or not isinstance(fps, int) or fps < 1:
        raise InputError(f"The 'fps' parameter of save_images must be an int >= 1. Got {fps!r} instead.")
    frames = [np.asarray(f) for f in frames]
    if not frames:
        raise InputError("save_images needs at least one frame")
    shape = frames[0].shape
    if len(shape) != 3 or shape[2] != 3:
        raise InputError(f"frames must be (height, width, 3) RGB arrays; the first has shape {shape}")
    bad = next((k for k, f in enumerate(frames) if f.shape != shape), None)
    if bad is not None:
        raise InputError(f"frame {bad} has shape {frames[bad].shape}, frame 0 has {shape}")
    frames = [np.ascontiguousarray(f, dtype=np.uint8) for f in frames]
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        if kind == ".gif":
            from PIL import Image

            images = [Image.fromarray(f) for f in frames]
            images[0].save(
                partial,
                format="GIF",
                save_all=True,
                append_images=images[1:],
                duration=round(1000 / fps),
                loop=0,
            )
        else:
            if shape[0] % 2 or shape[1] % 2:
                raise InputError(
                    f"an MP4 needs an even width and height; the frames are {shape[1]} x {shape[0]}"
                )
            _ffmpeg_exe()  # the video extra, or a MissingDependencyError
            import imageio_ffmpeg

            writer = imageio_ffmpeg.write_frames(
                str(partial), (shape[1], shape[0]), fps=fps, codec="libx264", macro_block_size=2
            )
            writer.send(None)
            for f in frames:
                writer.send(f)
            writer.close()
        os.replace(partial, path)
    finally:
        if partial.exists():
            partial.unlink()
    return path
