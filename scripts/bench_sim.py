"""Speed of the simulation: the whole loop of `delta_arc.run` against bare physics on its path.

For each case (the paper scenario at the default rates, 4 kHz over two 0.125 ms physics steps):

- **whole loop**: the marginal wall time of ``delta_arc.run`` per simulated second, a
  ``--long`` run minus a ``--short`` one (so setting up, compiling and loading cancel out):
  everything a user waits for per simulated second (the reference, the stages' noise, the
  block of ticks, the metrics, the log; no sink); the compiled loop samples the reference and
  makes the log on a second thread while a block runs (``taskset -c 0`` keeps it to one core);
- **bare physics on the same path**: a compiled loop of MuJoCo's ``mj_step`` alone, replaying
  the long run's applied torques with the plant's uncertainty, so it follows the run's path bit
  for bit (checked), timed over the same marginal stretch, in the same process;
- **block only**: the marginal of the summary's ``timing.block_s`` (the compiled block, or the
  Python loop's ticks), what the former figures timed;
- **summary**: how far the summary's own ``wall_time_s`` / ``final_time_s`` of the long run is
  from the whole-loop measurement.

Cases: the built-in ARC with each nominal model (the scenario's default first), compiled and
Python; the compiled loop's floor (a bare compiled PD without a model); a user's controllers
written only through the public protocol (examples/sliding_mode.py): the compiled
`SlidingMode` and the pure-Python `PySlidingMode`. Each case is repeated ``--repeats`` times,
each repeat timing the short run, the long run and bare physics one after the other (this
machine's speed drifts from minute to minute: a slow minute then cannot fall on bare physics
alone); the times are the fastest of the repeats and ``whole/bare`` is their ratio; each
repeat's own ratio is printed after the table's columns, for the spread (a repeat's marginal is
the difference of two noisy times, so it scatters more). Six repeats by default: with three, the
fastest of each still moved by 0.02 of the ratio from call to call within an hour here. Also
printed: ``mj_step`` alone at a constant torque (``mujoco.mj_step(m, d, nstep)``), the former
reference.

Then, for the five-bar (``--five-bar``; ``--five-bar-only`` prints just that): the whole loop
of ``da.run`` on its shipped scenario (computed torque on its Pinocchio-derived model, the
compiled loop), the same marginal, against bare ``mj_step`` replaying the run's own torques on
its plant (the same path, bit for bit, as for the Delta) in the same process; the ratio is
bare / loop, from the fastest of each, as for the Delta.

Usage:
    python scripts/bench_sim.py [--short 2] [--long 12] [--repeats 6] [--cases REGEX]
                                [--five-bar | --five-bar-only] [--five-bar-rate HZ]
                                [--five-bar-long 42]
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path
from typing import Any

import mujoco
import numba
import numpy as np

import delta_arc as da
from delta_arc._jit import compose
from delta_arc.robot import mjcf
from delta_arc.robot.geometry import HOME_DELTA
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


def replay_runner(set_control, step):
    """A compiled loop of the plant's own kernels: each row of ``tau`` held over ``substeps``."""

    def replay(arrays, ints, floats, tau, substeps):  # pragma: no cover - compiled
        for i in range(tau.shape[0]):
            set_control(arrays, ints, floats, tau[i])
            step(arrays, ints, floats, substeps)

    return compose(replay)


def bare_on_path(scenario: da.Scenario, log: da.RunLog, short: float) -> float:
    """Wall seconds of bare physics per simulated second along ``log``'s path (marginal).

    The plant's compiled ``set_control`` and ``step`` (``mj_step`` with the uncertainty before
    each step) replay the run's applied torques from its initial state: the run's own path, bit
    for bit (checked against the logged configuration).
    """
    plant = runner.build_plant(scenario, runner.build_uncertainty(scenario))
    initial = scenario.initial  # the runner's start: [initial], else the keyframe at rest
    if initial.delta:
        q0 = np.array(initial.delta)
    else:
        robot = scenario.mechanism()  # None: the Delta of [geometry], at its home angles
        q0 = np.array(robot.home) if robot is not None else np.full(3, HOME_DELTA)
    plant.reset(q=q0, q_dot=np.array(initial.delta_dot) if initial.delta_dot else None)
    form = plant.compiled()
    if form is None:
        raise SystemExit(f"the {scenario.run.plant} plant has no compiled form to replay")
    substeps = plant.steps_per_period(scenario.run.control_dt)
    tau = np.ascontiguousarray(log["tau_applied"])
    n0, n = int(round(short / scenario.run.control_dt)), len(tau) - 1
    replay = replay_runner(form.set_control, form.step)
    args = (form.arrays, form.ints, form.floats)
    replay(*args, tau[:n0], substeps)
    start = time.perf_counter()
    replay(*args, tau[n0:n], substeps)
    seconds = time.perf_counter() - start
    if not np.array_equal(plant.qpos(), log["qpos"][n]):
        raise SystemExit("bench_sim: the replay left the run's path (not bit for bit)")
    return seconds / ((n - n0) * scenario.run.control_dt)


def constant_torque_steps_per_second(physics_dt: float, seconds: float = 2.0) -> float:
    """``mj_step`` alone, torques held constant (``mujoco.mj_step(m, d, nstep)``), best of 3."""
    model = da.DeltaPlant("distributed").model  # the plant's model, its invweight0 scale applied
    model.opt.timestep = physics_dt
    data = mujoco.MjData(model)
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
    m = measure(scenario, None, short, long, repeats)
    loop_per_s, bare_per_s = m["whole"], m["bare"]
    rs = scenario.run
    print(
        f"\nfive-bar ({scenario.n_actuated} actuated joints), {rs.control_rate_hz:g} Hz control, "
        f"{rs.physics_dt * 1e3:g} ms physics, controller {scenario.controller.kind!r} on "
        f"{scenario.controller.nominal_model!r}, whole loop of da.run ({long:g} s minus "
        f"{short:g} s runs, {repeats} repeats, the fastest of each):"
    )
    print(f"  da.run       {loop_per_s * 1e3:8.2f} ms wall per simulated s")
    print(f"  bare mj_step {bare_per_s * 1e3:8.2f} ms wall per simulated s (the run's torques)")
    spread = ", ".join(f"{r:.3f}" for r in m["ratios"])
    print(f"  whole loop / bare physics = {m['ratio']:.3f} (each repeat's: {spread})")


def timed_run(scenario: da.Scenario, make) -> tuple[float, dict, da.RunLog]:
    controller = make() if make else None
    start = time.perf_counter()
    result = runner.run(scenario, controller=controller, record_qpos=True)
    seconds = time.perf_counter() - start
    if result.summary["diverged"]:
        raise SystemExit(f"diverged: {result.summary['divergence_reason']}")
    return seconds, result.summary, result.log


def measure(base: da.Scenario, make, short: float, long: float, repeats: int) -> dict:
    """The case's whole-loop, block-only and bare-physics figures (wall s per simulated s).

    Each repeat times the short and the long run, then bare physics on the long run's path,
    one right after the other, so that a slow minute of this machine cannot fall on one side
    only. ``ratio`` is bare over whole from the fastest of each (the least disturbed samples);
    ``ratios`` each repeat's own, for the spread.
    """
    timed_run(base.with_overrides({"run.duration": 0.01}), make)  # compiles or loads the loop
    best: dict[float, tuple[float, dict]] = {}
    ratios, bares = [], []
    for _ in range(repeats):
        seconds_of = {}
        for duration in (short, long):
            s = base.with_overrides({"run.duration": duration})
            seconds, summary, log = timed_run(s, make)
            seconds_of[duration] = seconds
            if duration not in best or seconds < best[duration][0]:
                best[duration] = (seconds, summary)
            if duration == long:
                long_log, long_scenario = log, s
        bare = bare_on_path(long_scenario, long_log, short)
        bares.append(bare)
        ratios.append(bare / ((seconds_of[long] - seconds_of[short]) / (long - short)))
    span = long - short
    (t_short, s_short), (t_long, s_long) = best[short], best[long]
    return {
        "whole": (t_long - t_short) / span,
        "block": (s_long["timing"]["block_s"] - s_short["timing"]["block_s"]) / span,
        "summary": s_long["wall_time_s"] / s_long["final_time_s"],
        "bare": min(bares),
        "ratio": min(bares) / ((t_long - t_short) / span),
        "ratios": ratios,
        "loop": s_long["loop"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", type=float, default=2.0, help="the shorter run [s]")
    parser.add_argument("--long", type=float, default=12.0, help="the longer run [s]")
    parser.add_argument("--repeats", type=int, default=6, help="runs per case (fastest kept)")
    parser.add_argument("--cases", default="", help="only the cases whose name matches")
    parser.add_argument("--five-bar", action="store_true", help="also the five-bar's figures")
    parser.add_argument("--five-bar-only", action="store_true", help="only the five-bar's")
    parser.add_argument(
        "--five-bar-rate", type=float, default=None, help="the five-bar's control rate [Hz]"
    )
    parser.add_argument(
        "--five-bar-long",
        type=float,
        default=42.0,
        help="the five-bar's longer run [s] (its loop is ~40 x real time: a 10 s span is noise)",
    )
    args = parser.parse_args()
    if args.five_bar_only:
        five_bar_whole_loop(
            args.repeats, args.short, args.five_bar_long, rate_hz=args.five_bar_rate
        )
        return
    base = da.load_scenario("paper")
    rs = base.run
    geometry = base.robot()
    steps = constant_torque_steps_per_second(rs.physics_dt)
    default = base.controller.nominal_model
    print(
        f"control {rs.control_rate_hz:g} Hz, physics {rs.physics_dt * 1e3:g} ms "
        f"({rs.substeps()} steps per tick), paper scenario, {args.long:g} s minus {args.short:g} s "
        f"runs, default nominal model {default!r}, {args.repeats} repeats (the fastest of each; "
        "then each repeat's whole/bare)"
    )
    print(
        f"mj_step alone at a constant torque: {steps:,.0f} steps/s = "
        f"{steps * rs.physics_dt:.2f} x real time = {rs.substeps() / steps * 1e6:.1f} us per tick\n"
    )
    models = [default] + [m for m in ("lumped", "pinocchio-lumped", "pinocchio-distributed")
                          if m != default]  # fmt: skip
    cases: list[tuple[str, Any, Any]] = []
    for nominal in models:
        for loop in ("compiled", "python"):
            s = base.with_overrides({"controller.nominal_model": nominal, "run.loop": loop})
            cases.append((f"ARC, {nominal}, {loop}", s, None))
    cases.append(("bare PD, no model (loop floor)", base, lambda: NoOp(None)))
    for nominal in ("pinocchio-lumped", "lumped"):
        s = base.with_overrides({"controller.nominal_model": nominal})
        model = runner.build_nominal(s, geometry)
        cases.append((f"user SlidingMode, {nominal}", s, lambda m=model: SlidingMode(m)))
    model = runner.build_nominal(base, geometry)
    cases.append((f"user PySlidingMode, {default}", base, lambda: PySlidingMode(model)))
    header = (
        f"{'case':>38} {'loop':>9} {'us/tick':>8} {'bare us/tick':>12} {'whole/bare':>10}"
        f" {'block/bare':>10} {'realtime':>8} {'summary vs whole':>16}  whole/bare of each repeat"
    )
    print(header)
    tick = rs.control_dt * 1e6
    for name, s, make in cases:
        if not re.search(args.cases, name):
            continue
        f = measure(s, make, args.short, args.long, args.repeats)
        print(
            f"{name:>38} {f['loop']:>9} {f['whole'] * tick:8.1f} {f['bare'] * tick:12.1f}"
            f" {f['ratio']:10.3f} {f['bare'] / f['block']:10.3f}"
            f" {1 / f['whole']:8.2f} {f['summary'] / f['whole'] - 1:+16.1%}"
            f"  {', '.join(f'{r:.3f}' for r in f['ratios'])}"
        )

    if args.five_bar:
        five_bar_whole_loop(
            args.repeats, args.short, args.five_bar_long, rate_hz=args.five_bar_rate
        )


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
