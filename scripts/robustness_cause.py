"""Why the ARC loses track with realistic sensing: the encoder through the finite difference.

Runs the paper scenario (3 s, the robustness study's criterion: no divergence and max |r| after
1 s within 2 x the ideal value + 0.005 rad) for the ARC at one gamma, and prints, per case, the
error and whether it tracks:

- one tick of sensing delay alone (exact rates), at each control rate given: the delay margin
  is a time, and one tick is 1 / rate;
- a 17-bit encoder with finite-difference rates, no delay: the rate estimate then moves in
  steps of 2 pi / 2^17 x rate (0.38 rad/s at 8 kHz);
- the same encoder with the rates measured exactly (the quantisation alone);
- the study's realistic sensing (17 bit, finite difference, one tick) at a lower gamma.

Usage:
    python scripts/robustness_cause.py [--gamma 6.78] [--rates 4000,8000] [--low-gamma 0.5]

Any control rate works (``--rates 4000,4444.444,5000,8000``): the physics step is the study's
at that rate (`delta_arc.studies.robustness.rate_overrides`).
"""

from __future__ import annotations

import argparse
import math

from delta_arc.sim import runner
from delta_arc.sim import scenario as sc
from delta_arc.studies.robustness import RobustnessSettings, rate_overrides

ENCODER = {"sensing.encoder_counts_per_rev": 2**17}
FD = {"sensing.velocity": "finite_difference"}


def max_error(overrides: dict) -> float:
    """The largest |r| after 1 s of the paper scenario with these overrides (inf if it diverged)."""
    s = sc.load("paper").with_overrides({"run.duration": 3.0, **overrides})
    summary = runner.run(s).summary
    return math.inf if summary["diverged"] else float(summary["max_joint_error_rad_after_1s"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--gamma", type=float, default=6.78)
    parser.add_argument("--rates", default="4000,8000", help="control rates [Hz], comma-separated")
    parser.add_argument("--low-gamma", type=float, default=0.5)
    args = parser.parse_args()
    criterion = RobustnessSettings()
    rates = [float(r) for r in args.rates.split(",")]

    physics_rate = 1.0 / sc.load("paper").run.physics_dt

    def report(label: str, gamma: float, overrides: dict) -> None:
        # the study's physics step at each rate: the period in whole steps of at most 0.125 ms
        rate = rate_overrides(overrides.pop("rate", 4000.0), physics_rate)
        base = {"controller.gamma": gamma, **rate}
        ideal = max_error(base)
        error = max_error({**base, **overrides})
        bound = criterion.error_factor * ideal + criterion.error_floor
        verdict = "tracks" if error <= bound else "fails"
        print(
            f"gamma {gamma:g}, {base['run.control_rate_hz']:g} Hz, {label}: max|r| after 1 s "
            f"{error:.4g} rad (ideal {ideal:.4g}, bound {bound:.4g}): {verdict}",
            flush=True,
        )

    for rate in rates:
        report(f"1 tick delay ({1e3 / rate:.3g} ms), exact rates", args.gamma,
               {"rate": rate, "sensing.delay_ticks": 1})  # fmt: skip
    top = max(rates)
    step = 2 * math.pi / 2**17 * top
    report(f"17-bit encoder, finite-difference rates (steps of {step:.3g} rad/s), no delay",
           args.gamma, {"rate": top, **ENCODER, **FD})  # fmt: skip
    report("17-bit encoder, exact rates, no delay", args.gamma, {"rate": top, **ENCODER})
    report("17 bit, finite difference, 1 tick", args.low_gamma,
           {"rate": top, **ENCODER, **FD, "sensing.delay_ticks": 1})  # fmt: skip


if __name__ == "__main__":
    main()
