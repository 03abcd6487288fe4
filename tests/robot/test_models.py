"""The shipped robots other than the Delta: each loads, closes its loops and steps cleanly."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from delta_arc.dynamics.nominal import PinocchioNominal
from delta_arc.robot import Robot, loading

MODELS = Path(__file__).resolve().parents[2] / "models"
#: robot file -> (scene file, number of actuated joints, end-effector position at home [m])
SHIPPED = {
    "five_bar.xml": ("five_bar_scene.xml", 2, (0.0, 0.0, -0.17)),
    "stewart.xml": ("stewart_scene.xml", 6, (0.0, 0.0, 0.25)),
}


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_robot_loads_with_its_mobility_and_home_pose(name):
    scene, n, home = SHIPPED[name]
    robot = Robot.from_mjcf(MODELS / name, end_effector="end_effector")
    assert robot.n_actuated == n == robot.mobility
    np.testing.assert_allclose(robot.fk(robot.home), home, atol=1e-6)
    in_scene = Robot.from_mjcf(MODELS / scene, end_effector="end_effector")
    np.testing.assert_allclose(in_scene.fk(in_scene.home), robot.fk(robot.home), atol=1e-12)


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_scene_steps_one_second_held_at_home_without_warnings(name):
    """Menagerie's test: the tuned scene steps 1 s under a PD + gravity hold, no warnings."""
    scene, _, _ = SHIPPED[name]
    robot = Robot.from_mjcf(MODELS / scene)
    nominal = PinocchioNominal(robot)
    hold = nominal.gravity(robot.home)
    inertia = np.diag(nominal.mass_matrix(robot.home))
    model = loading.load_model(MODELS / scene, "tuned")
    data = mujoco.MjData(model)
    data.qpos[:] = robot.home_qpos
    rng = np.random.default_rng(0)
    q, qd = robot.qpos_adr, robot.dof_adr
    omega = 2 * np.pi * 10.0  # a 10 Hz, critically damped hold per joint
    kp, kd = inertia * omega**2, 2.0 * inertia * omega
    kick = 0.1 * np.abs(hold).max()
    for k in range(int(round(1.0 / model.opt.timestep))):
        if k % 50 == 0:
            noise = rng.uniform(-kick, kick, robot.n_actuated)
        data.ctrl[:] = hold + noise + kp * (robot.home - data.qpos[q]) - kd * data.qvel[qd]
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning), [w.number for w in data.warning]
    assert np.all(np.isfinite(data.qpos))
    # Measured: loop gaps 3e-11 m (five-bar) and 2e-10 m (Stewart) at the end; the hold keeps
    # the actuated joints within 1e-3 rad and 3e-5 m of home.
    assert np.abs(robot.closure_residual(data.qpos)).max() < 1e-8
    assert np.abs(data.qpos[q] - robot.home).max() < 5e-3
