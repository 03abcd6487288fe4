"""Waypoints in joint space, and task-space waypoints through a robot's numerical IK.

`JointWaypoints` is a reference given directly in the actuated joints: a quintic spline through
(t_k, q_k) with zero velocity and acceleration at the ends, as `Waypoints` is in task space.
From a CSV file the columns are ``t, q1, ..., qn`` (seconds and radians, or metres for a slide
joint; a header line is optional), n the robot's number of actuated joints.

On a robot other than the Delta (a `delta_arc.Robot`), the end effector's desired position
p_d(t), which the log and the Cartesian error use, is the forward kinematics evaluated every
`FK_STEP` seconds and interpolated by a cubic spline (the numerical forward kinematics costs
about a millisecond a point). `task_waypoints_in_joints` turns a task-space `Waypoints` into
joint waypoints: the task-space spline sampled every `IK_STEP` seconds, each sample through the
robot's inverse kinematics (warm-started from the previous one), a quintic through those.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from delta_arc.errors import UnreachablePoint
from delta_arc.trajectory.base import JointTrajectory, UnreachablePath
from delta_arc.trajectory.waypoints import checked_waypoints, quintic, read_csv_rows

#: Spacing of the forward-kinematics samples behind p_d on a generic robot [s].
FK_STEP = 0.01
#: Spacing of the inverse-kinematics samples of a task-space path on a generic robot [s].
IK_STEP = 0.01


@dataclass(frozen=True)
class JointWaypoints(JointTrajectory):
    """A joint-space path through waypoints (see the module docstring).

    Attributes:
        times: (N,) strictly increasing times [s], N >= 2.
        positions: (N, n) actuated joint positions [rad or m].
    """

    times: np.ndarray
    positions: np.ndarray
    _spline: Any = field(init=False, repr=False, compare=False)
    _fk: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self) -> None:
        t, q = checked_waypoints(self.times, self.positions, None, "positions")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "positions", q)
        object.__setattr__(self, "_spline", quintic(t, q))

    @property
    def n(self) -> int:
        """Number of actuated joints."""
        return int(self.positions.shape[1])

    @classmethod
    def from_csv(cls, path: str | Path, n: int) -> JointWaypoints:
        """Reads ``t, q1, ..., qn`` rows (header optional).

        Raises:
            ConfigError: For a missing or unreadable file, or a row that is not n + 1 numbers
                (the message names the row and the robot's n).
        """
        wanted = f"rows of {n + 1} numbers t, q1..q{n} (the robot has {n} actuated joints)"
        data = read_csv_rows(path, n + 1, wanted, f"at least two {wanted}")
        return cls(data[:, 0], data[:, 1:])

    def joint_reference(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_d, q_d_dot, q_d_ddot (held at the end waypoints outside [t_0, t_N])."""
        t = np.asarray(t, dtype=float)
        tc = np.clip(t, self.times[0], self.times[-1])
        q, q_dot, q_ddot = self._spline(tc), self._spline(tc, 1), self._spline(tc, 2)
        outside = (t < self.times[0]) | (t > self.times[-1])
        q_dot[outside] = 0.0
        q_ddot[outside] = 0.0
        return q, q_dot, q_ddot

    def end_effector_path(self, robot, t: np.ndarray) -> np.ndarray:
        """(T, 3) p_d at times t on a generic robot: FK every `FK_STEP`, a cubic through it."""
        from scipy.interpolate import CubicSpline

        spline = self._fk.get(id(robot))
        if spline is None:
            t0, t1 = float(self.times[0]), float(self.times[-1])
            grid = np.linspace(t0, t1, max(2, int(np.ceil((t1 - t0) / FK_STEP)) + 1))
            q = self._spline(grid)
            spline = CubicSpline(grid, np.array([robot.fk(x) for x in q]), axis=0)
            self._fk[id(robot)] = spline
        return spline(np.clip(np.asarray(t, dtype=float), self.times[0], self.times[-1]))


def task_waypoints_in_joints(waypoints, robot) -> JointWaypoints:
    """A task-space `Waypoints` as joint waypoints of ``robot`` (module docstring).

    Raises:
        UnreachablePath: With the first sample time whose point the robot cannot reach.
    """
    t0, t1 = float(waypoints.times[0]), float(waypoints.times[-1])
    grid = np.unique(
        np.concatenate(
            [np.linspace(t0, t1, max(2, int(np.ceil((t1 - t0) / IK_STEP)) + 1)), waypoints.times]
        )
    )
    points = waypoints.platform(grid)[0]
    q = None
    solved = []
    for time, point in zip(grid, points, strict=True):
        try:
            q = robot.ik(point, q)
        except UnreachablePoint as exc:
            raise UnreachablePath(point, exc.workspace, time) from None
        solved.append(q)
    return JointWaypoints(grid, np.array(solved))


__all__ = ["FK_STEP", "IK_STEP", "JointWaypoints", "task_waypoints_in_joints"]
