"""Measures acceleration fidelity, loop closure and speed for MuJoCo settings of the Delta plant.

The arms are driven briskly inside the workspace: a stiff joint PD (computed every physics step)
tracks 0.3 rad, 1 Hz sinusoids about the home pose (phase-shifted per arm), and torque steps of
+-0.5 N m switch every 0.25 s on top. Reported per setting: the largest rod-end / anchor distance
over the run, the relative error of MuJoCo's active-joint accelerations against the
hard-constraint closed chain (worst and median over driven states with random torques,
`delta_arc.dynamics.fidelity.measure`), MuJoCo warnings, physics steps per second counting
``mj_step`` alone (one core) and that speed relative to the previous default measured back to
back (the machine is shared: compare the ratio, not the raw figure).

A setting qualifies when it has no warnings, a loop-closure error <= 2e-6 m and a worst
acceleration error <= 5e-4 (half the 1e-3 goal). The timestep, integrator and solver stay the
defaults (the timestep is set by the control rate, README); among the qualifying settings with
them, the one chosen departs least from MuJoCo's own softness: the largest ``body_invweight0``
factor, then the largest solref time constant (valid for timesteps up to half of it), then the
largest damping ratio.

With ``--robot FILE`` the rule is checked on any closed chain instead: for each invweight0
factor and connect impedance of a small grid (the solref time constant the rule's), the worst
and median acceleration error at 50 loop-consistent states (`fidelity.check_model`'s states and
forces), MuJoCo's defaults first and the rule's setting marked.

Usage:
    python scripts/tune_plant.py                     # the full grid (a few minutes)
    python scripts/tune_plant.py --quick             # a few settings
    python scripts/tune_plant.py --variant lumped    # the lumped masses
    python scripts/tune_plant.py --robot models/five_bar.xml   # the rule on another robot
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

from delta_arc.dynamics import fidelity
from delta_arc.dynamics.plants.mujoco import DeltaPlant
from delta_arc.dynamics.uncertainty import Uncertainty
from delta_arc.robot import loading, mjcf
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


#: The settings before the acceleration fidelity was measured (issue 12): the speed baseline.
PREVIOUS = mjcf.PhysicsSettings(solimp=(0.999, 0.9999, 0.001, 0.5, 2.0), invweight_scale=1.0)
MAX_CLOSURE = 2e-6  # [m]
MAX_ACCEL_ERROR = 5e-4  # relative, worst over the sampled states: half the 1e-3 goal


def bare_speed(a: DeltaPlant, b: DeltaPlant, steps: int = 4000, rounds: int = 3) -> tuple:
    """mj_step steps/s of two plants, alternated back to back (best of ``rounds``).

    Each plant runs ``steps`` steps with a constant torque in bursts of 0.1 s from its home pose
    (longer bursts leave the workspace and blow up at the larger timesteps).
    """
    best = [0.0, 0.0]
    for _ in range(rounds):
        for k, plant in enumerate((a, b)):
            burst = max(1, int(round(0.1 / plant.physics_dt)))
            spent, done = 0.0, 0
            while done < steps:
                n = min(burst, steps - done)
                plant.reset()
                plant.set_torque([0.3, -0.2, 0.1])
                t0 = time.perf_counter()
                mujoco.mj_step(plant.model, plant.data, n)
                spent += time.perf_counter() - t0
                done += n
            best[k] = max(best[k], steps / spent)
    return best[0], best[1]


def _same_stepping(a: mjcf.PhysicsSettings, b: mjcf.PhysicsSettings) -> bool:
    return (a.timestep, a.integrator, a.solver) == (b.timestep, b.integrator, b.solver)


def settings_grid(quick: bool) -> list[mjcf.PhysicsSettings]:
    base = mjcf.PhysicsSettings()
    grid = [PREVIOUS]
    for scale in (1.0, 0.3, 0.1, 0.03, 0.01):
        grid.append(replace(base, invweight_scale=scale))
        grid.append(replace(PREVIOUS, invweight_scale=scale))
    timesteps = (0.000125,) if quick else (0.000125, 0.00025, 0.0005, 0.001)
    solimps = (
        (0.9, 0.95, 0.001, 0.5, 2.0),
        (0.99, 0.999, 0.001, 0.5, 2.0),
        PREVIOUS.solimp,
        base.solimp,
    )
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


#: MuJoCo's own connect defaults (what a file without solref / solimp gets).
MUJOCO_DEFAULT = ((0.02, 1.0), (0.9, 0.95, 0.001, 0.5, 2.0), 1.0)


def robot_grid() -> list[tuple]:
    """(solref, solimp, invweight0 factor) settings of `tune_robot`, MuJoCo's defaults first."""
    grid = [MUJOCO_DEFAULT]
    for solimp in ((0.99, 0.999, 0.001, 0.5, 2.0), loading.DEFAULT_SOLIMP):
        for scale in (1.0, 0.3, 0.1, 0.03):
            grid.append((loading.DEFAULT_SOLREF, solimp, scale))
    return grid


def tune_robot(path: str, samples: int) -> None:
    """Prints the acceleration error of each `robot_grid` setting on the robot at ``path``."""
    from delta_arc.robot import Robot

    robot = Robot.from_mjcf(path)
    states = fidelity.loop_consistent_states(robot, samples)
    rule = (loading.DEFAULT_SOLREF, loading.DEFAULT_SOLIMP, loading.DEFAULT_INVWEIGHT_SCALE)
    print(f"{path}: {len(robot.loops)} loop(s), mobility {robot.mobility}, {samples} states")
    print(f"{'solref':>14} {'solimp (d0,dmax)':>17} {'invw0 x':>7} {'worst':>9} {'median':>9}")
    for solref, solimp, scale in robot_grid():
        model = loading.compile_model(path)
        loading.set_connect_settings(model, solref, solimp, scale)
        errors = fidelity.acceleration_errors(robot, model, states)
        mark = (
            "  <- the rule (delta_arc's tuned settings)" if (solref, solimp, scale) == rule else ""
        )
        mark = "  <- MuJoCo's defaults" if (solref, solimp, scale) == MUJOCO_DEFAULT else mark
        print(
            f"{f'({solref[0]:g}, {solref[1]:g})':>14} {f'({solimp[0]:g}, {solimp[1]:g})':>17}"
            f" {scale:7g} {errors.max():9.2e} {np.median(errors):9.2e}{mark}",
            flush=True,
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a few settings only")
    parser.add_argument("--duration", type=float, default=3.0, help="simulated seconds per run")
    parser.add_argument("--variant", default="distributed", choices=mjcf.VARIANTS)
    parser.add_argument("--samples", type=int, default=40, help="states for the accel. error")
    parser.add_argument("--robot", metavar="FILE.xml", help="check the rule on this MJCF instead")
    args = parser.parse_args()
    if args.robot:
        tune_robot(args.robot, max(args.samples, 50))
        return
    print(f"variant: {args.variant}; speed baseline: the previous default {PREVIOUS}")
    print(
        f"{'dt [ms]':>7} {'integrator':>12} {'solver':>7} {'solref':>14} {'solimp (d0,dmax)':>17}"
        f" {'invw0 x':>7} {'max closure [m]':>16} {'acc err worst':>13} {'median':>9}"
        f" {'|e| t>0.5s':>10} {'steps/s':>8} {'vs prev':>7} warnings"
    )
    qualifying = []
    default = mjcf.PhysicsSettings()
    with tempfile.TemporaryDirectory() as tmp:
        previous_path = Path(tmp) / "previous.xml"
        previous_path.write_text(mjcf.robot_xml(variant=args.variant, physics=PREVIOUS))
        previous = DeltaPlant(args.variant, uncertainty=Uncertainty.off(), path=previous_path)
        for settings in settings_grid(args.quick):
            path = Path(tmp) / "delta.xml"
            path.write_text(mjcf.robot_xml(variant=args.variant, physics=settings))
            plant = DeltaPlant(args.variant, uncertainty=Uncertainty.off(), path=path)
            r = drive(plant, args.duration)
            fid = fidelity.measure(args.variant, samples=args.samples, path=path)
            fast, slow = bare_speed(plant, previous)
            solref = f"({settings.solref[0]:g}, {settings.solref[1]:g})"
            solimp = f"({settings.solimp[0]:g}, {settings.solimp[1]:g})"
            print(
                f"{settings.timestep * 1e3:7.3f} {settings.integrator:>12} {settings.solver:>7}"
                f" {solref:>14} {solimp:>17} {settings.invweight_scale:7g}"
                f" {r['closure']:16.2e} {fid.worst:13.2e} {fid.median:9.2e}"
                f" {r.get('tracking', 0):10.3f} {r['steps_per_s']:8.0f} {fast / slow:7.2f}"
                f" {r['warnings'] or '-'}",
                flush=True,
            )
            ok = not r["warnings"] and r["closure"] <= MAX_CLOSURE
            if ok and fid.worst <= MAX_ACCEL_ERROR and _same_stepping(settings, default):
                qualifying.append(settings)
    if qualifying:
        chosen = max(qualifying, key=lambda s: (s.invweight_scale, s.solref[0], s.solref[1]))
        print(
            "\nchosen (default stepping; largest invweight0 factor, solref time constant,"
            f" damping ratio): {chosen}"
        )
    else:
        print("\nno setting meets both the closure and the acceleration-error limits")


if __name__ == "__main__":
    main()
