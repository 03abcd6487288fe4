"""How long ``delta-arc simulate --viewer`` keeps the user waiting for the first frame.

Runs the command in this process (the interactive viewer needs a display: run it under
``xvfb-run``) and prints, from the command's start (before ``delta_arc`` is imported):

- ``window``: when MuJoCo's viewer window opened;
- ``first frame``: when the first pose was handed to the window (``sync``: from then on the
  window draws the robot, not a blank or loading screen);
- ``first block``: when the run's first computed block reached the viewer;
- ``end``: when the command returned.

Each figure is the median of ``--repeat`` fresh processes (a fresh process is what a user
starts; the numba kernels come from the disk cache after the first run on a machine)::

    xvfb-run -a python scripts/bench_viewer_start.py [--repeat 3] [--duration 1]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time


def _one(duration: float) -> dict[str, float]:
    """The child: runs the command once and prints its timeline as JSON."""
    t0 = time.perf_counter()
    os.environ.setdefault("MUJOCO_GL", "egl")
    from delta_arc.cli import main
    from delta_arc.outputs import viewer

    marks: dict[str, float] = {}
    launch, sync, append = viewer._PassiveWindow.__init__, viewer._PassiveWindow.sync, None

    def timed_launch(self, *args, **kwargs):
        launch(self, *args, **kwargs)
        marks.setdefault("window", time.perf_counter() - t0)

    def timed_sync(self):
        sync(self)
        marks.setdefault("first frame", time.perf_counter() - t0)

    append = viewer.LiveViewer.append

    def timed_append(self, block):
        marks.setdefault("first block", time.perf_counter() - t0)
        return append(self, block)

    viewer._PassiveWindow.__init__ = timed_launch  # type: ignore[method-assign]
    viewer._PassiveWindow.sync = timed_sync  # type: ignore[method-assign]
    viewer.LiveViewer.append = timed_append  # type: ignore[method-assign]
    with tempfile.TemporaryDirectory() as out:
        argv = ["simulate", "--viewer", "--no-video", "--no-rrd", "--no-figures", "--quiet"]
        argv += ["--duration", str(duration), "--out", os.path.join(out, "run")]
        status = main(argv)
    marks["end"] = time.perf_counter() - t0
    marks["status"] = status
    return marks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="fresh processes (default: 3)")
    parser.add_argument("--duration", type=float, default=1.0, help="simulated seconds")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(_one(args.duration)))
        return
    if not os.environ.get("DISPLAY"):
        sys.exit("bench_viewer_start: no DISPLAY; run it under xvfb-run -a")
    runs = []
    for _ in range(args.repeat):
        command = [sys.executable, __file__, "--child", "--duration", str(args.duration)]
        done = subprocess.run(command, capture_output=True, text=True, check=True)
        runs.append(json.loads(done.stdout.strip().splitlines()[-1]))
    print(f"simulate --viewer, {args.duration:g} s simulated, median of {args.repeat} processes")
    print("seconds from the command's start (before delta_arc is imported):")
    for key in ("window", "first frame", "first block", "end"):
        values = [run[key] for run in runs if key in run]
        if values:
            spread = ", ".join(f"{v:.2f}" for v in values)
            print(f"  {key:>12}: {statistics.median(values):6.2f} s   ({spread})")


if __name__ == "__main__":
    main()
