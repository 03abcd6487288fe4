"""The whole loop of ``delta_arc.run`` on the paper scenario, with only what every version has.

For comparing two versions of the package on one machine (the Delta's speed before and after a
change): the marginal wall time per tick of a 12 s run minus a 2 s run (setting up and loading
the kernels cancel out), fastest of ``REPEATS``, and the run's rms joint error after 1 s (to see
that both versions computed the same run). It uses only ``load_scenario``, ``with_overrides``
and ``run(..., keep_log=False)``, which the versions compared here all have.

Usage (run the two alternately, on an otherwise idle machine):
    git worktree add /tmp/before REV
    PYTHONPATH=/tmp/before python scripts/bench_before_after.py pinocchio-lumped 3
    python scripts/bench_before_after.py pinocchio-lumped 3
"""

from __future__ import annotations

import sys
import time

import delta_arc as da


def main() -> None:
    nominal = sys.argv[1] if len(sys.argv) > 1 else "pinocchio-lumped"
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    print("package:", da.__file__, flush=True)
    base = da.load_scenario("paper").with_overrides({"controller.nominal_model": nominal})
    da.run(base.with_overrides({"run.duration": 0.01}), keep_log=False)  # compile or load
    best: dict[float, float] = {}
    rms = None
    for _ in range(repeats):
        for duration in (2.0, 12.0):
            s = base.with_overrides({"run.duration": duration})
            start = time.perf_counter()
            result = da.run(s, keep_log=False)
            wall = time.perf_counter() - start
            best[duration] = min(best.get(duration, float("inf")), wall)
            rms = result.summary.get("rms_joint_error_rad_after_1s")
    ticks = 10.0 * base.run.control_rate_hz
    marginal = best[12.0] - best[2.0]
    print(
        f"{nominal}: whole loop {marginal / ticks * 1e6:.2f} us/tick, "
        f"{10.0 / marginal:.2f} x real time; rms after 1 s (12 s run) {rms!r}"
    )


if __name__ == "__main__":
    main()
