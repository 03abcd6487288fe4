"""Speed of the simulation: bare mj_step, the closed loop per nominal model and loop style.

Prints, in one run on this machine (one core): physics steps per second of ``mj_step`` alone on
the scene at the default timestep; then for the paper scenario at the default rates the closed
loop with each nominal model and both ways of driving MuJoCo (the runner's own Python loop and
``mujoco.set_mjcb_control``), as simulated seconds per wall second (realtime factor) and as the
ratio to bare physics; and a profile of the default closed loop (where the time goes).

Usage:
    python scripts/bench_sim.py [--duration 2] [--no-profile]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time

import mujoco
import numpy as np

from delta_arc import mjcf, runner
from delta_arc import scenario as sc


def bare_physics_steps_per_second(physics_dt: float, seconds: float = 2.0) -> float:
    model = mujoco.MjModel.from_xml_path(str(mjcf.model_path("distributed")))
    model.opt.timestep = physics_dt
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(mjcf.HOME_KEY).id)
    data.ctrl[:] = -0.9  # about the holding torque: the arms stay in the workspace
    n = int(seconds / physics_dt)
    best = 0.0
    for _ in range(3):
        mujoco.mj_resetDataKeyframe(model, data, model.key(mjcf.HOME_KEY).id)
        data.ctrl[:] = -0.9
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, n)
        best = max(best, n / (time.perf_counter() - t0))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0, help="simulated seconds per run")
    parser.add_argument("--no-profile", action="store_true")
    args = parser.parse_args()
    base = sc.load("paper").with_overrides({"run.duration": args.duration})
    rs = base.run
    steps = bare_physics_steps_per_second(rs.physics_dt)
    bare_rtf = steps * rs.physics_dt
    print(
        f"control {rs.control_rate_hz:g} Hz, physics {rs.physics_dt * 1e3:g} ms "
        f"({rs.substeps()} steps per tick), paper scenario {args.duration:g} s"
    )
    print(f"mj_step alone: {steps:,.0f} steps/s = {bare_rtf:.1f} x real time\n")
    print(f"{'nominal model':>22} {'loop':>9} {'realtime factor':>16} {'vs bare physics':>16}"
          f" {'us per tick':>12}")
    for nominal in ("pinocchio-lumped", "pinocchio-distributed", "lumped"):
        for loop in ("python", "callback"):
            s = base.with_overrides({"controller.nominal_model": nominal, "run.loop": loop})
            summary = runner.run(s, record_qpos=True).summary
            rtf = summary["realtime_factor"]
            per_tick = summary["wall_time_s"] / (args.duration * rs.control_rate_hz) * 1e6
            print(f"{nominal:>22} {loop:>9} {rtf:16.2f} {rtf / bare_rtf:16.3f} {per_tick:12.1f}")
    if not args.no_profile:
        profiler = cProfile.Profile()
        profiler.enable()
        runner.run(base, record_qpos=True)
        profiler.disable()
        out = io.StringIO()
        pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(12)
        print("\nprofile of the default closed loop (tottime, profiler overhead included):")
        print("\n".join(line for line in out.getvalue().splitlines() if line.strip())[:4000])
    np.set_printoptions()


if __name__ == "__main__":
    main()
