"""Desired motions: a Cartesian path p_d(t) mapped to delta_d, delta_d_dot, delta_d_ddot exactly.

The joint-space references come from closed-form IK, ``delta_dot = J^-1 p_dot`` and
``delta_ddot = J^-1 (p_ddot - J_dot delta_dot)``: no finite differences. A path is sampled on the
run's control grid before the run and refused, with its first unreachable time and point, if it
leaves the workspace.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from delta_arc import _validate as v
from delta_arc.errors import ConfigError, UnreachablePoint
from delta_arc.geometry import DeltaGeometry


class UnreachablePath(UnreachablePoint):
    """A desired path that leaves the workspace.

    Attributes:
        time: The first sampled time at which the path is unreachable [s].
    """

    def __init__(self, point, workspace: str, time: float) -> None:
        self.time = float(time)
        super().__init__(point, f"the path leaves it at t={self.time:.4f} s; {workspace}")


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
        geometry = geometry or DeltaGeometry()
        t = np.atleast_1d(np.asarray(t, dtype=float))
        p, p_dot, p_ddot = self.platform(t)
        ok = geometry.is_reachable(p)
        if not np.all(ok):
            k = int(np.flatnonzero(~ok)[0])
            raise UnreachablePath(p[k], geometry.workspace_description, t[k])
        delta = geometry.inverse_kinematics(p)
        delta_dot = geometry.joint_rates(delta, p, p_dot)
        delta_ddot = geometry.joint_accelerations(delta, delta_dot, p, p_ddot)
        return JointReference(t, p, delta, delta_dot, delta_ddot)


@dataclass(frozen=True)
class Helix(Trajectory):
    """The paper's path: ``p_d = [r cos(w t), r sin(w t), -(depth + descent t)]`` (section 5.1).

    The default descent is the paper's 0.02 / pi m/s; its sign (the depth grows) is the
    paper-notes reading of an ambiguous extraction.

    Attributes:
        radius: r [m].
        omega: w [rad/s].
        depth: Depth below the base at t = 0 [m] (positive down).
        descent: Rate at which the depth grows [m/s].
    """

    radius: float = 0.1
    omega: float = 1.0
    depth: float = 0.4
    descent: float = 0.02 / math.pi

    def __post_init__(self) -> None:
        v.non_negative("trajectory.radius", self.radius)
        v.finite("trajectory.omega", self.omega)
        v.positive("trajectory.depth", self.depth)
        v.finite("trajectory.descent", self.descent)

    def platform(self, t):
        """See `Trajectory.platform`."""
        t = np.asarray(t, dtype=float)
        r, w = self.radius, self.omega
        c, s = np.cos(w * t), np.sin(w * t)
        zeros = np.zeros_like(t)
        p = np.column_stack([r * c, r * s, -(self.depth + self.descent * t)])
        p_dot = np.column_stack([-r * w * s, r * w * c, np.full_like(t, -self.descent)])
        p_ddot = np.column_stack([-r * w * w * c, -r * w * w * s, zeros])
        return p, p_dot, p_ddot


@dataclass(frozen=True)
class FixedPoint(Trajectory):
    """Hold the platform at one point.

    Attributes:
        point: (3,) platform position [m].
    """

    point: tuple[float, float, float] = (0.0, 0.0, -0.4)

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", tuple(v.vector("trajectory.point", self.point)))

    def platform(self, t):
        """See `Trajectory.platform`."""
        n = np.size(t)
        p = np.tile(np.asarray(self.point), (n, 1))
        return p, np.zeros((n, 3)), np.zeros((n, 3))


@dataclass(frozen=True)
class PickAndPlace(Trajectory):
    """A typical Delta task: pick at A, lift, carry over, lower to B, and back, periodically.

    Each leg (lift, carry, lower, pause) follows a quintic time scaling, so position, velocity
    and acceleration are continuous; one cycle goes A -> B -> A.

    Attributes:
        pick: (3,) pick point A [m].
        place: (3,) place point B [m].
        lift: Height of the carry above the higher of A and B [m].
        leg_time: Duration of each lift / carry / lower leg [s].
        dwell: Pause at A and at B [s].
    """

    pick: tuple[float, float, float] = (-0.1, 0.0, -0.45)
    place: tuple[float, float, float] = (0.1, 0.05, -0.45)
    lift: float = 0.05
    leg_time: float = 0.4
    dwell: float = 0.2
    _waypoints: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        a = v.vector("trajectory.pick", self.pick)
        b = v.vector("trajectory.place", self.place)
        object.__setattr__(self, "pick", tuple(a))
        object.__setattr__(self, "place", tuple(b))
        v.positive("trajectory.lift", self.lift)
        v.positive("trajectory.leg_time", self.leg_time)
        v.non_negative("trajectory.dwell", self.dwell)
        if np.allclose(a, b):
            raise ConfigError("trajectory.place", self.place, "a point other than the pick point")
        top = max(a[2], b[2]) + self.lift
        up_a, up_b = np.array([a[0], a[1], top]), np.array([b[0], b[1], top])
        # Legs of one cycle: (start, end, duration); a dwell is a leg that stays put.
        legs = [
            (a, a, self.dwell),
            (a, up_a, self.leg_time),
            (up_a, up_b, self.leg_time),
            (up_b, b, self.leg_time),
            (b, b, self.dwell),
            (b, up_b, self.leg_time),
            (up_b, up_a, self.leg_time),
            (up_a, a, self.leg_time),
        ]
        object.__setattr__(self, "_waypoints", legs)

    @property
    def period(self) -> float:
        """Duration of one A -> B -> A cycle [s]."""
        return 2 * self.dwell + 6 * self.leg_time

    def platform(self, t):
        """See `Trajectory.platform`."""
        t = np.asarray(t, dtype=float) % self.period
        p, p_dot, p_ddot = (np.zeros((t.size, 3)) for _ in range(3))
        start = 0.0
        for a, b, duration in self._waypoints:
            if duration <= 0.0:
                continue
            mask = (t >= start) & (t < start + duration)
            tau = (t[mask] - start) / duration
            s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
            ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration
            dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / duration**2
            delta = b - a
            p[mask] = a + s[:, None] * delta
            p_dot[mask] = ds[:, None] * delta
            p_ddot[mask] = dds[:, None] * delta
            start += duration
        return p, p_dot, p_ddot


TRAJECTORIES = {"helix": Helix, "pick_and_place": PickAndPlace, "fixed_point": FixedPoint}
