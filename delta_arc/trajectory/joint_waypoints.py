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

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from delta_arc.errors import ConfigError, UnreachablePoint
from delta_arc.trajectory.base import JointTrajectory, UnreachablePath

#: Spacing of the forward-kinematics samples behind p_d on a generic robot [s].
FK_STEP = 0.01
#: Spacing of the inverse-kinematics samples of a task-space path on a generic robot [s].
IK_STEP = 0.01


def _quintic(t: np.ndarray, x: np.ndarray):
    """A quintic spline through (t, x) with zero first and second derivatives at both ends."""
    from scipy.interpolate import make_interp_spline

    n = x.shape[1]
    ends = [(1, np.zeros(n)), (2, np.zeros(n))]
    if len(t) < 3:  # two knots leave a quintic no room for four end conditions
        t = np.array([t[0], 0.5 * (t[0] + t[1]), t[1]])
        x = np.array([x[0], 0.5 * (x[0] + x[1]), x[1]])
    return make_interp_spline(t, x, k=5, bc_type=(ends, ends), axis=0)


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
        t = np.asarray(self.times, dtype=float)
        q = np.asarray(self.positions, dtype=float)
        if t.ndim != 1 or len(t) < 2:
            raise ConfigError("trajectory.waypoints", t.shape, "at least two waypoints")
        if q.ndim != 2 or q.shape[0] != len(t):
            raise ConfigError("trajectory.waypoints", q.shape, f"positions of shape ({len(t)}, n)")
        if not (np.isfinite(t).all() and np.isfinite(q).all()):
            raise ConfigError("trajectory.waypoints", "non-finite", "finite times and positions")
        if np.any(np.diff(t) <= 0):
            k = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise ConfigError(
                "trajectory.waypoints", f"t[{k + 1}]={t[k + 1]:g}", f"> t[{k}]={t[k]:g} s"
            )
        t.setflags(write=False)
        q.setflags(write=False)
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "positions", q)
        object.__setattr__(self, "_spline", _quintic(t, q))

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
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(
                "trajectory.file", str(path), f"a readable CSV file ({exc})"
            ) from None
        wanted = f"rows of {n + 1} numbers t, q1..q{n} (the robot has {n} actuated joints)"
        rows = []
        for k, row in enumerate(csv.reader(text.splitlines()), start=1):
            if not row or all(not c.strip() for c in row):
                continue
            try:
                values = [float(c) for c in row]
            except ValueError:
                if k == 1:
                    continue  # the header
                raise ConfigError("trajectory.file", f"{path}:{k}", wanted) from None
            if len(values) != n + 1:
                raise ConfigError(
                    "trajectory.file", f"{path}:{k} has {len(values)} columns", wanted
                )
            rows.append(values)
        if len(rows) < 2:
            raise ConfigError("trajectory.file", str(path), f"at least two {wanted}")
        data = np.array(rows)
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
