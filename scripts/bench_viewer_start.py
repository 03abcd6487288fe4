"""What a user of the live viewer sees, and when: read off the screen itself.

Starts its own Xvfb whose screen is a file (``-fbdir``), runs each command on it in turn and
reads the screen every ``--poll`` seconds. Prints, in seconds from the moment the command's
process is started (Python's start and every import included):

- ``window``: the first time the screen is not blank (MuJoCo's window is up, LOADING or not);
- ``robot``: the first time the robot is on the screen (its orange upper arms, > 2000 pixels);
- ``end``: when the command exits;

and ``robot - window``, the wait from the window to the first frame of the robot. The commands:

- ``bare``: MuJoCo's own ``mujoco.viewer.launch_passive`` on the same scene with the viewer's
  settings (no side panels, 1024 px shadows, no offscreen multisampling, the overview camera),
  in a Python process that imports nothing else: the floor of a first frame on this machine;
- ``simulate``: ``delta-arc simulate --viewer`` of the paper scenario;
- ``view``: ``delta-arc view RUN --exit-at-end`` of a run written once beforehand.

The commands take turns, ``--repeat`` times each; each figure is printed as the fastest and the
median over the fresh processes, all values after them. Run a command once before (the numba
kernels come from the disk cache after the first run on a machine)::

    python scripts/bench_viewer_start.py [--repeat 5] [--duration 1] [--commands bare,simulate,view]

Needs Debian's Xvfb (``apt-get install xvfb``); nothing else is on the screen. A screen read
costs a few milliseconds of a core; a mark is late by at most one ``--poll``.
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

#: MuJoCo's passive viewer as the live viewer opens it, and nothing else (argv: scene, hold [s]).
BARE = """
import sys, threading, time
import mujoco, mujoco.viewer
model = mujoco.MjModel.from_xml_path(sys.argv[1])
model.vis.quality.shadowsize = min(model.vis.quality.shadowsize, 1024)
model.vis.quality.offsamples = 0
data = mujoco.MjData(model)
before = set(threading.enumerate())
handle = mujoco.viewer.launch_passive(model, data, show_left_ui=False, show_right_ui=False)
with handle.lock():
    handle.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
    handle.cam.fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "overview")
handle.sync()
time.sleep(float(sys.argv[2]))
handle.close()
for thread in set(threading.enumerate()) - before:  # exiting under its render thread crashes
    thread.join(10)
"""
COMMANDS = ("bare", "simulate", "view")


def read_screen(path: Path, step: int = 1) -> np.ndarray:
    """(H, W, 3) RGB of an XWD file (Xvfb's ``-fbdir`` framebuffer), every ``step``-th pixel."""
    with path.open("rb") as f:
        head = f.read(100)
    header = struct.unpack(">25I", head)
    header_size, width, height = header[0], header[4], header[5]
    bits_per_pixel, bytes_per_line, ncolors = header[11], header[12], header[19]
    byte_order = header[7]
    offset = header_size + 12 * ncolors
    pixels = np.memmap(path, np.uint8, "r", offset=offset, shape=(height, bytes_per_line))
    pixels = pixels[::step, : width * bits_per_pixel // 8]
    pixels = pixels.reshape(pixels.shape[0], width, bits_per_pixel // 8)[:, ::step]
    rgb = pixels[..., [2, 1, 0]] if byte_order == 0 else pixels[..., [1, 2, 3]]
    return np.array(rgb)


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


def watch(
    name: str, command: list[str], display: str, screen: Path, poll: float
) -> dict[str, float]:
    """Runs ``command`` once on ``display``; the times at which the screen changed."""
    step = 2  # every other pixel of every other row: a quarter of the reading
    blank = read_screen(screen, step)
    env = dict(os.environ, DISPLAY=display)
    t0 = time.perf_counter()
    proc = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    marks: dict[str, float] = {}
    while proc.poll() is None:
        img = read_screen(screen, step)
        now = time.perf_counter() - t0
        if "window" not in marks and np.any(img != blank):
            marks["window"] = now
        if "robot" not in marks and int(robot_mask(img).sum()) * step * step > 2000:
            marks["robot"] = now
        time.sleep(poll)
    marks["end"] = time.perf_counter() - t0
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    if proc.returncode != 0:
        sys.exit(f"bench_viewer_start: {name} failed ({proc.returncode}): {err[-500:]}")
    return marks


def commands(names: list[str], duration: float, work: Path) -> dict[str, list[str]]:
    """The command line of each name; ``view`` gets a run written now (no viewer)."""
    from delta_arc.robot import mjcf

    delta_arc = [sys.executable, "-m", "delta_arc"]
    quiet = ["--no-video", "--no-rrd", "--no-figures", "--quiet", "--duration", str(duration)]
    out = {}
    for name in names:
        if name == "bare":
            scene = mjcf.model_path(mjcf.plant_variant("mujoco"))
            out[name] = [sys.executable, "-c", BARE, str(scene), "2.0"]
        elif name == "simulate":
            out[name] = [*delta_arc, "simulate", "--viewer", *quiet, "--overwrite"]
            out[name] += ["--out", str(work / "viewed")]
        else:
            run = work / "run"  # with its recording: a run without one logs no qpos
            logged = [a for a in quiet if a != "--no-rrd"]
            subprocess.run([*delta_arc, "simulate", *logged, "--out", str(run)], check=True)
            out[name] = [*delta_arc, "view", str(run), "--exit-at-end"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="processes per command (5)")
    parser.add_argument("--duration", type=float, default=1.0, help="simulated seconds")
    parser.add_argument("--poll", type=float, default=0.05, help="screen reads [s] (0.05)")
    parser.add_argument(
        "--commands", default=",".join(COMMANDS), help="of bare, simulate, view (all)"
    )
    args = parser.parse_args()
    names = args.commands.split(",")
    if not names or any(name not in COMMANDS for name in names):
        sys.exit(f"bench_viewer_start: --commands takes a comma list of {', '.join(COMMANDS)}")
    if shutil.which("Xvfb") is None:
        sys.exit("bench_viewer_start: needs Xvfb (apt-get install xvfb)")
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in names}
    with tempfile.TemporaryDirectory() as fbdir, tempfile.TemporaryDirectory() as work:
        lines = commands(names, args.duration, Path(work))
        server, display, screen = start_xvfb(Path(fbdir))
        try:
            for _ in range(args.repeat):  # the commands take turns: the same load for each
                for name in names:
                    runs[name].append(watch(name, lines[name], display, screen, args.poll))
        finally:
            server.terminate()
            server.wait(timeout=10)
    print(
        f"seconds from the process's start, fastest / median of {args.repeat} processes "
        f"(screen read every {args.poll:g} s; {args.duration:g} s simulated)"
    )
    for name in names:
        print(f"{name}:")
        for run in runs[name]:
            if "window" in run and "robot" in run:
                run["robot - window"] = run["robot"] - run["window"]
        for key in ("window", "robot", "end", "robot - window"):
            values = [run[key] for run in runs[name] if key in run]
            if values and not (name == "bare" and key == "end"):  # bare holds its window 2 s
                spread = ", ".join(f"{v:.2f}" for v in values)
                fastest, median = min(values), statistics.median(values)
                print(f"  {key:>14}: {fastest:6.2f} / {median:6.2f} s   ({spread})")


if __name__ == "__main__":
    main()
