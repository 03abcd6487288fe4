"""MuJoCo's soft closed chain against the rigid one: accelerations, and whole runs."""

from __future__ import annotations

import numpy as np
import pytest

from delta_arc.dynamics import fidelity
from delta_arc.dynamics.plants.ode import OdePlant
from delta_arc.errors import ConfigError
from delta_arc.robot import mjcf
from delta_arc.sim import runner
from delta_arc.sim import scenario as sc
from delta_arc.sim.scenario import ODE_MODELS


@pytest.fixture(scope="module", params=mjcf.VARIANTS)
def fidelity_result(request):
    return fidelity.measure(request.param, samples=40)


def test_mujoco_accelerations_match_the_hard_constraint_closed_chain(fidelity_result):
    # Relative 2-norm error of the active-joint accelerations at driven states with random
    # torques; measured (200 states, python -m delta_arc.dynamics.fidelity) 4.9e-4 / 1.6e-4
    # distributed, 5.2e-4 / 1.5e-4 lumped (before the fix: 4.6e-2 / 1.6e-2 and 1.4 / 0.40).
    assert fidelity_result.worst < 1e-3
    assert fidelity_result.median < 3e-4
    assert np.max(fidelity_result.mujoco_vs_reduced) < 1e-3


def test_both_rigid_references_agree(fidelity_result):
    # MuJoCo's own M, bias and connect Jacobians in a KKT solve vs the Pinocchio reduction at
    # (delta, delta_dot): apart only by the plant's ~1e-6 m loop drift; measured 1.8e-5 worst.
    assert np.max(fidelity_result.kkt_vs_reduced) < 5e-5


def test_the_fix_keeps_the_loops_closed(fidelity_result):
    assert fidelity_result.max_closure < 3e-6  # measured 1.2e-6 m under the brisk drive


def test_ode_plant_integrates_every_reduced_model():
    s = sc.load("paper").with_overrides({"run.duration": 0.05, "run.plant": "ode"})
    logs = {
        name: runner.run(s.with_overrides({"run.ode_model": name}), record_qpos=False).log
        for name in ODE_MODELS
    }
    # Pinocchio on the lumped MJCF is Appendix A (to 4e-7 in M, C, G): the same trajectory.
    np.testing.assert_allclose(
        logs["pinocchio-lumped"]["delta"], logs["lumped"]["delta"], atol=1e-8
    )
    # The distributed rods' inertia is a different plant.
    gap = np.abs(logs["pinocchio-distributed"]["delta"] - logs["lumped"]["delta"]).max()
    assert gap > 1e-4


def test_unknown_ode_model_is_refused_with_the_valid_ones():
    with pytest.raises(ConfigError) as err:
        OdePlant(model="rigid")
    message = str(err.value)
    assert "\n" not in message and "'rigid'" in message
    assert all(repr(name) in message for name in ODE_MODELS)
    with pytest.raises(ConfigError, match="run.ode_model='rigid'"):
        sc.load("paper").with_overrides({"run.ode_model": "rigid"})


@pytest.mark.parametrize("variant", mjcf.VARIANTS)
def test_mujoco_plant_tracks_its_rigid_counterpart(variant):
    # Paper scenario (uncertainty on), MuJoCo vs ode(Pinocchio reduction of the same MJCF).
    # The late window starts at 0.7 s: the gap still shrinks there (1.2 s runs measured 7.3e-6
    # rad from 1 s on), so the same bounds are met with less margin than later, at 2/3 of the
    # cost (the ode plant is ~12 ms of CPU per simulated ms).
    a = fidelity.plant_agreement(variant, duration=0.8, late=0.7)
    # First 50 ms (r from 0.44 rad, torques to ~25 N m): measured 6.0e-2 / 3.3e-2 N m
    # (distributed / lumped; 0.19 / 4.6 before the fix). The joint gap, 1.2e-4 rad, is MuJoCo's
    # first-order integrator (dt/2 x 2 rad/s; it halves with the physics step), not the loops.
    assert a["early_torque_rel"] < 5e-3
    assert a["early_joint"] < 2e-4
    # From 0.7 s: measured 6.3e-4 N m and 1.2e-5 rad on both.
    assert a["late_torque"] < 2e-3
    assert a["late_joint"] < 2e-5


# --- any robot: check_model -----------------------------------------------------------------------

MODELS = mjcf.models_dir()


@pytest.fixture(scope="module", params=["five_bar.xml", "stewart.xml"])
def model_check(request):
    return fidelity.check_model(MODELS / request.param)


def test_check_model_reports_the_closure_the_mobility_and_both_settings(model_check):
    d = model_check.to_dict()
    assert d["mobility"] == len(d["actuated_joints"])
    assert d["loop_closure_error_m"] < 1e-12
    assert d["samples"] >= 50
    for key in ("as_written", "tuned"):
        assert set(d[key]) == {"acceleration_error_worst", "acceleration_error_median"}


def test_tuned_loops_follow_the_rigid_chain_within_1e_3(model_check):
    # Measured (50 states, seed 0): five-bar worst 7.2e-6 tuned vs 7.8e-2 as written; Stewart
    # worst 1.1e-4 tuned vs 1.15 as written (MuJoCo's default solref / solimp).
    tuned, written = model_check.to_dict()["tuned"], model_check.to_dict()["as_written"]
    assert tuned["acceleration_error_worst"] < 1e-3
    assert written["acceleration_error_worst"] > 10 * tuned["acceleration_error_worst"]
    assert tuned["acceleration_error_median"] <= tuned["acceleration_error_worst"]


def test_rigid_acceleration_solves_the_closed_chain_exactly():
    """The reference itself: K qacc = -K_dot qvel and the reduced dynamics hold."""
    from delta_arc.dynamics.nominal import PinocchioNominal
    from delta_arc.robot import Robot

    robot = Robot.from_mjcf(MODELS / "five_bar.xml")
    model = robot.load_model()
    import mujoco

    data = mujoco.MjData(model)
    q_act, rate = robot.home + np.array([0.1, -0.2]), np.array([0.5, -1.0])
    data.qpos[:] = robot.complete(q_act)
    data.qvel[:] = robot.velocity_map(data.qpos) @ rate
    tau = np.array([0.3, -0.1])
    data.qfrc_applied[robot.dof_adr] = tau
    qacc = fidelity.rigid_acceleration(robot, model, data)
    t = PinocchioNominal(robot).terms(q_act, rate)
    expected = np.linalg.solve(t.mass_matrix, tau - t.coriolis @ rate - t.gravity)
    np.testing.assert_allclose(qacc[robot.dof_adr], expected, rtol=1e-8)
