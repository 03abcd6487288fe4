"""The Python API end to end: the paper scenario with a controller of your own.

Runs the paper's scenario (section 5.2) with the sliding-mode controller of
``examples/sliding_mode.py`` beside the built-in ARC, prints their metrics and writes the usual
artefacts (summary.json, log.npz, figures, run.rrd, video.mp4) of the sliding-mode run::

    python examples/own_controller.py --out runs/own --duration 10
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # for sliding_mode.py beside this file

from sliding_mode import SlidingMode  # noqa: E402

import delta_arc as da  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """Runs both controllers, prints their metrics, writes the sliding-mode run's artefacts."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/own", help="output directory of the run")
    parser.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    parser.add_argument("--no-video", action="store_true", help="skip video.mp4")
    args = parser.parse_args(argv)

    # 1. A scenario: the shipped paper scenario, with overrides in "section.key" form.
    scenario = da.load_scenario("paper").with_overrides({"run.duration": args.duration})

    # 2. The components: the robot, the nominal model the controller believes in, a controller.
    geometry = scenario.robot()
    model = da.PinocchioNominal("lumped", geometry=geometry)
    controller = SlidingMode(model, lam=5.0, k=12.0, phi=0.2)

    # 3. Run it beside the built-in ARC of the same scenario.
    arc = da.run(scenario)
    smc = da.run(scenario, controller=controller)
    for name, result in (("ARC", arc), ("sliding mode", smc)):
        s = result.summary
        print(
            f"{name:>13}: loop {s['loop']},"
            f" rms |r| after 1 s {s['rms_joint_error_rad_after_1s']:.4f} rad,"
            f" max |r| after 1 s {s['max_joint_error_rad_after_1s']:.4f} rad,"
            f" peak torque {s['max_abs_torque_nm']:.1f} N m, {s['realtime_factor']:.1f} x real time"
        )

    # 4. The usual artefacts of the sliding-mode run.
    outputs = da.Outputs(video=not args.no_video)
    result, written = da.simulate_to_directory(
        scenario, args.out, outputs, controller=SlidingMode(model), overwrite=True
    )
    for name, path in written.items():
        print(f"  {name:>8}: {path}")
    return 3 if result.divergence is not None else 0


if __name__ == "__main__":
    raise SystemExit(main())
