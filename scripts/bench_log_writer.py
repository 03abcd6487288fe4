"""Memory and disk of streaming a run's log with `LogWriter`: flat in the simulated duration.

For each simulated duration, a fresh Python process appends a 4 kHz log with qpos (the robot's
nq) block by block (4096 ticks, as `delta_arc.outputs.run_dir` feeds it) and closes it into log.npz;
printed: peak resident memory of that process, the stream's and the npz's size, and the time to
append and to pack. One hour is shown decimated to 100 Hz (``run.log_rate_hz = 100``) and, with
``--full-hour``, at every tick (about 6 GB of disk, twice during packing).

Usage:
    python scripts/bench_log_writer.py [--durations 10 60 300] [--full-hour]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile

CHILD = r"""
import json, resource, sys, time
from pathlib import Path
import numpy as np
from delta_arc.sim.runlog import LogWriter, RunLog, bytes_per_tick
rows, nq, out = int(sys.argv[1]), int(sys.argv[2]), Path(sys.argv[3])
block = RunLog.allocate(4096, nq, {})
rng = np.random.default_rng(0)
for a in block.arrays.values():
    a[:] = rng.standard_normal(a.shape)
block.size = 4096
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
writer = LogWriter(out / "log.npz", {"bench": True})
t0 = time.perf_counter()
left, stream_bytes = rows, 0
while left > 0:
    n = min(left, 4096)
    writer.append(block.rows(0, n))
    left -= n
stream_bytes = sum(p.stat().st_size for p in writer.stream.iterdir())
t1 = time.perf_counter()
writer.close({"rows": rows})
t2 = time.perf_counter()
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({
    "rows": rows, "bytes_per_tick": bytes_per_tick(nq), "stream_mb": stream_bytes / 1e6,
    "npz_mb": (out / "log.npz").stat().st_size / 1e6, "append_s": t1 - t0, "pack_s": t2 - t1,
    "baseline_rss_mb": base / 1e3, "peak_rss_mb": peak / 1e3,
}))
"""


def robot_nq() -> int:
    import mujoco

    from delta_arc.robot import mjcf

    return mujoco.MjModel.from_xml_path(str(mjcf.model_path("distributed", scene=False))).nq


def measure(rows: int, nq: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="bench_log_writer_") as tmp:
        out = subprocess.run(
            [sys.executable, "-c", CHILD, str(rows), str(nq), tmp],
            capture_output=True,
            text=True,
            check=True,
        )
    return json.loads(out.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--durations", type=float, nargs="+", default=[10.0, 60.0, 300.0])
    parser.add_argument("--rate", type=float, default=4000.0, help="log rows per second")
    parser.add_argument("--full-hour", action="store_true", help="also 3600 s at every tick")
    args = parser.parse_args()
    nq = robot_nq()
    cases = [(d, args.rate) for d in args.durations] + [(3600.0, 100.0)]
    if args.full_hour:
        cases.append((3600.0, args.rate))
    print(f"LogWriter, nq = {nq}, blocks of 4096 rows; peak RSS of a fresh process")
    print(
        f"{'simulated [s]':>13} {'rows/s':>7} {'rows':>10} {'stream [MB]':>12} {'npz [MB]':>9} "
        f"{'append [s]':>10} {'pack [s]':>9} {'base RSS [MB]':>13} {'peak RSS [MB]':>13}"
    )
    for duration, rate in cases:
        r = measure(int(duration * rate), nq)
        print(
            f"{duration:13g} {rate:7g} {r['rows']:10d} {r['stream_mb']:12.1f} {r['npz_mb']:9.1f} "
            f"{r['append_s']:10.2f} {r['pack_s']:9.2f} {r['baseline_rss_mb']:13.1f} "
            f"{r['peak_rss_mb']:13.1f}"
        )


if __name__ == "__main__":
    main()
