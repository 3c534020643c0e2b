"""save_images: RGB frames of another renderer written as a GIF or an MP4."""

import numpy as np
import pytest

from newtonform.animation import save_images
from newtonform.exceptions import InputError


def _frames(n=4, h=24, w=32):
    out = []
    for k in range(n):
        f = np.zeros((h, w, 3), dtype=np.uint8)
        f[:, 4 * k : 4 * k + 4] = (255, 0, 0)  # a red bar moving right
        out.append(f)
    return out


def test_a_gif_holds_every_frame_in_order(tmp_path):
    from PIL import Image

    frames = _frames()
    path = save_images(frames, tmp_path / "sub" / "a.gif", fps=10)
    with Image.open(path) as im:
        assert im.n_frames == 4 and im.size == (32, 24)
        for k in range(4):
            im.seek(k)
            rgb = np.asarray(im.convert("RGB"))
            assert np.array_equal(rgb, frames[k])
            assert im.info["duration"] == 100


def test_an_mp4_is_written(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    path = save_images(_frames(), tmp_path / "a.mp4", fps=10)
    assert path.read_bytes()[4:8] == b"ftyp"


@pytest.mark.parametrize(
    ("frames", "name", "match"),
    [
        ([], "a.gif", "at least one"),
        (_frames()[:1] + _frames(h=10)[:1], "a.gif", "frame 1"),
        (_frames(h=25), "a.mp4", "even"),
        (_frames(), "a.png", ".gif or .mp4"),
        ([np.zeros((4, 4))], "a.gif", "RGB"),
    ],
)
def test_bad_frames_or_names_are_refused(tmp_path, frames, name, match):
    if name.endswith(".mp4"):
        pytest.importorskip("imageio_ffmpeg")
    with pytest.raises(InputError, match=match):
        save_images(frames, tmp_path / name)
    assert not list(tmp_path.iterdir())
