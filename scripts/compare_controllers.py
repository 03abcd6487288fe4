"""The paper scenario (10 s) with ARC, C1 + C2, PD and the sliding-mode example, side by side.

Also the paper scenario's ARC with each nominal model, to show what the Pinocchio-derived
default changes against the closed form. Prints one table row per run: tracking after 1 s,
peak torque, max rho_hat, divergence; metrics only (no timing), so the output is reproducible.

Usage:
    python scripts/compare_controllers.py [--duration 10]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import delta_arc as da

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SLIDING_MODE = f"{EXAMPLES / 'sliding_mode.py'}:SlidingMode"

METRICS = (
    ("rms_joint_error_rad_after_1s", "rms r after 1 s [rad]"),
    ("max_joint_error_rad_after_1s", "max abs r after 1 s [rad]"),
    ("max_cartesian_error_m_after_1s", "max Cartesian error after 1 s [m]"),
    ("max_abs_torque_nm", "peak abs tau [N m]"),
    ("max_rho_hat", "max rho_hat"),
)


def row(name: str, summary: dict) -> str:
    cells = []
    for key, _ in METRICS:
        value = summary.get(key)
        cells.append("-" if value is None or value != value else f"{value:.4g}")
    fate = f"diverged at {summary['diverged_at_s']:.2f} s" if summary["diverged"] else "tracks"
    return f"| {name} | " + " | ".join(cells) + f" | {fate} |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0)
    args = parser.parse_args()
    base = da.load_scenario("paper").with_overrides({"run.duration": args.duration})
    print(f"paper scenario, {args.duration:g} s, nominal model {base.controller.nominal_model}\n")
    print("| controller | " + " | ".join(label for _, label in METRICS) + " | outcome |")
    print("|---|" + "---:|" * len(METRICS) + "---|")
    cases = {
        "ARC (gamma_opt 6.78)": {},
        "C1 + C2 (nominal)": {"controller.kind": "nominal"},
        "PD + gravity": {"controller.kind": "pd"},
        "sliding mode (example, k = 12, phi = 0.2)": {"controller.kind": SLIDING_MODE},
    }
    for name, overrides in cases.items():
        print(row(name, da.run(base.with_overrides(overrides), record_qpos=False).summary))
    print("\nARC with each nominal model (what the default changes):\n")
    print("| nominal model | " + " | ".join(label for _, label in METRICS) + " | outcome |")
    print("|---|" + "---:|" * len(METRICS) + "---|")
    results = {}
    for model in ("pinocchio-lumped", "lumped", "pinocchio-distributed"):
        s = base.with_overrides({"controller.nominal_model": model})
        results[model] = da.run(s, record_qpos=False)
        print(row(model, results[model].summary))
    a, b = results["pinocchio-lumped"].log, results["lumped"].log
    gap = abs(a["delta"] - b["delta"]).max()
    tau = abs(a["tau"] - b["tau"]).max()
    print(f"\npinocchio-lumped vs lumped over the run: max |delta| gap {gap:.2g} rad, "
          f"max |tau| gap {tau:.2g} N m")  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
