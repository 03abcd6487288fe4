"""The robot protocol on any closed chain: loading, loop completion, kinematics, bad input."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from delta_arc.errors import ModelError, ShapeError, UnknownNameError, UnreachablePoint
from delta_arc.robot import DeltaRobot, Robot, loading, mjcf
from delta_arc.robot.geometry import HOME_DELTA, DeltaGeometry

MODELS = Path(__file__).resolve().parents[2] / "models"
FIVE_BAR = MODELS / "five_bar.xml"


@pytest.fixture(scope="module")
def five_bar() -> Robot:
    return Robot.from_mjcf(FIVE_BAR, end_effector="end_effector")


@pytest.fixture(scope="module")
def delta_generic() -> Robot:
    """The Delta's MJCF read as any robot would be (no closed forms)."""
    return Robot.from_mjcf(MODELS / "delta.xml", end_effector=mjcf.PLATFORM_SITE)


def test_actuated_joints_default_to_the_actuators_in_order(five_bar, delta_generic):
    assert five_bar.actuated_joints == ("shoulder_left", "shoulder_right")
    assert five_bar.n_actuated == 2 and five_bar.mobility == 2
    assert delta_generic.actuated_joints == mjcf.ACTIVE_JOINTS
    assert five_bar.loops == ("tip",)


def test_completion_closes_the_loops_and_keeps_the_actuated_positions(five_bar):
    rng = np.random.default_rng(0)
    for _ in range(10):
        q_act = five_bar.home + rng.uniform(-0.3, 0.3, 2)
        qpos = five_bar.complete(q_act)
        assert np.abs(five_bar.closure_residual(qpos)).max() < 1e-12
        np.testing.assert_array_equal(qpos[five_bar.qpos_adr], q_act)


def test_generic_completion_of_the_delta_equals_its_closed_form(delta_generic):
    delta = DeltaRobot("distributed")
    rng = np.random.default_rng(1)
    for _ in range(5):
        q_act = HOME_DELTA + rng.uniform(-0.3, 0.3, 3)
        closed = delta.complete(q_act)
        newton = delta_generic.complete(q_act)
        # Newton stops at 1e-12 m residual; the joint values agree to that order.
        np.testing.assert_allclose(newton, closed, atol=1e-9)
        np.testing.assert_allclose(delta_generic.fk(q_act), delta.fk(q_act), atol=1e-11)
        np.testing.assert_allclose(
            delta_generic.fk_jacobian(q_act), delta.fk_jacobian(q_act), atol=1e-9
        )


def test_fk_jacobian_is_the_derivative_of_fk(five_bar):
    q = five_bar.home + np.array([0.1, -0.05])
    jac = five_bar.fk_jacobian(q)
    h = 1e-6
    numeric = np.column_stack(
        [(five_bar.fk(q + h * e) - five_bar.fk(q - h * e)) / (2 * h) for e in np.eye(2)]
    )
    np.testing.assert_allclose(jac, numeric, atol=1e-8)


def test_ik_inverts_fk_and_refuses_an_unreachable_point(five_bar):
    target = five_bar.fk(five_bar.home + np.array([0.2, 0.1]))
    q = five_bar.ik(target)
    np.testing.assert_allclose(five_bar.fk(q), target, atol=1e-9)
    with pytest.raises(UnreachablePoint) as raised:
        five_bar.ik([0.0, 0.0, -0.6])  # beyond the reach of both arms (0.25 m)
    assert "end_effector" in str(raised.value)


def test_delta_robot_keeps_its_closed_forms_behind_the_same_methods():
    robot = DeltaRobot("lumped")
    g = DeltaGeometry()
    q = np.array([0.2, 0.4, 0.3])
    np.testing.assert_array_equal(robot.fk(q), g.forward_kinematics(q))
    np.testing.assert_array_equal(
        robot.ik(g.forward_kinematics(q)), g.inverse_kinematics(g.forward_kinematics(q))
    )
    assert robot.end_effector == mjcf.PLATFORM_SITE and robot.n_actuated == 3
    assert np.abs(robot.closure_residual(robot.complete(q))).max() < 1e-12


def test_tuned_settings_are_applied_to_a_users_model(five_bar):
    raw = mujoco.MjModel.from_xml_path(str(FIVE_BAR))
    tuned = five_bar.model
    np.testing.assert_array_equal(tuned.eq_solref[0], loading.DEFAULT_SOLREF)
    np.testing.assert_array_equal(tuned.eq_solimp[0], loading.DEFAULT_SOLIMP)
    np.testing.assert_allclose(
        tuned.body_invweight0, raw.body_invweight0 * loading.DEFAULT_INVWEIGHT_SCALE
    )
    written = Robot.from_mjcf(FIVE_BAR, constraint_settings="as-written").model
    np.testing.assert_array_equal(written.eq_solref, raw.eq_solref)
    np.testing.assert_array_equal(written.body_invweight0, raw.body_invweight0)


def test_the_deltas_files_are_tuned_as_written():
    raw = loading.load_model(mjcf.model_path("distributed", scene=False), "as-written")
    tuned = loading.load_model(mjcf.model_path("distributed", scene=False), "tuned")
    for field in ("eq_solref", "eq_solimp", "body_invweight0"):
        np.testing.assert_array_equal(getattr(raw, field), getattr(tuned, field))


# --- bad input, one line each, before anything runs ---------------------------------------------


def _write(tmp_path, text: str) -> Path:
    path = tmp_path / "robot.xml"
    path.write_text(text)
    return path


def _five_bar_text(**replace: str) -> str:
    text = FIVE_BAR.read_text()
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    return text


def _one_line(exc) -> str:
    message = str(exc.value)
    assert "\n" not in message
    return message


def test_a_file_mujoco_cannot_load_gives_mujocos_message(tmp_path):
    path = _write(tmp_path, _five_bar_text(**{'site2="tip_right"': 'site2="nowhere"'}))
    with pytest.raises(ModelError) as raised:
        Robot.from_mjcf(path)
    assert "MuJoCo cannot load it" in _one_line(raised) and "nowhere" in str(raised.value)


def test_a_model_without_loops_is_refused(tmp_path):
    text = _five_bar_text(**{'<connect name="tip" site1="tip_left" site2="tip_right"/>': ""})
    with pytest.raises(ModelError) as raised:
        Robot.from_mjcf(_write(tmp_path, text))
    assert "no loop" in _one_line(raised)


def test_a_loop_that_cannot_close_at_the_keyframe_is_refused(tmp_path):
    # Distal links too short to meet: no assembly exists.
    text = _five_bar_text(**{'fromto="0 0 0 0 0 -0.15"': 'fromto="0 0 0 0 0 -0.01"'})
    text = text.replace('pos="0 0 -0.15"', 'pos="0 0 -0.01"')
    with pytest.raises(ModelError) as raised:
        Robot.from_mjcf(_write(tmp_path, text))
    assert "cannot be closed at keyframe 'home'" in _one_line(raised)


def test_an_actuated_joint_not_in_the_model_lists_the_joints():
    with pytest.raises(UnknownNameError) as raised:
        Robot.from_mjcf(FIVE_BAR, actuated=["shoulder_left", "hip"])
    assert "'hip'" in _one_line(raised) and "elbow_left" in str(raised.value)


def test_a_mobility_other_than_the_actuated_count_is_refused():
    with pytest.raises(ModelError) as raised:
        Robot.from_mjcf(FIVE_BAR, actuated=["shoulder_left"])
    assert "mobility 2" in _one_line(raised) and "1 actuated joint" in str(raised.value)


def test_an_end_effector_site_that_does_not_exist_lists_the_sites():
    with pytest.raises(UnknownNameError) as raised:
        Robot.from_mjcf(FIVE_BAR, end_effector="gripper")
    assert "'gripper'" in _one_line(raised) and "end_effector" in str(raised.value)


def test_an_unknown_keyframe_lists_the_keyframes():
    with pytest.raises(UnknownNameError) as raised:
        Robot.from_mjcf(FIVE_BAR, keyframe="start")
    assert "home" in _one_line(raised)


def test_actuated_vectors_of_another_size_are_refused(five_bar):
    with pytest.raises(ShapeError):
        five_bar.complete(np.zeros(3))


def test_body_form_connects_close_the_same_loops_as_site_form(tmp_path):
    """The Delta with every loop written as ``<connect body1 body2 anchor>`` instead of sites."""
    import re

    from delta_arc.dynamics.nominal import PinocchioNominal

    site_path = mjcf.model_path("distributed", scene=False)
    text = site_path.read_text()
    lp = DeltaGeometry().lp

    def body_form(match):
        arm, side = match.group(2), match.group(3)
        return (
            f'<connect name="{match.group(1)}" class="delta" body1="rod_{arm}{side}" '
            f'body2="platform" anchor="0 0 {-lp:g}" />'
        )

    pattern = r'<connect name="(loop_(\d)(\w))" class="delta" site1="[^"]+" site2="[^"]+" />'
    body_text, count = re.subn(pattern, body_form, text)
    assert count == 6
    path = tmp_path / "delta_body_form.xml"
    path.write_text(body_text)
    body, site = Robot.from_mjcf(path), Robot.from_mjcf(site_path)
    q = np.array([0.2, 0.45, 0.3])
    np.testing.assert_allclose(body.complete(q), site.complete(q), atol=1e-9)
    a = PinocchioNominal(body).terms(q, np.ones(3))
    b = PinocchioNominal(site).terms(q, np.ones(3))
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-9 * np.abs(y).max())
