"""The README's rows for the robots other than the Delta: each shipped scenario, two controllers.

Prints, for the five-bar's and the Stewart platform's shipped scenarios (computed torque C1 + C2
on the Pinocchio-derived model, and PD + gravity), the tracking after 1 s (rad for the
five-bar's hinges, m for the Stewart's legs), the peak torque (or force) and the largest
loop-closure gap of the MuJoCo plant, all from ``da.run`` in the compiled loop.

Usage:
    python scripts/robot_results.py
"""

from __future__ import annotations

import delta_arc as da

CASES = (
    ("five_bar", "computed torque (C1 + C2)", {}),
    ("five_bar", "PD + gravity", {"controller.kind": "pd", "controller.kp": 5.0,
                                  "controller.kd": 0.2}),
    ("stewart", "computed torque (C1 + C2)", {}),
    ("stewart", "PD + gravity", {"controller.kind": "pd", "controller.kp": 3000.0,
                                 "controller.kd": 100.0}),
)  # fmt: skip


def main() -> None:
    print(
        "| robot (scenario) | n | controller | max abs r after 1 s [rad or m] | max Cartesian "
        "error after 1 s [m] | peak torque [N m or N] | max loop gap [m] | loop |"
    )
    print("|---|---:|---|---:|---:|---:|---:|---|")
    for name, label, overrides in CASES:
        scenario = da.load_scenario(name).with_overrides(overrides)
        s = da.run(scenario, keep_log=False).summary
        if s["diverged"]:
            raise SystemExit(f"{name} {label}: diverged: {s['divergence_reason']}")
        print(
            f"| {s['robot']} (`{name}`) | {scenario.n_actuated} | {label} | "
            f"{s['max_joint_error_rad_after_1s']:.2e} | "
            f"{s['max_cartesian_error_m_after_1s']:.2e} | "
            f"{s['max_abs_torque_nm']:.3f} | {s['max_loop_closure_error_m']:.1e} | {s['loop']} |"
        )


if __name__ == "__main__":
    main()
