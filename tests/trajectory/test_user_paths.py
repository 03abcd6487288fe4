"""Users' paths: waypoints through a quintic spline (C2 everywhere), and joint-space references."""

import numpy as np
import pytest

from delta_arc.errors import ConfigError, ShapeError
from delta_arc.sim import runner
from delta_arc.sim import scenario as sc
from delta_arc.trajectory import JointTrajectory, Waypoints

CSV = "t,x,y,z\n0.0,0.0,0.0,-0.37\n0.5,0.05,0.0,-0.40\n1.0,0.05,0.05,-0.42\n1.5,0.0,0.0,-0.38\n"


def test_the_path_passes_through_every_waypoint_and_starts_and_ends_at_rest(tmp_path):
    (tmp_path / "w.csv").write_text(CSV)
    w = Waypoints.from_csv(tmp_path / "w.csv")
    p, p_dot, p_ddot = w.platform(w.times)
    np.testing.assert_allclose(p, w.points, atol=1e-12)
    for end in (0, -1):
        np.testing.assert_allclose(p_dot[end], 0.0, atol=1e-9)
        np.testing.assert_allclose(p_ddot[end], 0.0, atol=1e-6)


def test_position_velocity_and_acceleration_are_continuous_across_knots_and_holds(tmp_path):
    (tmp_path / "w.csv").write_text(CSV)
    w = Waypoints.from_csv(tmp_path / "w.csv")
    h = 1e-7
    for knot in [*w.times, -0.2, 2.0]:
        before, after = w.platform(np.array([knot - h])), w.platform(np.array([knot + h]))
        for a, b, tol in zip(before, after, (1e-6, 1e-5, 1e-3), strict=True):
            np.testing.assert_allclose(a, b, atol=tol)
    # p_dot is the derivative of p, p_ddot of p_dot (the spline's own derivatives).
    t = np.linspace(0.1, 1.4, 50)
    p, p_dot, p_ddot = w.platform(t)
    np.testing.assert_allclose(np.gradient(p, t, axis=0)[1:-1], p_dot[1:-1], atol=2e-3)
    np.testing.assert_allclose(np.gradient(p_dot, t, axis=0)[1:-1], p_ddot[1:-1], atol=5e-2)


def test_a_scenario_runs_a_waypoint_file_named_relative_to_itself(tmp_path):
    (tmp_path / "w.csv").write_text(CSV)
    (tmp_path / "s.toml").write_text(
        '[run]\nduration = 0.5\n[trajectory]\nkind = "waypoints"\nfile = "w.csv"\n'
        "[initial]\ndelta = [0.3322, 0.3322, 0.3322]\n"
    )
    s = sc.load(tmp_path / "s.toml")
    assert s.trajectory.file == str(tmp_path / "w.csv")
    result = runner.run(s)
    assert not result.summary["diverged"]
    np.testing.assert_allclose(result.log["platform_pos_d"][0], [0.0, 0.0, -0.37], atol=1e-9)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("t,x,y,z\n0,0,0,-0.4\n", "at least two waypoint rows"),
        ("0,0,0,-0.4\n0,0.1,0,-0.4\n", r"t\[1\]=0"),
        ("0,0,0,-0.4\n1,0.1,-0.4\n", "rows of four numbers"),
        ("0,0,0,-0.4\n1,a,0,-0.4\n", "rows of four numbers"),
    ],
)
def test_a_bad_waypoint_file_is_refused_in_one_line(tmp_path, text, message):
    (tmp_path / "w.csv").write_text(text)
    with pytest.raises(ConfigError, match=message) as info:
        Waypoints.from_csv(tmp_path / "w.csv")
    assert "\n" not in str(info.value)


def test_waypoints_without_a_file_are_refused():
    with pytest.raises(ConfigError, match="trajectory.file"):
        sc.load("paper").with_overrides({"trajectory.kind": "waypoints"})


class Sway(JointTrajectory):
    """A user's joint-space reference: each arm swings about the home angle."""

    def joint_reference(self, t):
        w = 2 * np.pi * 0.5
        phase = np.array([0.0, 2.0, 4.0])
        arg = w * t[:, None] + phase
        return (
            0.3322 + 0.05 * np.sin(arg),
            0.05 * w * np.cos(arg),
            -0.05 * w**2 * np.sin(arg),
        )


def test_a_users_joint_space_reference_runs_with_its_platform_path_by_fk():
    s = sc.load("paper").with_overrides({"run.duration": 1.2})
    result = runner.run(s, trajectory=Sway())
    assert not result.summary["diverged"] and result.summary["loop"] == "compiled"
    log = result.log
    start = 0.3322 + 0.05 * np.sin([0.0, 2.0, 4.0])
    np.testing.assert_allclose(log["delta_d"][0], start, atol=1e-12)
    np.testing.assert_allclose(
        log["platform_pos_d"], s.robot().forward_kinematics(log["delta_d"]), atol=1e-12
    )
    assert result.summary["max_joint_error_rad_after_1s"] < 0.05


def test_a_joint_reference_of_the_wrong_shape_is_refused_naming_the_class():
    class Flat(JointTrajectory):
        def joint_reference(self, t):
            return np.zeros(len(t)), np.zeros(len(t)), np.zeros(len(t))

    with pytest.raises(ShapeError, match="Flat.joint_reference delta_d"):
        Flat().joints(np.zeros(4))


def test_the_quintic_as_piecewise_polynomials_equals_its_b_spline_to_rounding():
    from scipy.interpolate import make_interp_spline

    from delta_arc.trajectory.waypoints import quintic

    t = np.array([0.0, 0.4, 1.1, 1.5, 2.3])
    x = np.array([[0.1, -0.2], [0.3, 0.0], [-0.1, 0.4], [0.2, 0.1], [0.0, -0.3]])
    ends = [(1, np.zeros(2)), (2, np.zeros(2))]
    spline = make_interp_spline(t, x, k=5, bc_type=(ends, ends), axis=0)
    samples = np.linspace(0.0, 2.3, 997)
    fast = quintic(t, x)
    for nu, scale in ((0, 1.0), (1, 10.0), (2, 100.0)):
        np.testing.assert_allclose(
            fast(samples, nu), spline(samples, nu), rtol=0, atol=1e-13 * scale
        )
