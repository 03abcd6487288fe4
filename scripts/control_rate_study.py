"""Finds the lowest control rate at which the paper scenario tracks as well as the ode reference.

The ARC design is continuous-time and stiff (gamma Gamma^2 / M reaches ~1e3-1e4 1/s), so a
sampled controller needs a high rate. For each control rate this runs the paper scenario (10 s)
on the MuJoCo plants (distributed and lumped masses) and on the ``ode`` plant (the paper's
lumped equations, same controller, same zero-order hold), and compares
``max_joint_error_rad_after_1s`` with the ode plant at the highest rate (the near-continuous
reference). Prints a markdown table for the README.

Usage:
    python scripts/control_rate_study.py [--duration 10] [--rates 2000,2500,...] [--no-ode]
        [--no-lumped] [--json rows.json]
"""

from __future__ import annotations

import argparse
import json
import math

from delta_arc.sim import runner
from delta_arc.sim import scenario as sc

DEFAULT_RATES = (1000.0, 2000.0, 2500.0, 3000.0, 10000.0 / 3.0, 4000.0, 5000.0, 8000.0, 10000.0)


#: Physics steps no longer than the default scenario's (0.125 ms), so rates compare alike.
MAX_PHYSICS_DT = 0.000125


def physics_dt_for(rate: float) -> float:
    """The largest physics step <= MAX_PHYSICS_DT that divides the control period."""
    period = 1.0 / rate
    for k in range(1, 1000):
        dt = period / k
        if dt <= MAX_PHYSICS_DT * (1 + 1e-9):
            return dt
    raise ValueError(rate)


def one(base: sc.Scenario, plant: str, rate: float) -> dict:
    s = base.with_overrides(
        {"run.plant": plant, "run.control_rate_hz": rate, "run.physics_dt": physics_dt_for(rate)}
    )
    return runner.run(s, record_qpos=False).summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--rates", default=",".join(f"{r:.10g}" for r in DEFAULT_RATES))
    parser.add_argument("--no-ode", action="store_true", help="skip the ode plant at each rate")
    parser.add_argument("--no-lumped", action="store_true", help="skip the mujoco-lumped plant")
    parser.add_argument("--json", help="also write the rows to this file")
    args = parser.parse_args()
    rates = sorted(float(r) for r in args.rates.split(","))
    base = sc.load("paper").with_overrides({"run.duration": args.duration})
    reference = one(base, "ode", rates[-1])
    ref_err = reference["max_joint_error_rad_after_1s"]
    print(f"reference: ode plant at {rates[-1]:g} Hz, max |r| after 1 s = {ref_err:.5f} rad\n")
    print(
        "| control rate [Hz] | physics dt [ms] | MuJoCo max abs r after 1 s [rad] | vs reference |"
        " mujoco-lumped max abs r after 1 s [rad] | vs reference | ode at this rate [rad] |"
        " MuJoCo realtime factor | note |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    rows = []

    def cell(summary: dict | None) -> tuple[str, str]:
        if summary is None:
            return "-", "-"
        if summary["diverged"]:
            return f"diverged at {summary['diverged_at_s']:.3f} s", "-"
        err = summary["max_joint_error_rad_after_1s"]
        return f"{err:.5f}", f"{err / ref_err - 1.0:+.1%}"

    for rate in rates:
        m = one(base, "mujoco", rate)
        lumped = None if args.no_lumped else one(base, "mujoco-lumped", rate)
        o = None if args.no_ode else (reference if rate == rates[-1] else one(base, "ode", rate))
        err = m["max_joint_error_rad_after_1s"]
        ratio = err / ref_err - 1.0 if math.isfinite(err) else math.nan
        tracking = [x for x in (m, lumped) if x is not None and not x["diverged"]]
        note = "diverged" if len(tracking) < 1 + (lumped is not None) else ""
        if not note and abs(ratio) <= 0.10:
            note = "within 10 %"
        err_text, ratio_text = cell(m)
        lumped_text, lumped_ratio = cell(lumped)
        ode_err = cell(o)[0]
        print(
            f"| {rate:g} | {physics_dt_for(rate) * 1e3:.4g} | {err_text} | {ratio_text} |"
            f" {lumped_text} | {lumped_ratio} | {ode_err} | {m['realtime_factor']:.2f} |"
            f" {note} |",
            flush=True,
        )
        rows.append({"rate_hz": rate, "mujoco": m, "mujoco_lumped": lumped, "ode": o})
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"reference": reference, "rows": rows}, f, indent=1, default=str)


if __name__ == "__main__":
    main()
