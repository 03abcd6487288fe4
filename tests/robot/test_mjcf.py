from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from delta_arc.robot import mjcf
from delta_arc.robot.geometry import HOME_DELTA, DeltaGeometry

MODELS = Path(__file__).resolve().parents[2] / "models"
GEOMETRY = DeltaGeometry()


def test_committed_model_files_equal_what_the_generator_writes():
    for name, text in mjcf.generated_files().items():
        committed = (MODELS / name).read_text()
        assert committed == text, f"models/{name} is stale: run python scripts/generate_models.py"


@pytest.mark.parametrize("scene", sorted(p.name for p in MODELS.glob("scene*.xml")))
def test_every_scene_compiles_and_steps_one_second_with_random_torques_without_warnings(scene):
    model = mujoco.MjModel.from_xml_path(str(MODELS / scene))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(mjcf.HOME_KEY).id)
    rng = np.random.default_rng(0)
    steps = int(round(1.0 / model.opt.timestep))
    gravity_hold = np.array([-0.9, -0.9, -0.9])  # rough holding torque near home [N m]
    for k in range(steps):
        if k % 50 == 0:
            data.ctrl[:] = gravity_hold + rng.uniform(-0.3, 0.3, 3)
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning), [w.number for w in data.warning]
    assert np.all(np.isfinite(data.qpos))
    assert data.ncon == 0  # no self-collision (and no contact with the floor)


@pytest.mark.parametrize("variant", mjcf.VARIANTS)
def test_home_keyframe_closes_every_loop_and_puts_platform_at_fk(variant):
    model = mujoco.MjModel.from_xml_path(str(mjcf.model_path(variant, scene=False)))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(mjcf.HOME_KEY).id)
    mujoco.mj_kinematics(model, data)
    for i in mjcf.ARMS:
        assert data.joint(mjcf.active_joint(i)).qpos[0] == pytest.approx(HOME_DELTA)
        for side in mjcf.SIDES:
            gap = (
                data.site(mjcf.rod_end_site(i, side)).xpos
                - data.site(mjcf.anchor_site(i, side)).xpos
            )
            assert np.linalg.norm(gap) < 1e-10
    np.testing.assert_allclose(data.site(mjcf.PLATFORM_SITE).xpos, [0, 0, -0.370], atol=1e-4)


def test_closed_chain_configuration_closes_the_loops_at_random_angles():
    model = mujoco.MjModel.from_xml_path(str(mjcf.model_path("distributed", scene=False)))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    for _ in range(20):
        delta = rng.uniform(-0.3, 1.0, 3)
        config = mjcf.closed_chain_configuration(GEOMETRY, delta)
        data.qpos[:] = mjcf.qpos_from_configuration(model, config)
        mujoco.mj_kinematics(model, data)
        for i in mjcf.ARMS:
            for side in mjcf.SIDES:
                gap = (
                    data.site(mjcf.rod_end_site(i, side)).xpos
                    - data.site(mjcf.anchor_site(i, side)).xpos
                )
                assert np.linalg.norm(gap) < 1e-12
        np.testing.assert_allclose(
            data.site(mjcf.PLATFORM_SITE).xpos, GEOMETRY.forward_kinematics(delta), atol=1e-12
        )


def _moving_mass_mujoco(model):
    base = model.body("base").id
    return sum(model.body_mass[b] for b in range(model.nbody) if b not in (0, base))


@pytest.mark.parametrize("variant", mjcf.VARIANTS)
def test_pinocchio_sees_the_same_joints_dofs_mass_and_loop_constraints_as_mujoco(variant):
    path = mjcf.model_path(variant, scene=False)
    model = mujoco.MjModel.from_xml_path(str(path))
    pin_model, point_constraints, frame_constraints = pin.buildModelAndConstraintsFromMJCF(
        str(path)
    )
    assert (pin_model.nq, pin_model.nv) == (model.nq, model.nv) == (22, 21)
    assert len(point_constraints) == model.neq == 6
    assert len(frame_constraints) == 0
    mj_joints = [model.joint(j).name for j in range(model.njnt)]
    # One joint per body, so Pinocchio has the same joints, in the same order, as MuJoCo.
    assert list(pin_model.names[1:]) == mj_joints
    assert len(mj_joints) == 3 + 12 + 4
    for j, name in enumerate(mj_joints, start=1):
        assert pin_model.idx_qs[j] == model.joint(name).qposadr[0]
        assert pin_model.idx_vs[j] == model.joint(name).dofadr[0]
    pin_moving = sum(pin_model.inertias[j].mass for j in range(1, pin_model.njoints))
    assert pin_moving == pytest.approx(_moving_mass_mujoco(model), rel=1e-12)
    g = GEOMETRY
    assert pin_moving == pytest.approx(3 * g.ma + 3 * g.mp + g.mo, rel=1e-12)


def _potential_energy(model, data):
    return -sum(
        model.body_mass[b] * data.xipos[b] @ model.opt.gravity for b in range(1, model.nbody)
    )


def test_mass_variants_have_the_same_potential_energy_everywhere():
    # Same masses at the same centres: both variants have the paper's gravity load G(delta).
    models = {
        v: mujoco.MjModel.from_xml_path(str(mjcf.model_path(v, scene=False))) for v in mjcf.VARIANTS
    }
    datas = {v: mujoco.MjData(m) for v, m in models.items()}
    rng = np.random.default_rng(2)
    for _ in range(10):
        config = mjcf.closed_chain_configuration(GEOMETRY, rng.uniform(-0.2, 1.0, 3))
        energies = []
        for v, m in models.items():
            datas[v].qpos[:] = mjcf.qpos_from_configuration(m, config)
            mujoco.mj_kinematics(m, datas[v])
            energies.append(_potential_energy(m, datas[v]))
        assert energies[0] == pytest.approx(energies[1], rel=1e-10)  # XML has 12 digits


def test_lumped_rods_carry_the_passive_mass_as_two_point_masses():
    masses = mjcf.mass_properties(GEOMETRY, "lumped")
    rod = masses["rod"]
    # A heavy rod keeps MuJoCo's loop regularisation small (it follows the rod's inverse inertia);
    # the elbow share mp / 2 is the two rods' upper halves and the two crosses, so the upper arm
    # keeps only ma.
    assert rod.mass + 2 * masses["cross"].mass == pytest.approx(GEOMETRY.mp / 2)
    assert masses["upper_arm"].mass == pytest.approx(GEOMETRY.ma)
    # Inertia of two point masses at the rod ends: the paper's half-and-half split.
    assert rod.diaginertia[0] == pytest.approx(rod.mass * GEOMETRY.lp**2 / 4)


def test_models_use_radians_named_actuators_and_default_classes():
    text = (MODELS / "delta.xml").read_text()
    assert '<compiler angle="radian"' in text
    model = mujoco.MjModel.from_xml_path(str(MODELS / "delta.xml"))
    assert [model.actuator(a).name for a in range(model.nu)] == list(mjcf.MOTORS)
    assert [model.equality(e).name for e in range(model.neq)] == list(mjcf.LOOPS)
    assert 'class="delta"' in text and 'childclass="delta"' in text
    assert all(model.body_mass[b] > 0 for b in range(1, model.nbody))
