import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from delta_arc.dynamics.nominal import LumpedNominal, PinocchioNominal
from delta_arc.dynamics.plants.mujoco import DeltaPlant
from delta_arc.dynamics.uncertainty import Uncertainty
from delta_arc.errors import ConfigurationOutsideWorkspace, ModelError, ShapeError
from delta_arc.robot import mjcf
from delta_arc.robot.geometry import HOME_DELTA, DeltaGeometry

GEOMETRY = DeltaGeometry()
RIGID_ONLY = Uncertainty(dm=0.0, dfn=0.0, dfe=0.0, friction_on=False, disturbance_on=False)


@pytest.fixture(scope="module")
def lumped_pin():
    return PinocchioNominal("lumped")


@pytest.fixture(scope="module")
def distributed_pin():
    return PinocchioNominal("distributed")


def reachable_states(n, seed):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        p = np.array([rng.uniform(-0.15, 0.15), rng.uniform(-0.15, 0.15), rng.uniform(-0.48, -0.3)])
        if GEOMETRY.is_reachable(p):
            out.append((GEOMETRY.inverse_kinematics(p), rng.normal(0, 1.5, 3), rng.normal(0, 5, 3)))
    return out


def rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# --- 1. Pinocchio on the lumped variant equals the paper's model ---------------------------------


def test_pinocchio_on_lumped_variant_equals_appendix_a_model(lumped_pin):
    lumped = LumpedNominal()
    worst = 0.0
    for delta, rate, _ in reachable_states(40, seed=0):
        a, b = lumped_pin.terms(delta, rate), lumped.terms(delta, rate)
        worst = max(worst, *(rel(x, y) for x, y in zip(a, b, strict=True)))
    # The residual comes from the tiny rod-axial / cross / carriage inertias MuJoCo needs
    # (mjcf.TINY_INERTIA, CARRIAGE_MASS): measured ~3e-7.
    assert worst < 1e-6


def test_lumped_batch_equals_one_configuration_at_a_time():
    lumped = LumpedNominal()
    states = reachable_states(6, seed=1)
    delta = np.array([s[0] for s in states])
    rate = np.array([s[1] for s in states])
    batch = lumped.terms_batch(delta, rate)
    for k in range(len(states)):
        single = lumped.terms(delta[k], rate[k])
        for x, y in zip(batch, single, strict=True):
            np.testing.assert_allclose(x[k], y, rtol=1e-12, atol=1e-15)


# --- 2. Against MuJoCo ---------------------------------------------------------------------------


def mujoco_inverse_dynamics(plant, delta, rate, accel):
    """Torque S^T (M q_ddot + bias) from MuJoCo's rigid-body quantities and constraint Jacobian.

    S spans the null space of MuJoCo's loop-closure Jacobian (mj_jacSite); S_dot delta_dot comes
    from central differences of that Jacobian along the motion.
    """
    m, d = plant.model, plant.data
    plant.reset(delta=delta, delta_dot=rate)
    k = plant.constraint_jacobian()
    act = plant._dadr
    pas = np.setdiff1d(np.arange(m.nv), act)
    s = np.zeros((m.nv, 3))
    s[act] = np.eye(3)
    s[pas] = -np.linalg.solve(k[:, pas], k[:, act])
    qvel = s @ rate
    h = 1e-6
    k_dot = []
    qpos0 = d.qpos.copy()
    for sign in (1, -1):
        mujoco.mj_integratePos(m, d.qpos, qvel, sign * h)
        k_dot.append(plant.constraint_jacobian())
        d.qpos[:] = qpos0
    k_dot = (k_dot[0] - k_dot[1]) / (2 * h)
    qacc = s @ accel
    qacc[pas] += -np.linalg.solve(k[:, pas], k_dot @ qvel)
    d.qvel[:] = qvel
    d.qacc[:] = qacc
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    return s.T @ (full @ qacc + d.qfrc_bias)


@pytest.mark.parametrize("variant", mjcf.VARIANTS)
def test_nominal_inverse_dynamics_equals_mujoco_rigid_body_dynamics(variant, request):
    nominal = request.getfixturevalue(f"{variant}_pin")
    plant = DeltaPlant(variant, uncertainty=RIGID_ONLY)
    worst = 0.0
    for delta, rate, accel in reachable_states(15, seed=2):
        expected = mujoco_inverse_dynamics(plant, delta, rate, accel)
        worst = max(worst, rel(nominal.inverse_dynamics(delta, rate, accel), expected))
    # Same model, two engines, two constraint-Jacobian routes: agreement to the finite
    # difference error of MuJoCo's S_dot (measured ~1e-9).
    assert worst < 1e-6


@pytest.mark.parametrize("variant", mjcf.VARIANTS)
def test_nominal_torque_produces_that_acceleration_on_the_mujoco_plant(variant, request):
    nominal = request.getfixturevalue(f"{variant}_pin")
    plant = DeltaPlant(variant, uncertainty=RIGID_ONLY)
    worst_abs, scale = 0.0, 0.0
    for delta, rate, accel in reachable_states(15, seed=3):
        plant.reset(delta=delta, delta_dot=rate)
        # MuJoCo's loops are soft: from a freshly closed state they do not yet supply the
        # centripetal part of the constraint acceleration (off by up to 0.6 N m on the light-rod
        # lumped variant). Drive 20 ms with the nominal computed torque so the constraint
        # settles (time constant 1 ms), then compare at the state reached.
        for _ in range(int(round(0.02 / plant.physics_dt))):
            plant.set_torque(nominal.inverse_dynamics(plant.delta, plant.delta_dot, accel))
            plant.step()
        needed = plant.torque_for_acceleration(accel)
        tau = nominal.inverse_dynamics(plant.delta, plant.delta_dot, accel)
        worst_abs = max(worst_abs, float(np.max(np.abs(tau - needed))))
        scale = max(scale, float(np.max(np.abs(needed))))
    # Measured ~1.3e-4 N m against torques of ~1.6 N m: the settled constraint's softness.
    assert worst_abs < 1e-3 * scale


def test_configuration_map_matches_the_engines_frame_by_frame(lumped_pin):
    model = mujoco.MjModel.from_xml_path(str(lumped_pin.path))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(4)
    pdata = lumped_pin.model.createData()
    for _ in range(5):
        data.qpos[:] = model.qpos0 + rng.normal(0, 0.3, model.nq)
        ball = model.joint(mjcf.PLATFORM_BALL).qposadr[0]
        quat = rng.normal(size=4)
        data.qpos[ball : ball + 4] = quat / np.linalg.norm(quat)
        mujoco.mj_kinematics(model, data)
        q = lumped_pin.map.mujoco_to_pinocchio(data.qpos)
        np.testing.assert_allclose(lumped_pin.map.pinocchio_to_mujoco(q), data.qpos)
        pin.framesForwardKinematics(lumped_pin.model, pdata, q)
        for site in (mjcf.PLATFORM_SITE, mjcf.rod_end_site(2, "b"), mjcf.anchor_site(3, "a")):
            fid = lumped_pin.model.getFrameId(site)
            np.testing.assert_allclose(pdata.oMf[fid].translation, data.site(site).xpos, atol=1e-12)
            np.testing.assert_allclose(
                pdata.oMf[fid].rotation, data.site(site).xmat.reshape(3, 3), atol=1e-12
            )


def test_completed_configuration_closes_the_loops_in_pinocchio(lumped_pin):
    pdata = lumped_pin.model.createData()
    for delta, _, _ in reachable_states(10, seed=5):
        q = lumped_pin.configuration(delta)
        pin.framesForwardKinematics(lumped_pin.model, pdata, q)
        for end, anchor in lumped_pin._frames:
            gap = pdata.oMf[end].translation - pdata.oMf[anchor].translation
            assert np.linalg.norm(gap) < 1e-12


# --- 3. Properties -------------------------------------------------------------------------------


@pytest.mark.parametrize("model_name", ["pin", "lumped"])
def test_mass_matrix_is_symmetric_positive_definite_over_the_workspace(model_name, lumped_pin):
    model = lumped_pin if model_name == "pin" else LumpedNominal()
    for delta, _, _ in reachable_states(40, seed=6):
        mass = model.mass_matrix(delta)
        np.testing.assert_allclose(mass, mass.T, atol=1e-15)
        assert np.linalg.eigvalsh(mass).min() > 0.005  # >= the arms' own (ma/3 + mp/2) la^2


@pytest.mark.parametrize("model_name", ["pin-lumped", "pin-distributed", "lumped"])
def test_mass_matrix_rate_minus_twice_coriolis_is_skew_symmetric(
    model_name, lumped_pin, distributed_pin
):
    model = {"pin-lumped": lumped_pin, "pin-distributed": distributed_pin}.get(
        model_name, LumpedNominal()
    )
    h = 1e-6
    for delta, rate, _ in reachable_states(10, seed=7):
        m_dot = (model.mass_matrix(delta + h * rate) - model.mass_matrix(delta - h * rate)) / (
            2 * h
        )
        n = m_dot - 2 * model.coriolis(delta, rate)
        np.testing.assert_allclose(n, -n.T, atol=1e-8)
        assert np.abs(model.coriolis(delta, rate)).max() > 1e-4  # C is not trivially zero


def pinocchio_potential(model, delta):
    q = model.configuration(delta)
    return pin.computePotentialEnergy(model.model, model.model.createData(), q)


def lumped_potential(delta):
    g = GEOMETRY
    p = g.forward_kinematics(delta)
    arms = -(g.ma / 2 + g.mp / 2) * 9.8 * g.la * np.sin(delta).sum()
    return arms + (g.mo + 1.5 * g.mp) * 9.8 * p[2]


@pytest.mark.parametrize("model_name", ["pin-lumped", "pin-distributed", "lumped"])
def test_gravity_is_the_gradient_of_the_potential_energy(model_name, lumped_pin, distributed_pin):
    model = {"pin-lumped": lumped_pin, "pin-distributed": distributed_pin}.get(
        model_name, LumpedNominal()
    )
    if model_name == "lumped":
        potential = lumped_potential
    else:

        def potential(d):
            return pinocchio_potential(model, d)

    h = 1e-6
    for delta, _, _ in reachable_states(8, seed=8):
        grad = [(potential(delta + h * e) - potential(delta - h * e)) / (2 * h) for e in np.eye(3)]
        np.testing.assert_allclose(model.gravity(delta), grad, rtol=1e-7, atol=1e-9)


# --- 4. The bound kappa0 -------------------------------------------------------------------------


def paper_path_angles(n=201):
    t = np.linspace(0.0, 10.0, n)
    p = np.column_stack([0.1 * np.cos(t), 0.1 * np.sin(t), -(0.4 + 0.02 * t / math.pi)])
    return GEOMETRY.inverse_kinematics(p)


def test_inertia_bound_over_path_and_workspace_bounds_every_sample(lumped_pin):
    lumped = LumpedNominal()
    path = paper_path_angles()
    kappa_path = lumped.inertia_bound(path)
    workspace = [s[0] for s in reachable_states(200, seed=9)]
    kappa_ws = lumped.inertia_bound(workspace)
    for delta in path[::20]:
        assert np.linalg.norm(lumped.mass_matrix(delta), 2) <= kappa_path + 1e-15
    for delta in workspace[::20]:
        assert np.linalg.norm(lumped.mass_matrix(delta), 2) <= kappa_ws + 1e-15
    # The paper takes kappa0 = 0.1 kg m^2: measured 0.069 on its path and 0.093 over 2000
    # workspace samples (scripts/bench_nominal.py prints both).
    assert kappa_path < 0.1
    assert kappa_ws > kappa_path
    assert lumped_pin.inertia_bound(path[::20]) == pytest.approx(
        lumped.inertia_bound(path[::20]), rel=1e-6
    )


# --- bad input -----------------------------------------------------------------------------------


@pytest.mark.parametrize("model_name", ["pin", "lumped"])
def test_configuration_outside_the_workspace_is_refused(model_name, lumped_pin):
    model = lumped_pin if model_name == "pin" else LumpedNominal()
    with pytest.raises(ConfigurationOutsideWorkspace, match="joint range"):
        model.terms([0.3, 2.0, 0.3], np.zeros(3))
    with pytest.raises(ConfigurationOutsideWorkspace, match="cannot be assembled|intersect"):
        model.terms([0.72498604, -0.73087548, 3.12406216], np.zeros(3))


@pytest.mark.parametrize("model_name", ["pin", "lumped"])
def test_wrong_shape_is_refused(model_name, lumped_pin):
    model = lumped_pin if model_name == "pin" else LumpedNominal()
    with pytest.raises(ShapeError, match=r"delta has shape \(2,\)"):
        model.terms([0.3, 0.3], np.zeros(3))
    with pytest.raises(ShapeError, match="delta_dot"):
        model.terms(np.full(3, HOME_DELTA), np.zeros(4))


def test_model_file_without_loop_constraints_is_refused(tmp_path):
    text = mjcf.model_path("lumped", scene=False).read_text()
    start, end = text.index("<equality>"), text.index("</equality>") + len("</equality>")
    path = tmp_path / "no_loops.xml"
    path.write_text(text[:start] + text[end:])
    with pytest.raises(ModelError, match="expected 6 loop-closure connects, found 0"):
        PinocchioNominal(path=path)


def test_model_file_without_an_expected_joint_is_refused(tmp_path):
    text = mjcf.model_path("lumped", scene=False).read_text()
    path = tmp_path / "renamed.xml"
    path.write_text(text.replace('name="elbow_2b_roll"', 'name="wrist"'))
    with pytest.raises(ModelError, match="no joint named 'elbow_2b_roll'"):
        PinocchioNominal(path=path)


def test_missing_model_file_is_refused(tmp_path):
    with pytest.raises(ModelError, match="no such file"):
        PinocchioNominal(path=tmp_path / "nothing.xml")


def test_platform_mass_changes_the_nominal_model(lumped_pin):
    heavy = PinocchioNominal("lumped", platform_mass=0.5)
    delta = np.full(3, HOME_DELTA)
    extra = heavy.gravity(delta) - lumped_pin.gravity(delta)
    np.testing.assert_allclose(extra, GEOMETRY.jacobian(delta).T @ [0, 0, 0.2 * 9.8], rtol=1e-9)
    np.testing.assert_allclose(
        heavy.mass_matrix(delta), LumpedNominal(platform_mass=0.5).mass_matrix(delta), rtol=1e-6
    )


def test_kappa0_estimates_cover_path_and_workspace_and_feed_the_design(capsys):
    import json

    from delta_arc.cli import main
    from delta_arc.dynamics.nominal import kappa0_estimates

    est = kappa0_estimates(samples=2000)
    assert est["path"] == pytest.approx(LumpedNominal().inertia_bound(paper_path_angles(1001)))
    assert est["workspace"] > est["path"]
    assert main(["design", "--beta", "1", "1", "1", "--kappa0", "path", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["constants"]["kappa0"] == pytest.approx(est["path"])
