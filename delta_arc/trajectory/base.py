"""The trajectory protocol: a path p_d(t) mapped to delta_d, delta_d_dot, delta_d_ddot exactly.

The joint-space references come from closed-form IK, ``delta_dot = J^-1 p_dot`` and
``delta_ddot = J^-1 (p_ddot - J_dot delta_dot)``: no finite differences. A path is sampled on the
run's control grid before the run and refused, with its first unreachable time and point, if it
leaves the workspace.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from delta_arc.errors import (
    ConfigError,
    ConfigurationOutsideWorkspace,
    ShapeError,
    UnreachablePath,
)
from delta_arc.robot.geometry import DeltaGeometry


class JointReference(NamedTuple):
    """Desired motion sampled at times t.

    Attributes:
        t: (T,) times [s].
        p: (T, 3) platform position [m].
        delta: (T, 3) joint angles [rad].
        delta_dot: (T, 3) joint rates [rad/s].
        delta_ddot: (T, 3) joint accelerations [rad/s^2].
    """

    t: np.ndarray
    p: np.ndarray
    delta: np.ndarray
    delta_dot: np.ndarray
    delta_ddot: np.ndarray


class Trajectory(ABC):
    """A smooth Cartesian path of the platform centre, p_d(t) with its two time derivatives."""

    @abstractmethod
    def platform(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """p, p_dot, p_ddot at times t, each (T, 3) [m, m/s, m/s^2]."""

    def joints(self, t, geometry: DeltaGeometry | None = None) -> JointReference:
        """The joint-space reference at times t.

        Args:
            t: (T,) sample times [s].
            geometry: The robot.

        Raises:
            UnreachablePath: With the first unreachable time and point.
        """
        from delta_arc.robot.kinematics import path_reference

        geometry = geometry or DeltaGeometry()
        t = np.atleast_1d(np.asarray(t, dtype=float))
        p, p_dot, p_ddot = (_samples(x, len(t)) for x in self.platform(t))
        delta, delta_dot, delta_ddot = (np.empty((len(t), 3)) for _ in range(3))
        k = path_reference(
            p, p_dot, p_ddot, geometry.scalar().params, delta, delta_dot, delta_ddot
        )  # the closed forms, compiled: one pass over the samples
        if k >= 0:
            raise UnreachablePath(p[k], geometry.workspace_description, t[k])
        return JointReference(t, p, delta, delta_dot, delta_ddot)

    def reference(self, t, geometry: DeltaGeometry) -> JointReference:
        """What the runner samples: the joint-space reference on the control grid (`joints`).

        The runner evaluates a trajectory ahead of the loop, block by block; this is its whole
        protocol (there is no per-tick call, so any Python code may compute it).
        """
        return self.joints(t, geometry)


def _samples(x, n: int) -> np.ndarray:
    """A path's (T, 3) samples as the contiguous float64 array the kernels take."""
    arr = np.ascontiguousarray(x, dtype=np.float64)
    if arr.shape != (n, 3):
        raise ShapeError("Trajectory.platform", arr.shape, f"({n}, 3)")
    return arr


class JointTrajectory(Trajectory):
    """A reference given in joint space: implement `joint_reference`; p_d follows by FK.

    On a generic robot (a `delta_arc.Robot`), p_d comes from `end_effector_path`.
    """

    def end_effector_path(self, robot, t: np.ndarray) -> np.ndarray:
        """(T, 3) p_d on a generic robot: its forward kinematics at every sample.

        Override it with a cheaper path (`JointWaypoints` interpolates samples).
        """
        q = self.joint_reference(np.asarray(t, dtype=float))[0]
        return np.array([robot.fk(x) for x in q])

    @abstractmethod
    def joint_reference(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """delta_d, delta_d_dot, delta_d_ddot at times t, each (T, 3) [rad, rad/s, rad/s^2]."""

    def platform(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Not used: a joint-space reference has no Cartesian derivatives of its own."""
        raise ConfigError(
            f"{type(self).__name__}.platform",
            "called",
            "joints(t, geometry): a joint-space "
            "reference has p_d only by forward kinematics, through the robot's geometry",
        )

    def joints(self, t, geometry: DeltaGeometry | None = None) -> JointReference:
        """The reference at times t, with p by forward kinematics.

        Raises:
            ShapeError: If `joint_reference` returns arrays not of shape (T, 3).
            UnreachablePath: If the angles leave the workspace (with the first such time).
        """
        geometry = geometry or DeltaGeometry()
        t = np.atleast_1d(np.asarray(t, dtype=float))
        arrays = [np.asarray(x, dtype=float) for x in self.joint_reference(t)]
        n = 3 if isinstance(geometry, DeltaGeometry) else int(geometry.n_actuated)
        for name, x in zip(("delta_d", "delta_d_dot", "delta_d_ddot"), arrays, strict=True):
            if x.shape != (len(t), n):
                raise ShapeError(
                    f"{type(self).__name__}.joint_reference {name}", x.shape, f"(T, {n})"
                )
        delta, delta_dot, delta_ddot = arrays
        if not isinstance(geometry, DeltaGeometry):  # a generic robot: its numerical FK
            return JointReference(
                t, self.end_effector_path(geometry, t), delta, delta_dot, delta_ddot
            )
        try:
            p = geometry.forward_kinematics(delta)
        except ConfigurationOutsideWorkspace as exc:
            bad = np.flatnonzero(~np.isfinite(delta).all(axis=1))
            k = int(bad[0]) if bad.size else 0
            raise UnreachablePath(np.full(3, np.nan), exc.reason, t[k]) from None
        return JointReference(t, p, delta, delta_dot, delta_ddot)
