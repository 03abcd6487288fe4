"""Memory of a long Rerun recording fed block by block, with and without batching.

Feeds a `RecordingWriter` the blocks a run at a decimated log would give it (default: 0.5 s blocks
of a 100 Hz log, as a 4 kHz run logging at 100 Hz streams them) for ``--seconds`` of simulated
time, and prints the growth of the process's anonymous resident memory (``RssAnon``) from the first
tenth of the run to its end, per 1000 simulated seconds, and the file size. Each setting runs in a
fresh Python process. ``batch_rows=1`` sends every block as it comes (the former behaviour);
the default gathers `DEFAULT_BATCH_ROWS` rows per send. Rerun's file sink keeps an index entry
per chunk (one chunk per entity and send) until the file is finished, so the number of sends,
not the data, sets the growth.

Usage:
    python scripts/bench_recording_memory.py [--seconds 2000] [--rate 100] [--block 0.5]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

CHILD = """
import json, os, sys, tempfile
import numpy as np
from delta_arc.outputs import recording
from delta_arc.sim.runlog import RunLog

seconds, rate, block_s = (float(x) for x in sys.argv[1:4])
batch = sys.argv[4]

def rss_anon_mb():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("RssAnon"):
                return int(line.split()[1]) / 1024

base = recording.synthetic_log(block_s, rate)
n = round(seconds / block_s)
kwargs = {} if batch == "default" else {"batch_rows": int(batch)}
with tempfile.TemporaryDirectory() as tmp:
    path = os.path.join(tmp, "run.rrd")
    writer = recording.RecordingWriter(path, **kwargs)
    first = None
    for i in range(n):
        arrays = dict(base.arrays, t=base.arrays["t"] + i * block_s)
        writer.append(RunLog(arrays=arrays, size=base.size, meta=base.meta))
        if i == n // 10:
            first = rss_anon_mb()
    last = rss_anon_mb()
    writer.close()
    size = os.path.getsize(path)
growth = (last - first) / (0.9 * seconds) * 1000
print(json.dumps({"growth_mb_per_1000s": growth, "rss_anon_mb": last, "file_mb": size / 1e6}))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2000.0, help="simulated time fed [s]")
    parser.add_argument("--rate", type=float, default=100.0, help="logged rows per second")
    parser.add_argument("--block", type=float, default=0.5, help="block length [s of sim]")
    args = parser.parse_args()
    print(
        f"{args.seconds:g} s fed as {args.block:g} s blocks of a {args.rate:g} Hz log "
        f"({round(args.seconds / args.block)} blocks of {round(args.block * args.rate)} rows)"
    )
    for batch, label in (("1", "every block sent (batch_rows=1)"), ("default", "batched")):
        argv = [str(args.seconds), str(args.rate), str(args.block), batch]
        done = subprocess.run(
            [sys.executable, "-c", CHILD, *argv],
            capture_output=True,
            text=True,
            check=True,
        )
        r = json.loads(done.stdout.strip().splitlines()[-1])
        print(
            f"{label:34s} RssAnon grows {r['growth_mb_per_1000s']:6.1f} MB per 1000 s simulated "
            f"(at the end {r['rss_anon_mb']:.0f} MB), file {r['file_mb']:.0f} MB"
        )


if __name__ == "__main__":
    main()
