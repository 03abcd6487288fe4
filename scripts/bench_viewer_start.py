"""What a user of ``delta-arc simulate --viewer`` sees, and when: read off the screen itself.

Starts its own Xvfb whose screen is a file (``-fbdir``), runs the command on it and reads the
screen every ``--poll`` seconds. Prints, in seconds from the command's start (the process is
started; imports included):

- ``window``: the first time the screen is not blank (MuJoCo's window is up, LOADING or not);
- ``robot``: the first time the robot is on the screen (its orange upper arms, > 2000 pixels);
- ``end``: when the command exits;

and ``robot - window``, the wait from the window to the first frame of the robot. Each figure
is the median of ``--repeat`` fresh processes (the numba kernels come from the disk cache after
the first run on a machine: run the command once before)::

    python scripts/bench_viewer_start.py [--repeat 3] [--duration 1]

Needs Debian's Xvfb (``apt-get install xvfb``); nothing else is on the screen.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def read_screen(path: Path) -> np.ndarray:
    """(H, W, 3) RGB of an XWD file (Xvfb's ``-fbdir`` framebuffer)."""
    raw = path.read_bytes()
    header = struct.unpack(">25I", raw[:100])
    header_size, width, height = header[0], header[4], header[5]
    bits_per_pixel, bytes_per_line, ncolors = header[11], header[12], header[19]
    byte_order = header[7]
    offset = header_size + 12 * ncolors
    pixels = np.frombuffer(raw, np.uint8, count=bytes_per_line * height, offset=offset)
    pixels = pixels.reshape(height, bytes_per_line)[:, : width * bits_per_pixel // 8]
    pixels = pixels.reshape(height, width, bits_per_pixel // 8)
    return pixels[..., [2, 1, 0]] if byte_order == 0 else pixels[..., [1, 2, 3]]


def robot_mask(img: np.ndarray) -> np.ndarray:
    """(H, W) pixels of the upper arms' orange (rgba 0.85 0.45 0.1), lit or shaded."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (r > 120) & (r > g + 40) & (g > b + 25) & (b < 110)


def start_xvfb(fbdir: Path) -> tuple[subprocess.Popen, str, Path]:
    """An Xvfb server whose screen is the file it returns: (server, DISPLAY, screen file).

    Raises:
        RuntimeError: If Xvfb does not start.
    """
    read, write = os.pipe()
    server = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", "1280x800x24", "-fbdir", str(fbdir)],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    with os.fdopen(read) as pipe:
        display = pipe.readline().strip()
    if not display:
        server.kill()
        raise RuntimeError("Xvfb is installed but did not start")
    return server, f":{display}", fbdir / "Xvfb_screen0"


def watch(display: str, screen: Path, duration: float, poll: float) -> dict[str, float]:
    """Runs the command once on ``display``; the times at which the screen changed."""
    blank = read_screen(screen).copy()
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, "-m", "delta_arc", "simulate", "--viewer", "--no-video"]
        command += ["--no-rrd", "--no-figures", "--quiet", "--duration", str(duration)]
        command += ["--out", os.path.join(out, "run")]
        env = dict(os.environ, DISPLAY=display)
        t0 = time.perf_counter()
        proc = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        marks: dict[str, float] = {}
        while proc.poll() is None:
            img = read_screen(screen)
            now = time.perf_counter() - t0
            if "window" not in marks and np.any(img != blank):
                marks["window"] = now
            if "robot" not in marks and int(robot_mask(img).sum()) > 2000:
                marks["robot"] = now
            time.sleep(poll)
        marks["end"] = time.perf_counter() - t0
        err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    if proc.returncode != 0:
        sys.exit(f"bench_viewer_start: the command failed ({proc.returncode}): {err[-500:]}")
    return marks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="fresh processes (default: 3)")
    parser.add_argument("--duration", type=float, default=1.0, help="simulated seconds")
    parser.add_argument("--poll", type=float, default=0.1, help="screen reads [s] (default 0.1)")
    args = parser.parse_args()
    if shutil.which("Xvfb") is None:
        sys.exit("bench_viewer_start: needs Xvfb (apt-get install xvfb)")
    with tempfile.TemporaryDirectory() as fbdir:
        server, display, screen = start_xvfb(Path(fbdir))
        try:
            runs = [watch(display, screen, args.duration, args.poll) for _ in range(args.repeat)]
        finally:
            server.terminate()
            server.wait(timeout=10)
    print(
        f"simulate --viewer, {args.duration:g} s simulated, median of {args.repeat} processes "
        f"(screen read every {args.poll:g} s)"
    )
    for run in runs:
        if "window" in run and "robot" in run:
            run["robot - window"] = run["robot"] - run["window"]
    for key in ("window", "robot", "end", "robot - window"):
        values = [run[key] for run in runs if key in run]
        if values:
            spread = ", ".join(f"{v:.2f}" for v in values)
            print(f"  {key:>14}: {statistics.median(values):6.2f} s   ({spread})")


if __name__ == "__main__":
    main()
