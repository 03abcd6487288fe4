"""Resident memory of a long run: the paper's path for an hour, streamed to disk as it goes.

Runs the paper scenario on its path without the slow descent (``trajectory.descent = 0``: the
helix stays in the workspace for ever) for ``--duration`` simulated seconds through
`delta_arc.simulate_to_directory`, the log stored at ``--log-rate`` Hz (0: every tick), with the
Rerun recording and the figures (no video), and prints the peak resident memory of the process
(``ru_maxrss``), the wall time and the sizes written. Memory is flat in the duration: the runner
keeps one block of ticks, the log and the recording stream to disk.

``--phases`` also prints the resident memory (and its peak so far) as each phase starts and ends,
from ``/proc/self/status``: where a longer run's memory goes.

Usage:
    python scripts/bench_long_run.py [--duration 3600] [--log-rate 100] [--out DIR]
                                     [--no-figures] [--no-rrd] [--phases]
"""

from __future__ import annotations

import argparse
import contextlib
import resource
import tempfile
import time
from pathlib import Path

import delta_arc as da
from delta_arc.outputs.progress import Progress
from delta_arc.outputs.run_dir import simulate_phases


def memory_mb() -> str:
    """VmRSS, its peak VmHWM and RssAnon of this process [MB], from /proc/self/status."""
    values = {}
    with open("/proc/self/status") as f:
        for line in f:
            key = line.split(":")[0]
            if key in ("VmRSS", "VmHWM", "RssAnon"):
                values[key] = int(line.split()[1]) // 1024
    return ", ".join(f"{k} {v} MB" for k, v in values.items())


class PhaseMemory(Progress):
    """A quiet progress display that prints the memory as each phase starts and ends."""

    @contextlib.contextmanager
    def phase(self, name: str):
        """The phase, with the memory printed before and after it."""
        print(f"  {name} starts: {memory_mb()}", flush=True)
        with super().phase(name):
            yield
        print(f"  {name} ends:   {memory_mb()}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=3600.0, help="simulated seconds")
    parser.add_argument("--log-rate", type=float, default=100.0, help="stored rows per second")
    parser.add_argument("--out", default=None, help="run directory (default: a temporary one)")
    parser.add_argument("--no-figures", action="store_true")
    parser.add_argument("--no-rrd", action="store_true", help="no Rerun recording")
    parser.add_argument("--phases", action="store_true", help="memory at each phase")
    args = parser.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="delta_arc-long-")) / "run"
    scenario = da.load_scenario("paper").with_overrides(
        {"run.duration": args.duration, "trajectory.descent": 0.0, "run.log_rate_hz": args.log_rate}
    )
    outputs = da.Outputs(figures=not args.no_figures, rrd=not args.no_rrd, video=False)
    phases = simulate_phases(outputs)
    display = PhaseMemory("simulate", phases, quiet=True) if args.phases else False
    t0 = time.perf_counter()
    result, written = da.simulate_to_directory(scenario, out, outputs, display, overwrite=True)
    wall = time.perf_counter() - t0
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    s = result.summary
    print(
        f"{args.duration:g} s simulated (log at {args.log_rate:g} Hz), diverged: {s['diverged']}, "
        f"max |r| after 1 s {s['max_joint_error_rad_after_1s']:.4f} rad, "
        f"max rho_hat {s['max_rho_hat']:.3f}"
    )
    print(f"wall time {wall:.0f} s (simulation {s['wall_time_s']:.0f} s, "
          f"{s['realtime_factor']:.1f} x real time)")  # fmt: skip
    print(f"peak resident memory: {peak_mb:.0f} MB")
    for name in ("log", "rrd"):
        if name in written:
            print(f"{name}: {written[name]} ({written[name].stat().st_size / 1e6:.0f} MB)")


if __name__ == "__main__":
    main()
