"""File size and time per frame of each animation format for one paper run.

The run is the paper's fixed-step triangle (seed 0, 1400 steps, lambda = 0.01, error
weighting), written with :func:`newtonform.animation.save_animation` at the defaults of
``newtonform animate`` (6.4 x 5.6 inches at 100 dpi = 640 x 560 pixels, 20 fps), thinned to
``--frames`` frames. The time per frame is the whole write (drawing, encoding, file)
divided by the number of frames, the best of ``--repeat`` writes. MP4 is skipped without
the ``video`` extra.

Usage::

    python benchmarks/bench_animation.py                # 200 frames, best of 2
    python benchmarks/bench_animation.py --frames 50 --repeat 1 --dpi 72
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import newtonform as nf
from newtonform.animation import save_animation


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--dpi", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()

    f = nf.get_formation("paper-triangle")
    traj = nf.simulate(
        f, nf.random_initial_positions(f, rng=0), n_steps=1400, step_size=0.01, weighting="error"
    )
    print(f"paper-triangle, fixed step, seed 0: {traj.message}")
    print(f"{args.frames} frames at {args.dpi} dpi\n")
    print("| format | file size | time per frame | total |")
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for ext in ("gif", "mp4", "html"):
            if ext == "mp4":
                try:
                    import imageio_ffmpeg  # noqa: F401
                except ImportError:
                    print("| mp4 | (needs the 'video' extra) | | |")
                    continue
            best = float("inf")
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                path = save_animation(traj, Path(tmp) / f"run.{ext}", max_frames=args.frames, dpi=args.dpi)
                best = min(best, time.perf_counter() - t0)
            size = path.stat().st_size
            print(f"| {ext} | {size / 1e6:.2f} MB | {1e3 * best / args.frames:.0f} ms | {best:.1f} s |")


if __name__ == "__main__":
    main()
