"""Speed of the simulation: bare mj_step, the closed loop per nominal model and loop style.

Prints, in one run on this machine (one core): physics steps per second of ``mj_step`` alone on
the scene at the default timestep; then for the paper scenario at the default rates the closed
loop with each nominal model and each loop (``compiled``, the runner's own ``python`` loop and
``callback`` = ``mujoco.set_mjcb_control``), as simulated seconds per wall second (realtime
factor) and as the ratio to bare physics; then where the time goes: the pieces of a compiled
tick timed one at a time, and a profile of the Python loop with the Pinocchio nominal model.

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


def compiled_tick_breakdown(scenario, repeats: int = 20000) -> dict[str, float]:
    """Microseconds per call of each piece of a compiled-loop tick, at the start state."""
    import numba  # noqa: F401  (the kernels need it; imported here for a clear failure)

    from delta_arc import kernels

    geometry = runner.DeltaGeometry()
    reference = runner.build_trajectory(scenario).joints(np.arange(repeats) * 0.00025, geometry)
    uncertainty = runner.build_uncertainty(scenario)
    model = runner.build_nominal(scenario, geometry)
    controller = runner.build_controller(scenario, model, uncertainty, 6.78)
    plant = runner.build_plant(scenario, uncertainty, geometry)
    plant.reset(delta=np.array(scenario.initial.delta))
    log = runner.RunLog.allocate(repeats, plant.model.nq)
    rs = scenario.run
    loop = runner._CompiledLoop(
        plant, controller, model, reference, log, rs.control_dt, rs.substeps(), rs, True
    )
    m, d = plant.model, plant.data
    snapshot = (d.qpos.copy(), d.qvel.copy(), d.ctrl.copy(), d.qfrc_applied.copy())

    def timed(fn) -> float:
        t0 = time.perf_counter()
        for k in range(repeats):
            fn(k)
        return (time.perf_counter() - t0) / repeats * 1e6

    args = list(loop._tick_args(0))
    dadr, idx, plant_f = loop.idx[3:6], loop.idx, loop.plant_f
    out = {
        "tick kernel (checks, observe, M C G, ARC, log row, uncertainty)": timed(
            lambda k: kernels.tick(max(k, 1), *args[1:])  # k > 0: with the divergence checks
        ),
        "apply_uncertainty kernel (between physics steps)": timed(
            lambda k: kernels.apply_uncertainty(
                d.time,
                d.qvel,
                dadr,
                uncertainty.params,
                int(idx[12]),
                plant_f[0],
                plant_f[1:4],
                m.body_mass,
                m.body_inertia,
                d.qfrc_applied,
            )  # fmt: skip
        ),
    }
    d.qpos[:], d.qvel[:], d.ctrl[:], d.qfrc_applied[:] = snapshot
    out["mj_step (one physics step)"] = timed(lambda k: mujoco.mj_step(m, d))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0, help="simulated seconds per run")
    parser.add_argument("--no-profile", action="store_true")
    args = parser.parse_args()
    base = sc.load("paper").with_overrides({"run.duration": args.duration})
    rs = base.run
    steps = bare_physics_steps_per_second(rs.physics_dt)
    bare_rtf = steps * rs.physics_dt
    bare_tick = rs.substeps() / steps * 1e6
    print(
        f"control {rs.control_rate_hz:g} Hz, physics {rs.physics_dt * 1e3:g} ms "
        f"({rs.substeps()} steps per tick), paper scenario {args.duration:g} s, "
        f"default nominal model {base.controller.nominal_model!r}, loop {rs.loop!r}"
    )
    print(
        f"mj_step alone: {steps:,.0f} steps/s = {bare_rtf:.1f} x real time "
        f"= {bare_tick:.1f} us per tick\n"
    )
    print(
        f"{'nominal model':>22} {'loop':>9} {'realtime factor':>16} {'vs bare physics':>16}"
        f" {'us per tick':>12}"
    )
    runs = [
        (nominal, loop)
        for nominal in ("lumped", "pinocchio-lumped", "pinocchio-distributed")
        for loop in ("compiled", "python", "callback")
    ]
    for nominal, loop in runs:
        s = base.with_overrides({"controller.nominal_model": nominal, "run.loop": loop})
        summary = runner.run(s, record_qpos=True).summary
        rtf = summary["realtime_factor"]
        per_tick = summary["wall_time_s"] / (args.duration * rs.control_rate_hz) * 1e6
        print(f"{nominal:>22} {loop:>9} {rtf:16.2f} {rtf / bare_rtf:16.3f} {per_tick:12.1f}")
    if args.no_profile:
        return
    print("\nwhere a compiled-loop tick goes (us per call, measured one piece at a time):")
    pieces = compiled_tick_breakdown(base)
    for name, us in pieces.items():
        print(f"  {us:6.2f}  {name}")
    n = rs.substeps()
    parts = pieces["mj_step (one physics step)"] * n
    kernels_us = pieces["tick kernel (checks, observe, M C G, ARC, log row, uncertainty)"]
    kernels_us += pieces["apply_uncertainty kernel (between physics steps)"] * (n - 1)
    print(
        f"  per tick: {parts:.1f} us physics + {kernels_us:.1f} us kernels = "
        f"{parts + kernels_us:.1f} us (the closed-loop row above is the whole loop, measured)"
    )
    profiler = cProfile.Profile()
    pin = base.with_overrides(
        {"controller.nominal_model": "pinocchio-lumped", "run.loop": "python"}
    )
    profiler.enable()
    runner.run(pin, record_qpos=True)
    profiler.disable()
    out = io.StringIO()
    pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(12)
    print(
        "\nprofile of the python loop with the Pinocchio nominal model (tottime, profiler"
        " overhead included):"
    )
    print("\n".join(line for line in out.getvalue().splitlines() if line.strip())[:4000])


if __name__ == "__main__":
    main()
