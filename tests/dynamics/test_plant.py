import math

import numpy as np
import pytest

from delta_arc.dynamics.plants.mujoco import DeltaPlant
from delta_arc.dynamics.uncertainty import Uncertainty
from delta_arc.errors import ConfigError, ModelError, ShapeError, UnknownNameError
from delta_arc.robot.geometry import HOME_DELTA, DeltaGeometry

GEOMETRY = DeltaGeometry()


def drive_briskly(plant, duration, check_every=20):
    """Stiff joint PD on 0.3 rad, 1 Hz sinusoids plus 0.5 N m torque steps; yields samples."""
    phases = np.array([0.0, 2 * math.pi / 3, 4 * math.pi / 3])
    w = 2 * math.pi
    for k in range(int(round(duration / plant.physics_dt))):
        t = plant.time
        target = HOME_DELTA + 0.3 * np.sin(w * t + phases)
        rate = 0.3 * w * np.cos(w * t + phases)
        steps = 0.5 * np.sign(np.sin(4 * math.pi * t + phases))
        plant.set_torque(60.0 * (target - plant.delta) + 2.0 * (rate - plant.delta_dot) + steps)
        plant.step()
        if k % check_every == 0:
            yield plant


def test_platform_follows_closed_form_fk_along_a_driven_motion_and_loops_stay_closed():
    plant = DeltaPlant(uncertainty=Uncertainty.off())
    worst_closure, worst_fk, travel = 0.0, 0.0, []
    for p in drive_briskly(plant, 1.5):
        closure = p.loop_closure_error()
        worst_closure = max(worst_closure, closure)
        fk = GEOMETRY.forward_kinematics(p.delta)
        worst_fk = max(worst_fk, float(np.linalg.norm(p.platform_pos - fk)))
        np.testing.assert_allclose(p.site_platform_pos(), p.platform_pos, atol=1e-12)
        travel.append(p.platform_pos)
    assert worst_closure < 1e-4  # issue target; measured ~5e-6 (scripts/tune_plant.py)
    assert (
        worst_fk < 5 * worst_closure + 1e-9
    )  # FK error is of the order of the constraint softness
    assert np.ptp(np.array(travel), axis=0).max() > 0.05  # it really moved
    assert plant.warnings() == {}


def test_reset_to_given_angles_and_rates_is_consistent_with_the_loop_closure():
    plant = DeltaPlant()
    plant.reset(delta=[0.2, 0.5, 0.4], delta_dot=[1.0, -0.5, 0.3])
    np.testing.assert_allclose(plant.delta, [0.2, 0.5, 0.4])
    np.testing.assert_allclose(plant.delta_dot, [1.0, -0.5, 0.3])
    assert plant.loop_closure_error() < 1e-12
    np.testing.assert_allclose(plant.constraint_jacobian() @ plant.data.qvel, 0.0, atol=1e-12)
    np.testing.assert_allclose(
        plant.platform_vel, GEOMETRY.jacobian([0.2, 0.5, 0.4]) @ [1.0, -0.5, 0.3], atol=1e-12
    )
    assert plant.time == 0.0


def test_reset_to_unknown_keyframe_lists_the_valid_ones():
    plant = DeltaPlant()
    with pytest.raises(UnknownNameError, match="unknown keyframe 'nope'; valid: home"):
        plant.reset(keyframe="nope")


@pytest.mark.parametrize("bad", [np.zeros(2), np.zeros((3, 1)), [1.0, 2.0, 3.0, 4.0]])
def test_wrong_torque_shape_is_refused(bad):
    plant = DeltaPlant()
    with pytest.raises(ShapeError, match=r"joint_torque has shape .* expected \(3,\)"):
        plant.set_torque(bad)


def test_non_finite_torque_is_refused():
    with pytest.raises(ConfigError, match="finite"):
        DeltaPlant().set_torque([0.0, math.nan, 0.0])


def test_model_without_the_expected_joints_is_refused(tmp_path):
    path = tmp_path / "empty.xml"
    path.write_text(
        "<mujoco><worldbody><body><joint/><geom size='0.1'/></body></worldbody></mujoco>"
    )
    with pytest.raises(ModelError, match="no joint named 'active_1'"):
        DeltaPlant(path=path)


def test_unloadable_model_file_is_refused(tmp_path):
    path = tmp_path / "broken.xml"
    path.write_text("<mujoco><worldbody>")
    with pytest.raises(ModelError, match="MuJoCo cannot load it"):
        DeltaPlant(path=path)


# --- uncertainty ---------------------------------------------------------------------------------


def test_with_all_bounds_zero_the_plant_is_the_nominal_one():
    plant = DeltaPlant(uncertainty=Uncertainty.off())
    nominal = Uncertainty.off()
    for _ in range(200):
        plant.set_torque([-0.9, -0.9, -0.9])
        plant.step(4)
        rate = plant.delta_dot
        expected = np.array([2.0, 4.0, 6.0]) + nominal.friction.torque(rate, 15.0)
        np.testing.assert_allclose(plant.joint_load(), expected)
        plant.step()  # the load applied during a step is the one at its start
        assert plant.platform_mass == pytest.approx(GEOMETRY.mo)
        np.testing.assert_allclose(plant.data.qfrc_applied[plant._dadr], -expected)
    assert np.abs(plant.delta_dot).max() > 0.1  # friction was exercised at speed


def test_heavier_platform_needs_more_holding_torque():
    nominal = DeltaPlant(uncertainty=Uncertainty.off(friction_on=False, disturbance_on=False))
    heavy = DeltaPlant(uncertainty=Uncertainty(dm=0.8, friction_on=False, disturbance_on=False))
    # At t = pi/2 the mass is mo (1 + 0.8).
    for plant in (nominal, heavy):
        plant.reset(delta=np.full(3, HOME_DELTA), time=math.pi / 2)
    assert heavy.platform_mass == pytest.approx(0.3 * 1.8)
    assert nominal.platform_mass == pytest.approx(0.3)
    hold_nominal = nominal.torque_for_acceleration(np.zeros(3))
    hold_heavy = heavy.torque_for_acceleration(np.zeros(3))
    # Holding torques are negative (lifting); the extra 0.24 kg needs more lift on every arm.
    assert np.all(hold_nominal < 0)
    assert np.all(hold_heavy < hold_nominal - 0.05)
    # ... by J^T m g of the added mass, to within the constraint softness: at zero violation the
    # impedance is solimp's dmin = 0.9999 (MuJoCo's cap) and the regularisation is scaled by
    # mjcf.DEFAULT_INVWEIGHT_SCALE = 0.1 (was 3e-3 with dmin = 0.999 and no scale).
    jac = GEOMETRY.jacobian(np.full(3, HOME_DELTA))
    extra = jac.T @ np.array([0.0, 0.0, 0.24 * 9.8])
    np.testing.assert_allclose(hold_heavy - hold_nominal, extra, rtol=1e-4)  # measured 3.0e-5


def test_larger_normal_force_brakes_a_moving_arm_harder():
    rates = np.array([0.5, -0.5, 0.05])
    torques = []
    for dfn, t in ((0.0, 0.0), (0.8, math.pi / 2)):
        plant = DeltaPlant(uncertainty=Uncertainty(dm=0.0, dfn=dfn, dfe=0.0, disturbance_on=False))
        plant.reset(delta=np.full(3, HOME_DELTA), delta_dot=rates, time=t)
        torques.append(plant.torque_for_acceleration(np.zeros(3)))
    # More friction opposes the motion more: more torque along the rate to keep it going.
    extra = (torques[1] - torques[0]) * np.sign(rates)
    assert np.all(extra > 0)
    friction = Uncertainty().friction
    expected = friction.torque(rates, 15 * 1.8) - friction.torque(rates, 15.0)
    np.testing.assert_allclose(torques[1] - torques[0], expected, rtol=1e-4, atol=1e-9)


def test_disturbance_adds_its_torque_on_the_active_joints():
    plant_off = DeltaPlant(uncertainty=Uncertainty.off(friction_on=False, disturbance_on=False))
    plant_on = DeltaPlant(uncertainty=Uncertainty(dm=0.0, dfn=0.0, dfe=0.8, friction_on=False))
    held = [p.torque_for_acceleration(np.zeros(3)) for p in (plant_off, plant_on)]
    # At t = 0, Fe = Fe_bar (1 + 0.8 cos 0) = 1.8 [2, 4, 6] N m, to be overcome by the motors.
    np.testing.assert_allclose(held[1] - held[0], 1.8 * np.array([2.0, 4.0, 6.0]), rtol=1e-6)


def test_mass_change_takes_effect_in_the_simulated_motion():
    # Same torques, different platform mass: the heavier platform sinks faster.
    final_z = []
    for dm in (0.0, 0.8):
        plant = DeltaPlant(uncertainty=Uncertainty(dm=dm, friction_on=False, disturbance_on=False))
        plant.reset(time=math.pi / 2)
        for _ in range(200):
            plant.set_torque([-0.9, -0.9, -0.9])
            plant.step()
        final_z.append(plant.platform_pos[2])
    assert final_z[1] < final_z[0] - 1e-4


def test_same_torques_give_identical_trajectories():
    runs = []
    for _ in range(2):
        plant = DeltaPlant()
        rng = np.random.default_rng(7)
        for _ in range(100):
            plant.set_torque(-0.9 + rng.uniform(-0.2, 0.2, 3))
            plant.step(4)
        runs.append(plant.data.qpos.copy())
    np.testing.assert_array_equal(runs[0], runs[1])
