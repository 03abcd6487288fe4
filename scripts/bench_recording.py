"""Times writing the Rerun recording of a synthetic run (default 10 s at 2 kHz = 20000 ticks).

Prints the write time of `write_recording` (one shot, after the run) and of `RunRecorder` fed
during the run (one `append` per ``--append-every`` seconds of simulated time), the file size,
and the overhead relative to ``--sim-seconds`` of simulation when given.

With ``--streamed-run``: the simulate phase (``summary["wall_time_s"]``) of the paper run of
``--seconds`` with a `RecordingWriter` streamed as a sink against the same run without one,
alternating, the fastest of ``--repeat`` each (the compiled loop hands the recording its blocks
on its second thread).

Usage:
    python scripts/bench_recording.py
    python scripts/bench_recording.py --seconds 10 --rate 2000 --sim-seconds 6.5
    python scripts/bench_recording.py --streamed-run --seconds 10
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from delta_arc.outputs import recording
from delta_arc.sim.runlog import RunLog


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated duration [s]")
    parser.add_argument("--rate", type=float, default=2000.0, help="control rate [Hz]")
    parser.add_argument("--repeat", type=int, default=3, help="timed repetitions (best kept)")
    parser.add_argument(
        "--append-every", type=float, default=0.1, help="incremental append period [s of sim]"
    )
    parser.add_argument(
        "--sim-seconds", type=float, help="wall time the run took to simulate, for the overhead"
    )
    parser.add_argument(
        "--streamed-run", action="store_true", help="time a paper run with the recording as a sink"
    )
    args = parser.parse_args()
    if args.streamed_run:
        streamed_run(args.seconds, args.repeat)
        return

    log = recording.synthetic_log(args.seconds, args.rate)
    ticks = len(log)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.rrd"
        recording.write_recording(log, path)  # warm-up: imports, model load, first sinks
        once = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            recording.write_recording(log, path)
            once.append(time.perf_counter() - start)
        size = path.stat().st_size
        info = recording.read_recording(path)

        step = max(1, round(args.append_every * args.rate))
        live = []
        for _ in range(args.repeat):
            growing = RunLog(arrays=log.arrays, size=0, meta=log.meta)
            start = time.perf_counter()
            with recording.RunRecorder(path) as recorder:
                for stop in range(step, ticks + step, step):
                    growing.size = min(stop, ticks)
                    recorder.append(growing)
                recorder.close(growing)
            live.append(time.perf_counter() - start)
        live_size = path.stat().st_size

    best, best_live = min(once), min(live)
    print(f"synthetic run: {args.seconds:g} s at {args.rate:g} Hz = {ticks} ticks")
    print(f"write_recording (after the run): {best:.3f} s  ({1e6 * best / ticks:.1f} us/tick)")
    print(f"  file {size / 1e6:.2f} MB, {len(info.entities)} entities, sim_time {info.time_range}")
    print(
        f"RunRecorder, append every {args.append_every:g} s: {best_live:.3f} s  "
        f"({ticks // step} appends, file {live_size / 1e6:.2f} MB)"
    )
    if args.sim_seconds:
        after, during = (100 * x / args.sim_seconds for x in (best, best_live))
        print(
            f"overhead vs {args.sim_seconds:g} s of simulation: {after:.1f} % (after), "
            f"{during:.1f} % (incremental); target <= 15 %"
        )


def streamed_run(seconds: float, repeat: int) -> None:
    """Prints the paper run's simulate phase with and without the recording streamed."""
    import delta_arc as da
    from delta_arc.sim import runner

    scenario = da.load_scenario("paper").with_overrides({"run.duration": seconds})
    runner.run(scenario.with_overrides({"run.duration": 0.05}), record_qpos=True)  # warm
    alone, streamed = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeat):
            alone.append(runner.run(scenario, record_qpos=True).summary["wall_time_s"])
            with recording.RecordingWriter(Path(tmp) / f"run{k}.rrd") as writer:
                result = runner.run(scenario, record_qpos=True, sinks=[writer])
            streamed.append(result.summary["wall_time_s"])
    a, b = min(alone), min(streamed)
    print(
        f"paper run of {seconds:g} s, simulate phase (fastest of {repeat}): no sink {a:.2f} s, "
        f"recording streamed {b:.2f} s ({b - a:+.2f} s, {100 * (b / a - 1):+.0f} %)"
    )


if __name__ == "__main__":
    main()
