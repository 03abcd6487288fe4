import math

import numpy as np
import pytest

from delta_arc.errors import ConfigError
from delta_arc.robot.geometry import DeltaGeometry
from delta_arc.trajectory import FixedPoint, Helix, PickAndPlace, UnreachablePath

GEOMETRY = DeltaGeometry()


def central_differences(trajectory, t, h=1e-4):
    before = trajectory.joints(t - h).delta
    at = trajectory.joints(t).delta
    after = trajectory.joints(t + h).delta
    return (after - before) / (2 * h), (after - 2 * at + before) / h**2


@pytest.mark.parametrize("trajectory", [Helix(), PickAndPlace(), FixedPoint()])
def test_joint_rates_and_accelerations_are_exact_derivatives_of_the_ik(trajectory):
    t = np.linspace(0.31, 9.7, 23)
    ref = trajectory.joints(t)
    rate, accel = central_differences(trajectory, t)
    np.testing.assert_allclose(ref.delta_dot, rate, atol=1e-5)  # FD error ~ h^2 jerk
    np.testing.assert_allclose(ref.delta_ddot, accel, atol=2e-3)


@pytest.mark.parametrize("trajectory", [Helix(), PickAndPlace(), FixedPoint()])
def test_compiled_reference_equals_the_batched_closed_forms(trajectory):
    """The runner's compiled pass equals geometry's numpy IK, J^-1 p_dot and J_dot, to rounding."""
    t = np.linspace(0.0, 12.0, 2001)
    ref = trajectory.joints(t, GEOMETRY)
    p, p_dot, p_ddot = trajectory.platform(t)
    delta = GEOMETRY.inverse_kinematics(p)
    delta_dot = GEOMETRY.joint_rates(delta, p, p_dot)
    delta_ddot = GEOMETRY.joint_accelerations(delta, delta_dot, p, p_ddot)
    np.testing.assert_allclose(ref.delta, delta, rtol=0, atol=1e-13)
    np.testing.assert_allclose(ref.delta_dot, delta_dot, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref.delta_ddot, delta_ddot, rtol=0, atol=1e-10)
    assert np.array_equal(ref.p, p)


def test_compiled_reference_refuses_where_is_reachable_does():
    """Points in and out of the workspace: the first refused sample is the first unreachable."""
    rng = np.random.default_rng(3)
    points = rng.uniform([-0.35, -0.35, -0.65], [0.35, 0.35, -0.05], (4000, 3))
    ok = GEOMETRY.is_reachable(points)
    assert 0.2 < ok.mean() < 0.9  # both kinds are sampled
    for start in range(0, 4000, 400):
        chunk = points[start : start + 400]
        first_bad = int(np.flatnonzero(~ok[start : start + 400])[0])
        with pytest.raises(UnreachablePath) as info:
            _Points(chunk).joints(np.arange(len(chunk), dtype=float), GEOMETRY)
        assert info.value.time == first_bad
        np.testing.assert_array_equal(info.value.point, chunk[first_bad])


class _Points(Helix):
    """A 'path' through given points, one per unit of time, at rest."""

    def __init__(self, points):
        super().__init__()
        object.__setattr__(self, "_points", points)

    def platform(self, t):
        p = self._points[np.asarray(t, dtype=int)]
        return p, np.zeros_like(p), np.zeros_like(p)


def test_paper_helix_starts_where_the_paper_says():
    ref = Helix().joints(np.array([0.0, math.pi / 2]))
    np.testing.assert_allclose(ref.p[0], [0.1, 0.0, -0.4])
    np.testing.assert_allclose(ref.p[1], [0.0, 0.1, -0.41], atol=1e-12)  # depth grows 0.01 m


def test_helix_platform_derivatives_are_consistent():
    helix = Helix()
    t = np.linspace(0, 10, 7)
    h = 1e-5
    p, v, a = helix.platform(t)
    np.testing.assert_allclose(
        v, (helix.platform(t + h)[0] - helix.platform(t - h)[0]) / (2 * h), atol=1e-8
    )
    np.testing.assert_allclose(
        a, (helix.platform(t + h)[1] - helix.platform(t - h)[1]) / (2 * h), atol=1e-8
    )


def test_path_leaving_the_workspace_is_refused_with_first_time_and_point():
    helix = Helix(depth=0.4, descent=0.05)  # sinks 0.05 m/s: out of reach before 10 s
    t = np.linspace(0.0, 10.0, 1001)
    with pytest.raises(UnreachablePath) as info:
        helix.joints(t)
    err = info.value
    assert 0.0 < err.time < 10.0
    k = int(round(err.time / 0.01))
    np.testing.assert_allclose(err.point, helix.platform(t[k : k + 1])[0][0])
    assert not GEOMETRY.is_reachable(err.point)
    assert GEOMETRY.is_reachable(helix.platform(t[k - 1 : k])[0][0])
    assert f"t={err.time:.4f} s" in str(err)


def test_pick_and_place_visits_both_points_and_is_periodic():
    task = PickAndPlace()
    t = np.linspace(0.0, task.period, 2001)
    p, v, _ = task.platform(t)
    assert np.min(np.linalg.norm(p - np.array(task.pick), axis=1)) < 1e-9
    assert np.min(np.linalg.norm(p - np.array(task.place), axis=1)) < 1e-9
    assert p[:, 2].max() == pytest.approx(max(task.pick[2], task.place[2]) + task.lift)
    np.testing.assert_allclose(
        task.platform(np.array([0.3 + task.period]))[0], task.platform(np.array([0.3]))[0]
    )
    assert np.abs(v[0]).max() == 0.0  # starts at rest


def test_pick_and_place_is_continuous_in_position_velocity_and_acceleration_at_leg_joins():
    task = PickAndPlace()
    joins = np.cumsum([0.0] + [leg[2] for leg in task._waypoints])
    eps = 1e-9
    for t in joins[1:]:
        left = task.platform(np.array([t - eps]))
        right = task.platform(np.array([t + eps]))
        for a, b in zip(left, right, strict=True):
            np.testing.assert_allclose(a, b, atol=1e-6)


def test_fixed_point_holds_still():
    ref = FixedPoint((0.02, -0.03, -0.42)).joints(np.linspace(0, 1, 5))
    np.testing.assert_allclose(ref.delta_dot, 0.0, atol=1e-15)
    np.testing.assert_allclose(ref.delta, np.broadcast_to(ref.delta[0], ref.delta.shape))


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: Helix(depth=-0.4), "trajectory.depth"),
        (lambda: PickAndPlace(leg_time=0.0), "trajectory.leg_time"),
        (lambda: PickAndPlace(pick=(0.1, 0.05, -0.45)), "trajectory.place"),
        (lambda: FixedPoint((0.0, 0.0)), "trajectory.point"),
    ],
)
def test_invalid_trajectory_is_named(make, field):
    with pytest.raises((ConfigError, ValueError), match=field.split(".")[1]):
        make()


def test_pick_and_place_covers_the_end_of_every_cycle():
    """Times the modulo leaves a rounding short of a cycle's end are the last leg's end, not 0."""
    trajectory = PickAndPlace()
    t = np.concatenate([np.linspace(0.0, 12.0, 2001), np.nextafter(np.arange(1, 5) * 2.8, 0.0)])
    p, p_dot, _ = trajectory.platform(t)
    np.testing.assert_allclose(np.min(np.abs(p[:, 2])), 0.40, atol=1e-12)  # never the origin
    at_a = np.isclose(t % trajectory.period, 0.0) | np.isclose(t % trajectory.period, 2.8)
    np.testing.assert_allclose(p[at_a], np.tile(trajectory.pick, (at_a.sum(), 1)), atol=1e-12)
    np.testing.assert_allclose(p_dot[at_a], 0.0, atol=1e-9)
