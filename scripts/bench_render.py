"""Measures video rendering speed (frames per second, encoding included) of a synthetic run.

Usage:
    python scripts/bench_render.py                       # 640 x 480, 2 s of video at 30 fps
    python scripts/bench_render.py --quality scene --width 1280 --height 720
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported (see delta_arc/render.py)

import argparse  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from delta_arc.outputs import (
    recording,
    render,  # noqa: E402
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated duration [s]")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--camera", default="overview")
    parser.add_argument("--quality", choices=render.QUALITIES, default="fast")
    parser.add_argument("--no-paths", action="store_true")
    args = parser.parse_args()

    log = recording.synthetic_log(args.seconds, 2000.0)
    settings = render.VideoSettings(
        fps=args.fps,
        width=args.width,
        height=args.height,
        camera=args.camera,
        quality=args.quality,
        show_paths=not args.no_paths,
    )
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "video.mp4"
        start = time.perf_counter()
        render.render_video(log, path, settings)
        elapsed = time.perf_counter() - start
        info = render.probe_video(path)
        size = path.stat().st_size
    print(
        f"{info.frames} frames {info.width}x{info.height} ({settings.quality}, camera "
        f"{settings.camera}, MUJOCO_GL={os.environ.get('MUJOCO_GL')}) in {elapsed:.2f} s: "
        f"{info.frames / elapsed:.1f} frames/s (set-up and encoding included; target >= 15)"
    )
    print(f"video {info.duration_s:.2f} s, {info.codec} {info.pix_fmt}, {size / 1e3:.0f} kB")


if __name__ == "__main__":
    main()
