"""Cost of the controller in MuJoCo's control callback, per physics step, against bare mj_step.

On the paper scenario (its plant, 8 kHz physics, ARC at 4 kHz with the Pinocchio twin, the
uncertainty), in one process on one core, best of ``--repeats``:

- bare ``mujoco.mj_step(m, d)`` in a Python loop, no callback (what a user's loop costs alone);
- the same loop with `delta_arc.ControlCallback` installed: the compiled ARC as a numba
  ``cfunc`` (the control tick every second step, the uncertainty every step);
- the same with a Python controller wrapping the same ARC (the Python callback);
- bare ``mujoco.mj_step(m, d, nstep)`` (the loop in C) and with the cfunc installed;
- the runner's compiled loop on the same scenario (``delta_arc.run``), per physics step.

Prints microseconds per physics step and the ratio to bare ``mj_step``. The machine may be
shared: compare figures of one run only.

Usage:
    python scripts/bench_callback.py [--seconds 1] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

import mujoco

import delta_arc as da


class PythonARC(da.Controller):
    """The scenario's ARC called from Python (no compiled form): the Python callback."""

    name = "python_arc"

    def __init__(self, arc: da.Controller) -> None:
        super().__init__(arc.model)
        self.arc = arc

    def reset(self) -> None:
        """Resets the wrapped ARC."""
        super().reset()
        self.arc.reset()

    def compute(self, observation, dt):
        """The wrapped ARC's torque."""
        return self.arc.step(observation, dt)


def per_step(cb: da.ControlCallback | None, m, d, steps: int, nstep: bool, repeats: int) -> float:
    """Best microseconds per physics step of a loop of ``steps`` steps."""
    best = float("inf")
    for _ in range(repeats):
        if cb is not None:
            cb.reset()
        t0 = time.perf_counter()
        if cb is not None:
            cb.install()
        if nstep:
            mujoco.mj_step(m, d, nstep=steps)
        else:
            for _ in range(steps):
                mujoco.mj_step(m, d)
        if cb is not None:
            cb.uninstall()
        best = min(best, time.perf_counter() - t0)
        if cb is not None and cb.divergence is not None:
            raise SystemExit(f"the run diverged: {cb.divergence}")
    return best / steps * 1e6


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0, help="simulated seconds per case")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    scenario = da.load_scenario("paper").with_overrides({"run.duration": args.seconds})

    compiled = da.ControlCallback.from_scenario(scenario)
    m, d = compiled.model, compiled.data
    steps = int(round(args.seconds / m.opt.timestep))
    python = da.ControlCallback.from_scenario(scenario, controller=PythonARC(compiled.controller))
    pm, pd = python.model, python.data

    rows = []
    compiled.reset()
    bare = per_step(None, m, d, steps, False, args.repeats)
    rows.append(("bare mj_step(m, d), Python loop", bare, bare))
    rows.append(("+ ControlCallback, compiled ARC (cfunc)",
                 per_step(compiled, m, d, steps, False, args.repeats), bare))  # fmt: skip
    rows.append(("+ ControlCallback, Python ARC (Python callback)",
                 per_step(python, pm, pd, steps, False, args.repeats), bare))  # fmt: skip
    compiled.reset()
    bare_c = per_step(None, m, d, steps, True, args.repeats)
    rows.append(("bare mj_step(m, d, nstep), loop in C", bare_c, bare_c))
    rows.append(("+ ControlCallback, compiled ARC (cfunc), nstep",
                 per_step(compiled, m, d, steps, True, args.repeats), bare_c))  # fmt: skip
    da.run(scenario, record_qpos=False)  # compiled (or loaded) before timing
    wall = min(
        da.run(scenario, record_qpos=False).summary["wall_time_s"] for _ in range(args.repeats)
    )
    rows.append(("delta_arc.run, compiled loop (for comparison)", wall / steps * 1e6, bare_c))

    print(f"paper scenario, {args.seconds:g} s = {steps} physics steps "
          f"({1 / m.opt.timestep:g} Hz), control at {compiled.rate_hz:g} Hz")  # fmt: skip
    for name, us, base in rows:  # each against the bare loop of its kind
        print(f"{name:50s} {us:8.2f} us/step  {us / base:5.2f} x its bare mj_step")


if __name__ == "__main__":
    main()
