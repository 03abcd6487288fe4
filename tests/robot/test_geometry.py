import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from delta_arc.errors import ConfigError, ShapeError, UnassemblableConfiguration, UnreachablePoint
from delta_arc.robot.geometry import HOME_DELTA, DeltaGeometry

GEOMETRY = DeltaGeometry()


def random_reachable_points(n, seed=0):
    rng = np.random.default_rng(seed)
    pts = np.column_stack(
        [
            rng.uniform(-0.2, 0.2, 4 * n),
            rng.uniform(-0.2, 0.2, 4 * n),
            rng.uniform(-0.5, -0.25, 4 * n),
        ]
    )
    pts = pts[GEOMETRY.is_reachable(pts)]
    assert len(pts) >= n, "the sampling box should be mostly reachable"
    return pts[:n]


def test_home_angles_put_platform_at_paper_point():
    np.testing.assert_allclose(GEOMETRY.home_position(), [0.0, 0.0, -0.370], atol=1e-4)


def test_ik_of_paper_start_point_is_paper_home_angle():
    np.testing.assert_allclose(GEOMETRY.inverse_kinematics([0, 0, -0.370]), HOME_DELTA, atol=1e-4)


def test_fk_inverts_ik_on_random_reachable_points():
    pts = random_reachable_points(200)
    np.testing.assert_allclose(
        GEOMETRY.forward_kinematics(GEOMETRY.inverse_kinematics(pts)), pts, atol=1e-12
    )


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-0.5, 1.2), min_size=3, max_size=3))
def test_ik_inverts_fk_on_random_reachable_angles(delta):
    delta = np.array(delta)
    try:
        p = GEOMETRY.forward_kinematics(delta)
    except UnassemblableConfiguration:
        return
    if not GEOMETRY.is_reachable(p):
        return
    np.testing.assert_allclose(GEOMETRY.inverse_kinematics(p), delta, atol=1e-10)


def test_batched_kinematics_equal_one_by_one():
    pts = random_reachable_points(20, seed=1).reshape(4, 5, 3)
    batched = GEOMETRY.inverse_kinematics(pts)
    assert batched.shape == (4, 5, 3)
    single = np.array([[GEOMETRY.inverse_kinematics(p) for p in row] for row in pts])
    np.testing.assert_array_equal(batched, single)
    jac = GEOMETRY.jacobian(batched)
    assert jac.shape == (4, 5, 3, 3)
    np.testing.assert_allclose(jac[2, 3], GEOMETRY.jacobian(batched[2, 3]), atol=1e-15)


def test_jacobian_matches_finite_differences_of_fk():
    h = 1e-6
    for p in random_reachable_points(20, seed=2):
        delta = GEOMETRY.inverse_kinematics(p)
        numeric = np.column_stack(
            [
                (
                    GEOMETRY.forward_kinematics(delta + h * e)
                    - GEOMETRY.forward_kinematics(delta - h * e)
                )
                / (2 * h)
                for e in np.eye(3)
            ]
        )
        np.testing.assert_allclose(GEOMETRY.jacobian(delta), numeric, atol=1e-8)


def test_jacobian_rate_matches_finite_differences_along_a_motion():
    rng = np.random.default_rng(3)
    h = 1e-6
    for p in random_reachable_points(20, seed=3):
        delta = GEOMETRY.inverse_kinematics(p)
        rate = rng.normal(size=3)
        _, jac_dot = GEOMETRY.jacobian_and_rate(delta, rate)
        numeric = (GEOMETRY.jacobian(delta + h * rate) - GEOMETRY.jacobian(delta - h * rate)) / (
            2 * h
        )
        np.testing.assert_allclose(jac_dot, numeric, atol=1e-7)


def test_inverse_jacobian_inverts_jacobian():
    delta = GEOMETRY.inverse_kinematics(random_reachable_points(10, seed=4))
    np.testing.assert_allclose(
        GEOMETRY.inverse_jacobian(delta) @ GEOMETRY.jacobian(delta),
        np.broadcast_to(np.eye(3), (10, 3, 3)),
        atol=1e-12,
    )


def test_joint_rates_and_accelerations_follow_a_cartesian_path():
    # A helix p(t); delta(t) by IK; compare with central differences of IK.
    def path(t):
        return np.array([0.1 * math.cos(t), 0.1 * math.sin(t), -0.4 - 0.02 * t / math.pi])

    def vel(t):
        return np.array([-0.1 * math.sin(t), 0.1 * math.cos(t), -0.02 / math.pi])

    def acc(t):
        return np.array([-0.1 * math.cos(t), -0.1 * math.sin(t), 0.0])

    h = 1e-4
    for t in (0.0, 1.3, 4.0):
        delta = GEOMETRY.inverse_kinematics(path(t))
        rate = GEOMETRY.joint_rates(delta, path(t), vel(t))
        accel = GEOMETRY.joint_accelerations(delta, rate, path(t), acc(t))
        ik = [GEOMETRY.inverse_kinematics(path(t + k * h)) for k in (-1, 0, 1)]
        np.testing.assert_allclose(rate, (ik[2] - ik[0]) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(accel, (ik[2] - 2 * ik[1] + ik[0]) / h**2, atol=1e-4)


def test_unreachable_target_raises_with_the_point():
    with pytest.raises(UnreachablePoint) as info:
        GEOMETRY.inverse_kinematics([[0, 0, -0.4], [0.0, 0.0, -0.9]])
    np.testing.assert_array_equal(info.value.point, [0.0, 0.0, -0.9])
    assert "-0.9000" in str(info.value) and "workspace" in str(info.value)


def test_point_above_the_base_is_unreachable():
    assert not GEOMETRY.is_reachable(np.array([0.0, 0.0, 0.3]))


def test_unassemblable_angles_raise_with_the_angles():
    with pytest.raises(UnassemblableConfiguration) as info:
        # Arm 3 folded back over the base (outside the joint range) leaves no assembly.
        GEOMETRY.forward_kinematics([0.72498604, -0.73087548, 3.12406216])
    assert info.value.delta.shape == (3,)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("la", 0.0),
        ("lp", -0.4),
        ("rf", 0.0),
        ("rm", -1.0),
        ("parallelogram_width", 0.0),
        ("ma", 0.0),
        ("mp", -0.2),
        ("mo", 0.0),
        ("lp", 0.25),  # shorter than la + |rf - rm| = 0.27: cannot reach
        ("parallelogram_width", 0.2),  # wider than 2 rm
        ("delta_max", -1.2),  # below delta_min
        ("singularity_margin", 0.9),
        ("la", math.nan),
    ],
)
def test_invalid_geometry_field_is_named_with_value_and_allowed_range(field, value):
    with pytest.raises(ConfigError) as info:
        DeltaGeometry(**{field: value})
    assert info.value.field == f"geometry.{field}"
    message = str(info.value)
    assert f"geometry.{field}=" in message and "expected" in message


def test_geometry_is_frozen():
    with pytest.raises(AttributeError):
        GEOMETRY.la = 1.0  # type: ignore[misc]


def test_wrong_shape_raises_shape_error():
    with pytest.raises(ShapeError):
        GEOMETRY.inverse_kinematics([0.0, -0.4])
    with pytest.raises(ShapeError):
        GEOMETRY.forward_kinematics(np.zeros((2, 4)))
    kernel = GEOMETRY.scalar()  # the compiled kernels check no shape: the wrapper must
    for bad in ([0.3, 0.3], [0.3] * 4):
        with pytest.raises(ShapeError, match="delta"):
            kernel.forward(bad)
    with pytest.raises(ShapeError, match="delta_dot"):
        kernel.jacobians([0.3] * 3, [0.0])
