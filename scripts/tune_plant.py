"""Measures loop-closure error and physics speed for MuJoCo solver settings of the Delta plant.

The arms are driven briskly inside the workspace: a stiff joint PD (computed every physics step)
tracks 0.3 rad, 1 Hz sinusoids about the home pose (phase-shifted per arm), and torque steps of
+-0.5 N m switch every 0.25 s on top. Reported per setting: the largest rod-end / anchor distance
over the run, MuJoCo warnings, and physics steps per second counting ``mj_step`` alone (one core).

Usage:
    python scripts/tune_plant.py            # the full grid (about a minute)
    python scripts/tune_plant.py --quick    # a few settings
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np

from delta_arc.dynamics.plant import DeltaPlant
from delta_arc.dynamics.uncertainty import Uncertainty
from delta_arc.robot import mjcf
from delta_arc.robot.geometry import HOME_DELTA

KP, KD = 60.0, 2.0  # [N m/rad], [N m s/rad]: stiff for this 0.01 kg m^2 arm
AMPLITUDE, FREQUENCY = 0.3, 1.0  # [rad], [Hz]


def drive(plant: DeltaPlant, duration: float) -> dict:
    """Runs the PD + torque-step drive; returns closure error, warnings and mj_step speed."""
    m, d = plant.model, plant.data
    plant.reset()
    n = int(round(duration / plant.physics_dt))
    phases = np.array([0.0, 2 * math.pi / 3, 4 * math.pi / 3])
    worst = 0.0
    worst_track = 0.0
    step_time = 0.0
    w = 2 * math.pi * FREQUENCY
    for k in range(n):
        t = d.time
        target = HOME_DELTA + AMPLITUDE * np.sin(w * t + phases)
        target_rate = AMPLITUDE * w * np.cos(w * t + phases)
        steps = 0.5 * np.sign(np.sin(2 * math.pi * 2.0 * t + phases))
        tau = KP * (target - plant.delta) + KD * (target_rate - plant.delta_dot) + steps
        plant.set_torque(tau)
        plant._apply_uncertainty()
        t0 = time.perf_counter()
        mujoco.mj_step(m, d)
        step_time += time.perf_counter() - t0
        if k % 10 == 0:
            worst = max(worst, plant.loop_closure_error())
            if t > 0.5:  # past the start-up step (the sinusoids start off the home pose)
                worst_track = max(worst_track, float(np.max(np.abs(target - plant.delta))))
        if not plant.is_finite():
            return {"closure": math.inf, "warnings": {"diverged": 1}, "steps_per_s": 0.0}
    return {
        "closure": worst,
        "tracking": worst_track,
        "warnings": plant.warnings(),
        "steps_per_s": n / step_time,
    }


def settings_grid(quick: bool) -> list[mjcf.PhysicsSettings]:
    base = mjcf.PhysicsSettings()
    grid = []
    timesteps = (0.000125,) if quick else (0.000125, 0.00025, 0.0005, 0.001)
    solimps = ((0.9, 0.95, 0.001, 0.5, 2.0), (0.99, 0.999, 0.001, 0.5, 2.0), base.solimp)
    for dt in timesteps:
        # MuJoCo clamps the time constant to >= 2 timesteps: 2 dt is the stiffest available.
        for timeconst in (0.02, 0.005, max(2 * dt, 0.001), 2 * dt):
            for dampratio in (1.0, 0.7):
                for solimp in solimps:
                    solref = (timeconst, dampratio)
                    grid.append(replace(base, timestep=dt, solref=solref, solimp=solimp))
    if not quick:
        for integrator in ("Euler", "RK4"):
            grid.append(replace(base, integrator=integrator))
        for solver in ("CG", "PGS"):
            grid.append(replace(base, solver=solver))
    unique = []
    for s in grid:
        if s not in unique:
            unique.append(s)
    return unique


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a few settings only")
    parser.add_argument("--duration", type=float, default=3.0, help="simulated seconds per run")
    parser.add_argument("--variant", default="distributed", choices=mjcf.VARIANTS)
    args = parser.parse_args()
    print(
        f"{'dt [ms]':>7} {'integrator':>12} {'solver':>7} {'solref':>14} {'solimp (d0,dmax)':>17}"
        f" {'max closure [m]':>16} {'|e| t>0.5s':>13} {'steps/s':>9} warnings"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for settings in settings_grid(args.quick):
            path = Path(tmp) / "delta.xml"
            path.write_text(mjcf.robot_xml(variant=args.variant, physics=settings))
            plant = DeltaPlant(args.variant, uncertainty=Uncertainty.off(), path=path)
            r = drive(plant, args.duration)
            solref = f"({settings.solref[0]:g}, {settings.solref[1]:g})"
            solimp = f"({settings.solimp[0]:g}, {settings.solimp[1]:g})"
            print(
                f"{settings.timestep * 1e3:7.3f} {settings.integrator:>12} {settings.solver:>7}"
                f" {solref:>14} {solimp:>17} {r['closure']:16.2e} {r.get('tracking', 0):13.3f}"
                f" {r['steps_per_s']:9.0f} {r['warnings'] or '-'}",
                flush=True,
            )


if __name__ == "__main__":
    main()
