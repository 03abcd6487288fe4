"""The reduced model of any closed chain: Pinocchio from MuJoCo's model, its twin, MuJoCo's own."""

from pathlib import Path

import numpy as np
import pytest

from delta_arc.dynamics import fidelity
from delta_arc.dynamics.nominal import DeltaPinocchioNominal, PinocchioNominal
from delta_arc.errors import ShapeError
from delta_arc.robot import DeltaRobot, Robot, mjcf

MODELS = Path(__file__).resolve().parents[2] / "models"
ROBOTS = {
    "stewart": (MODELS / "stewart.xml", 0.02),
    "five_bar": (MODELS / "five_bar.xml", 0.3),
    "delta": (MODELS / "delta.xml", 0.3),
}


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def case(request):
    path, spread = ROBOTS[request.param]
    robot = Robot.from_mjcf(path)
    return robot, PinocchioNominal(robot), spread


def _states(robot, spread, count, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        n = robot.n_actuated
        yield robot.home + rng.uniform(-spread, spread, n), rng.uniform(-2.0, 2.0, n)


def test_terms_have_the_robots_size_and_the_properties_of_a_mass_matrix(case):
    robot, model, spread = case
    n = robot.n_actuated
    for q, rate in _states(robot, spread, 3):
        t = model.terms(q, rate)
        assert t.mass_matrix.shape == (n, n) and t.coriolis.shape == (n, n)
        assert t.gravity.shape == (n,)
        np.testing.assert_allclose(t.mass_matrix, t.mass_matrix.T, atol=1e-14)
        assert np.all(np.linalg.eigvalsh(t.mass_matrix) > 0)


def test_compiled_twin_equals_pinocchio(case):
    robot, model, spread = case
    for q, rate in _states(robot, spread, 10, seed=1):
        ref, twin = model.terms(q, rate), model.terms_compiled(q, rate)
        for name, a, b in zip(("M", "C", "G"), twin, ref, strict=True):
            scale = max(np.abs(b).max(), 1e-300)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * scale, err_msg=name)


def test_reduced_model_equals_the_rigid_reduction_from_mujocos_own_terms(case):
    robot, model, spread = case
    for q, rate in _states(robot, spread, 10, seed=2):
        t = model.terms(q, rate)
        mass, velocity_term, gravity = fidelity.rigid_reduction(robot, robot.complete(q), rate)
        for name, a, b in (
            ("M", t.mass_matrix, mass),
            ("C qa_dot", t.coriolis @ rate, velocity_term),
            ("G", t.gravity, gravity),
        ):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-6 * np.abs(b).max(), err_msg=name)


def test_reduced_coriolis_keeps_the_skew_symmetry_of_m_dot_minus_2c(case):
    robot, model, spread = case
    q, rate = next(_states(robot, spread, 1, seed=3))
    h = 1e-6
    m_dot = (model.mass_matrix(q + h * rate) - model.mass_matrix(q - h * rate)) / (2 * h)
    skew = m_dot - 2 * model.coriolis(q, rate)
    np.testing.assert_allclose(skew, -skew.T, atol=1e-6 * np.abs(m_dot).max())


def test_the_pinocchio_model_from_mujoco_equals_the_deltas_own():
    """The generic build on the Delta's MJCF against the Delta's parser-built fast path."""
    fast = PinocchioNominal("distributed")
    generic = PinocchioNominal(Robot.from_mjcf(mjcf.model_path("distributed", scene=False)))
    for q, rate in _states(DeltaRobot(), 0.3, 5, seed=4):
        a, b = fast.terms(q, rate), generic.terms(q, rate)
        for x, y in zip(a, b, strict=True):
            np.testing.assert_allclose(y, x, rtol=0, atol=1e-9 * np.abs(x).max())


def test_the_deltas_constructor_forms_give_its_fast_path():
    assert isinstance(PinocchioNominal("lumped"), DeltaPinocchioNominal)
    from_robot = PinocchioNominal(DeltaRobot("lumped"))
    assert isinstance(from_robot, DeltaPinocchioNominal) and from_robot.name == "pinocchio-lumped"
    q = np.array([0.3, 0.35, 0.32])
    np.testing.assert_array_equal(
        from_robot.terms(q, np.ones(3)).mass_matrix,
        PinocchioNominal("lumped").terms(q, np.ones(3)).mass_matrix,
    )


def test_inputs_of_another_size_are_refused(case):
    robot, model, _ = case
    with pytest.raises(ShapeError):
        model.terms(np.zeros(robot.n_actuated + 1), np.zeros(robot.n_actuated + 1))


def test_a_payload_on_a_body_equals_that_body_made_heavier_in_mujoco(tmp_path):
    """A payload on the Stewart platform against MuJoCo's own model with the heavier body."""
    import mujoco

    robot = Robot.from_mjcf(MODELS / "stewart.xml")
    model = PinocchioNominal(robot, payload_body="platform", payload_mass=1.5)
    heavy = robot.load_model()
    b = mujoco.mj_name2id(heavy, mujoco.mjtObj.mjOBJ_BODY, "platform")
    ratio = (heavy.body_mass[b] + 1.5) / heavy.body_mass[b]
    heavy.body_mass[b] *= ratio
    heavy.body_inertia[b] *= ratio
    # A free joint's block of MuJoCo's mass matrix reads body_subtreemass, a derived constant.
    mujoco.mj_setConst(heavy, mujoco.MjData(heavy))
    for q, rate in _states(robot, 0.02, 3, seed=5):
        t = model.terms(q, rate)
        ref = fidelity.rigid_reduction(robot, robot.complete(q), rate, model=heavy)
        np.testing.assert_allclose(t.mass_matrix, ref[0], atol=1e-6 * np.abs(ref[0]).max())
        np.testing.assert_allclose(t.gravity, ref[2], atol=1e-6 * np.abs(ref[2]).max())
        twin = model.terms_compiled(q, rate)
        np.testing.assert_allclose(twin.mass_matrix, t.mass_matrix, atol=1e-10)
    model.set_payload("platform", 0.0)
    plain = PinocchioNominal(robot)
    q = robot.home
    np.testing.assert_allclose(model.terms(q, q).gravity, plain.terms(q, q).gravity, rtol=1e-14)
