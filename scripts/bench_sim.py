"""Speed of the simulation: bare mj_step against the closed loop, per component and loop.

Prints, in one run on this machine (one core): physics steps per second of ``mj_step`` alone on
the scene at the default timestep (``mujoco.mj_step(m, d, nstep)``, best of three); then, for
the paper scenario at the default rates, the closed loop of each case as simulated seconds per
wall second (realtime factor), as the ratio to bare physics, and per tick:

- the built-in ARC with each nominal model (the scenario's default first), compiled and Python;
- the compiled loop's floor: a bare compiled PD without a model (what the loop, the
  uncertainty and ``mj_step`` cost with next to no control arithmetic);
- a user's controllers written only through the public protocol (examples/sliding_mode.py): the
  compiled `SlidingMode` and its pure-Python twin `PySlidingMode` (which runs in the Python loop).

Each case is run ``--repeats`` times and the best is kept (this machine is shared).

Then, for the five-bar (``--five-bar``; ``--five-bar-only`` prints just that): the whole loop
of ``da.run`` on its shipped scenario (computed torque on its Pinocchio-derived model, the
compiled loop) as the marginal wall time per simulated second (a long run minus a short one, so
the compile and setup cancel), against bare ``mj_step`` on the same plant model stepped for the
same simulated time in the same process; the ratio is bare / loop (1 = the loop costs nothing
beyond physics).

Usage:
    python scripts/bench_sim.py [--duration 2] [--repeats 3] [--five-bar | --five-bar-only]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import mujoco
import numba
import numpy as np

import delta_arc as da
from delta_arc.robot import mjcf
from delta_arc.sim import runner

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from sliding_mode import PySlidingMode, SlidingMode  # noqa: E402


@numba.njit(cache=True)
def noop_step(obs, mass, cor, grav, params, state, dt, tau, signals):
    n = tau.shape[0]
    _, q, q_dot, q_d, q_d_dot, _ = da.observation(obs, n)
    for k in range(n):  # a bare PD: a few flops, no model
        tau[k] = -20.0 * (q[k] - q_d[k]) - (q_dot[k] - q_d_dot[k]) - 0.9


class NoOp(da.KernelController):
    """A compiled controller with next to no arithmetic (the loop's floor)."""

    name = "noop"
    kernel = noop_step


def bare_physics_steps_per_second(physics_dt: float, seconds: float = 2.0) -> float:
    model = da.DeltaPlant("distributed").model  # the plant's model, its invweight0 scale applied
    model.opt.timestep = physics_dt
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(mjcf.HOME_KEY).id)
    data.ctrl[:] = -0.9
    n = int(seconds / physics_dt)
    best = 0.0
    for _ in range(3):
        mujoco.mj_resetDataKeyframe(model, data, model.key(mjcf.HOME_KEY).id)
        data.ctrl[:] = -0.9
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, n)
        best = max(best, n / (time.perf_counter() - t0))
    return best


def five_bar_whole_loop(
    repeats: int, short: float = 2.0, long: float = 12.0, rate_hz: float | None = None
) -> None:
    """Prints the five-bar's whole-loop figures (see the module docstring)."""
    scenario = da.load_scenario("five_bar")
    if rate_hz is not None:
        scenario = scenario.with_overrides({"run.control_rate_hz": rate_hz})
    da.run(scenario.with_overrides({"run.duration": 0.01}))  # compile (or load) outside timing
    walls = {}
    for duration in (short, long):
        s = scenario.with_overrides({"run.duration": duration})
        best = math.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            summary = da.run(s, keep_log=False).summary
            best = min(best, time.perf_counter() - t0)
            if summary["diverged"]:
                raise SystemExit(f"five-bar: diverged: {summary['divergence_reason']}")
        walls[duration] = best
    loop_per_s = (walls[long] - walls[short]) / (long - short)
    plant = runner.build_plant(scenario, runner.build_uncertainty(scenario))
    model, data = plant.model, plant.data
    n = int(round((long - short) / model.opt.timestep))
    bare = math.inf
    for _ in range(repeats):
        plant.reset()
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, n)
        bare = min(bare, time.perf_counter() - t0)
    bare_per_s = bare / (long - short)
    rs = scenario.run
    print(
        f"\nfive-bar ({scenario.n_actuated} actuated joints), {rs.control_rate_hz:g} Hz control, "
        f"{rs.physics_dt * 1e3:g} ms physics, controller {scenario.controller.kind!r} on "
        f"{scenario.controller.nominal_model!r}, whole loop of da.run ({long:g} s minus "
        f"{short:g} s runs, best of {repeats}):"
    )
    print(f"  da.run       {loop_per_s * 1e3:8.2f} ms wall per simulated s")
    print(f"  bare mj_step {bare_per_s * 1e3:8.2f} ms wall per simulated s")
    print(f"  whole loop / bare physics = {bare_per_s / loop_per_s:.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0, help="simulated seconds per run")
    parser.add_argument("--repeats", type=int, default=3, help="runs per case (best kept)")
    parser.add_argument("--five-bar", action="store_true", help="also the five-bar's figures")
    parser.add_argument("--five-bar-only", action="store_true", help="only the five-bar's")
    parser.add_argument(
        "--five-bar-rate", type=float, default=None, help="the five-bar's control rate [Hz]"
    )
    args = parser.parse_args()
    if args.five_bar_only:
        five_bar_whole_loop(args.repeats, rate_hz=args.five_bar_rate)
        return
    base = da.load_scenario("paper").with_overrides({"run.duration": args.duration})
    rs = base.run
    geometry = base.robot()
    steps = bare_physics_steps_per_second(rs.physics_dt)
    bare_rtf = steps * rs.physics_dt
    bare_tick = rs.substeps() / steps * 1e6
    default = base.controller.nominal_model
    print(
        f"control {rs.control_rate_hz:g} Hz, physics {rs.physics_dt * 1e3:g} ms "
        f"({rs.substeps()} steps per tick), paper scenario {args.duration:g} s, "
        f"default nominal model {default!r}, best of {args.repeats}"
    )
    print(
        f"mj_step alone: {steps:,.0f} steps/s = {bare_rtf:.2f} x real time "
        f"= {bare_tick:.1f} us per tick\n"
    )
    models = [default] + [m for m in ("lumped", "pinocchio-lumped", "pinocchio-distributed")
                          if m != default]  # fmt: skip
    cases: list[tuple[str, str, object, object]] = []
    for nominal in models:
        for loop in ("compiled", "python"):
            s = base.with_overrides({"controller.nominal_model": nominal, "run.loop": loop})
            cases.append((f"ARC, {nominal}", loop, s, None))
    cases.append(("bare PD, no model (loop floor)", "compiled", base, lambda: NoOp(None)))
    for nominal in ("pinocchio-lumped", "lumped"):
        s = base.with_overrides({"controller.nominal_model": nominal})
        model = runner.build_nominal(s, geometry)
        cases.append((f"user SlidingMode, {nominal}", "auto", s, lambda m=model: SlidingMode(m)))
    model = runner.build_nominal(base, geometry)
    cases.append((f"user PySlidingMode, {default}", "auto", base, lambda: PySlidingMode(model)))
    print(f"{'case':>38} {'loop':>9} {'realtime factor':>16} {'vs bare physics':>16}"
          f" {'us per tick':>12}")  # fmt: skip
    for name, _loop, s, make in cases:
        best = 0.0
        for _ in range(args.repeats):
            controller = make() if make else None
            summary = runner.run(s, controller=controller, record_qpos=True).summary
            if summary["diverged"]:
                raise SystemExit(f"{name}: diverged: {summary['divergence_reason']}")
            best = max(best, summary["realtime_factor"])
            used = summary["loop"]
        per_tick = 1e6 / (best * rs.control_rate_hz)
        print(f"{name:>38} {used:>9} {best:16.2f} {best / bare_rtf:16.3f} {per_tick:12.1f}")
    if args.five_bar:
        five_bar_whole_loop(args.repeats, rate_hz=args.five_bar_rate)


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
