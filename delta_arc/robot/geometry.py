"""Closed-form kinematics of the Delta robot (paper Appendix A): IK, FK, Jacobian and its rate.

Conventions (base frame at the centre of the fixed platform, z up):

- Arm i (code index 0, 1, 2 for the paper's i = 1, 2, 3) sits at azimuth
  ``alpha_i = pi/6 + 2 pi i / 3`` with ``R_i = Rz(alpha_i)``. Its active hinge is at
  ``R_i [rf, 0, 0]`` with its axis along the arm frame's y (tangential) axis.
- ``delta_i`` is the angle of active arm i below the base plane (positive downward), so the elbow
  is at ``R_i [rf + la cos delta_i, 0, -la sin delta_i]``.
- The platform centre p is at distance ``lp`` from the *offset* elbow
  ``c_i = R_i [rf - rm + la cos delta_i, 0, -la sin delta_i]`` (the platform radius folded into the
  base offset, as the paper's appendix does implicitly).
- Inverse kinematics takes the elbow-out branch ``delta = phi + arccos(K / R)`` (the branch that
  gives the paper's home angle 0.3322 rad for p = (0, 0, -0.370)); forward kinematics the
  assembly below the base (smaller z).

Every function accepts batches: arrays of shape (..., 3) give results of shape (..., 3) or
(..., 3, 3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from delta_arc import _validate as v
from delta_arc.errors import (
    ConfigError,
    ShapeError,
    UnassemblableConfiguration,
    UnreachablePoint,
)

if TYPE_CHECKING:
    from delta_arc.robot.kinematics import ScalarKinematics

#: Arm azimuths alpha_i = pi/6 + 2 pi i / 3 for i = 1, 2, 3 [rad].
ARM_AZIMUTHS = np.array([math.pi / 6 + 2 * math.pi * i / 3 for i in (1, 2, 3)])
ARM_AZIMUTHS.setflags(write=False)

#: Standard gravity used by the paper [m/s^2].
GRAVITY = 9.8

#: Joint angles of the paper's initial state, which put the platform at (0, 0, -0.370) m [rad].
HOME_DELTA = 0.3322


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


#: (3, 3, 3) stack of R_i = Rz(alpha_i).
ARM_ROTATIONS = np.stack([_rz(a) for a in ARM_AZIMUTHS])
ARM_ROTATIONS.setflags(write=False)


@dataclass(frozen=True)
class DeltaGeometry:
    """Dimensions and masses of the Delta robot; defaults are the paper's (section 5.1).

    Attributes:
        la: Active (upper) arm length [m].
        lp: Passive arm (parallelogram rod) length [m].
        rf: Fixed platform radius: base centre to active hinge [m].
        rm: Moving platform radius: platform centre to rod attachment midpoint [m].
        parallelogram_width: Distance between the two rods of one parallelogram [m].
        ma: Mass of one active arm [kg].
        mp: Mass of one passive arm (both rods of a parallelogram together) [kg].
        mo: Nominal mass of the moving platform [kg].
        delta_min: Lowest allowed active joint angle (arm raised) [rad].
        delta_max: Highest allowed active joint angle (arm lowered) [rad].
        singularity_margin: Smallest allowed |sin| of the angle between an upper arm and its
            forearm, and smallest allowed |det| of the unit-row constraint matrix; keeps the
            workspace away from the serial and parallel singularities [-].
    """

    la: float = 0.2
    lp: float = 0.4
    rf: float = 0.15
    rm: float = 0.08
    parallelogram_width: float = 0.05
    ma: float = 0.2
    mp: float = 0.2
    mo: float = 0.3
    delta_min: float = -math.pi / 3
    delta_max: float = math.pi / 2
    singularity_margin: float = 0.05
    _rotations: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("la", "lp", "rf", "rm", "parallelogram_width", "ma", "mp", "mo"):
            v.positive(f"geometry.{name}", getattr(self, name))
        reach = self.la + abs(self.rf - self.rm)
        if self.lp <= reach:
            raise ConfigError(
                "geometry.lp",
                self.lp,
                f"> la + |rf - rm| = {reach:g} m",
                "a shorter forearm cannot assemble the platform for every arm angle",
            )
        if self.parallelogram_width >= 2 * self.rm:
            raise ConfigError(
                "geometry.parallelogram_width",
                self.parallelogram_width,
                f"< 2 rm = {2 * self.rm:g} m",
                "wider parallelograms collide with each other at the platform",
            )
        v.in_range("geometry.delta_min", self.delta_min, -math.pi / 2, math.pi / 2)
        v.in_range("geometry.delta_max", self.delta_max, -math.pi / 2, math.pi)
        if self.delta_max <= self.delta_min:
            raise ConfigError(
                "geometry.delta_max", self.delta_max, f"> delta_min = {self.delta_min:g} rad"
            )
        v.in_range("geometry.singularity_margin", self.singularity_margin, 0.0, 0.5)
        object.__setattr__(self, "_rotations", ARM_ROTATIONS)

    # --- descriptions ----------------------------------------------------------------------------

    @property
    def workspace_description(self) -> str:
        """The reachable workspace in words, used in error messages."""
        return (
            f"every arm must have a real inverse kinematics solution with delta in "
            f"[{self.delta_min:.3f}, {self.delta_max:.3f}] rad and stay "
            f"{self.singularity_margin:g} away from the singularities"
        )

    # --- positions -------------------------------------------------------------------------------

    def offset_elbows(self, delta: np.ndarray) -> np.ndarray:
        """Offset elbow centres c_i (the spheres of radius lp the platform centre lies on).

        Args:
            delta: (..., 3) active joint angles [rad].

        Returns:
            (..., 3, 3) c_i in the base frame [m], row i for arm i.
        """
        return self._arm_points(np.asarray(delta, dtype=float), self.rf - self.rm)

    def _arm_points(self, delta: np.ndarray, radial_offset: float) -> np.ndarray:
        local = np.stack(
            [
                radial_offset + self.la * np.cos(delta),
                np.zeros_like(delta),
                -self.la * np.sin(delta),
            ],
            axis=-1,
        )
        return np.einsum("ijk,...ik->...ij", self._rotations, local)

    def _elbow_tangents(self, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """b_i = dc_i/ddelta_i and its derivative d b_i / d delta_i, each (..., 3, 3)."""
        zeros = np.zeros_like(delta)
        s, c = np.sin(delta), np.cos(delta)
        b_local = np.stack([-self.la * s, zeros, -self.la * c], axis=-1)
        db_local = np.stack([-self.la * c, zeros, self.la * s], axis=-1)
        rot = self._rotations
        return (
            np.einsum("ijk,...ik->...ij", rot, b_local),
            np.einsum("ijk,...ik->...ij", rot, db_local),
        )

    # --- inverse kinematics ----------------------------------------------------------------------

    def inverse_kinematics(self, platform_pos_in_base: np.ndarray) -> np.ndarray:
        """Active joint angles that put the platform centre at a point (elbow-out branch).

        Args:
            platform_pos_in_base: (..., 3) platform centre positions [m].

        Returns:
            (..., 3) active joint angles delta [rad].

        Raises:
            UnreachablePoint: If any point has no solution in the joint range, or is too close
                to a singularity; carries the first offending point.
        """
        p = v.batch_of_vectors("platform_pos_in_base", platform_pos_in_base)
        delta, ok = self._ik_unchecked(p)
        ok &= self._nonsingular(delta, p)
        if not np.all(ok):
            first = np.flatnonzero(~np.ravel(ok))[0]
            raise UnreachablePoint(p.reshape(-1, 3)[first], self.workspace_description)
        return delta

    def is_reachable(self, platform_pos_in_base: np.ndarray) -> np.ndarray:
        """Whether each point is inside the workspace (see `inverse_kinematics`).

        Args:
            platform_pos_in_base: (..., 3) platform centre positions [m].

        Returns:
            (...) boolean array.
        """
        p = v.batch_of_vectors("platform_pos_in_base", platform_pos_in_base)
        delta, ok = self._ik_unchecked(p)
        return ok & self._nonsingular(np.where(ok[..., None], delta, 0.0), p)

    def _ik_unchecked(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # Arm-frame coordinates x' = R_i^T p for every arm: (..., 3 arms, 3).
        local = np.einsum("ikj,...k->...ij", self._rotations, p)
        big_x = local[..., 0] - (self.rf - self.rm)
        y, z = local[..., 1], local[..., 2]
        a = -2.0 * self.la * big_x
        b = 2.0 * self.la * z
        k = self.lp**2 - big_x**2 - y**2 - z**2 - self.la**2
        r = np.hypot(a, b)
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = k / r
        real = np.abs(ratio) <= 1.0
        delta = np.arctan2(b, a) + np.arccos(np.clip(ratio, -1.0, 1.0))
        delta = (delta + math.pi) % (2 * math.pi) - math.pi
        in_range = (delta >= self.delta_min) & (delta <= self.delta_max)
        return delta, np.all(real & in_range, axis=-1)

    def _nonsingular(self, delta: np.ndarray, p: np.ndarray) -> np.ndarray:
        rows = p[..., None, :] - self.offset_elbows(delta)  # s_i = p - c_i, |s_i| = lp
        b, _ = self._elbow_tangents(delta)
        # Serial singularity: forearm aligned with the upper arm (s_i . b_i -> 0).
        serial = np.abs(np.einsum("...ij,...ij->...i", rows, b)) / (self.lp * self.la)
        # Parallel singularity: the three forearm directions become coplanar.
        parallel = np.abs(np.linalg.det(rows / self.lp))
        margin = self.singularity_margin
        return np.all(serial > margin, axis=-1) & (parallel > margin)

    # --- forward kinematics ----------------------------------------------------------------------

    def forward_kinematics(self, delta: np.ndarray) -> np.ndarray:
        """Platform centre for given joint angles (assembly below the base).

        Args:
            delta: (..., 3) active joint angles [rad].

        Returns:
            (..., 3) platform centre positions in the base frame [m].

        Raises:
            UnassemblableConfiguration: If the three spheres |p - c_i| = lp do not meet.
        """
        d = v.batch_of_vectors("delta", delta)
        c = self.offset_elbows(d)
        c1, c2, c3 = c[..., 0, :], c[..., 1, :], c[..., 2, :]
        e1, e2 = c2 - c1, c3 - c1
        n = np.cross(e1, e2)
        n2 = np.einsum("...i,...i->...", n, n)
        # Circumcentre of the three sphere centres, in their plane.
        num = np.einsum("...i,...i->...", e1, e1)[..., None] * np.cross(e2, n) + np.einsum(
            "...i,...i->...", e2, e2
        )[..., None] * np.cross(n, e1)
        with np.errstate(invalid="ignore", divide="ignore"):
            centre = c1 + num / (2.0 * n2[..., None])
            radius2 = np.einsum("...i,...i->...", centre - c1, centre - c1)
            height2 = self.lp**2 - radius2
            unit_n = n / np.sqrt(n2)[..., None]
        bad = ~(height2 >= 0.0) | ~(n2 > 0.0)
        if np.any(bad):
            first = np.flatnonzero(np.ravel(bad))[0]
            raise UnassemblableConfiguration(
                d.reshape(-1, 3)[first], "the forearm spheres do not intersect"
            )
        # Take the intersection below the base: the one with the smaller z.
        sign = -np.sign(unit_n[..., 2])
        sign = np.where(sign == 0.0, 1.0, sign)
        return centre + (sign * np.sqrt(height2))[..., None] * unit_n

    # --- differential kinematics -----------------------------------------------------------------

    def _constraint_rows(self, delta: np.ndarray, p: np.ndarray | None) -> tuple[np.ndarray, ...]:
        """Forearm rows s_i, b_i, d b_i / d delta_i and s_i . b_i; p by FK when None."""
        p = self.forward_kinematics(delta) if p is None else np.asarray(p, dtype=float)
        rows = p[..., None, :] - self.offset_elbows(delta)
        b, db = self._elbow_tangents(delta)
        sb = np.einsum("...ij,...ij->...i", rows, b)
        return rows, b, db, sb

    def jacobian(self, delta: np.ndarray, platform_pos_in_base: np.ndarray | None = None):
        """Jacobian J with p_dot = J delta_dot, J = S^-1 diag(s_i . b_i).

        Args:
            delta: (..., 3) active joint angles [rad].
            platform_pos_in_base: (..., 3) the matching platform position [m]; computed by FK
                when omitted.

        Returns:
            (..., 3, 3) J [m/rad].
        """
        d = v.batch_of_vectors("delta", delta)
        rows, _, _, sb = self._constraint_rows(d, platform_pos_in_base)
        return np.linalg.solve(rows, _diag(sb))

    def inverse_jacobian(self, delta: np.ndarray, platform_pos_in_base: np.ndarray | None = None):
        """Inverse Jacobian with delta_dot = J^-1 p_dot, J^-1 = diag(1 / s_i . b_i) S.

        Args:
            delta: (..., 3) active joint angles [rad].
            platform_pos_in_base: (..., 3) the matching platform position [m]; computed by FK
                when omitted.

        Returns:
            (..., 3, 3) J^-1 [rad/m].
        """
        d = v.batch_of_vectors("delta", delta)
        rows, _, _, sb = self._constraint_rows(d, platform_pos_in_base)
        return rows / sb[..., None]

    def jacobian_and_rate(
        self,
        delta: np.ndarray,
        delta_dot: np.ndarray,
        platform_pos_in_base: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Jacobian J and its time derivative J_dot along a motion.

        From S J = diag(s_i . b_i): J_dot = S^-1 (d/dt diag(s_i . b_i) - S_dot J), with
        s_dot_i = p_dot - b_i delta_dot_i and b_dot_i = (d b_i / d delta_i) delta_dot_i.

        Args:
            delta: (..., 3) active joint angles [rad].
            delta_dot: (..., 3) active joint rates [rad/s].
            platform_pos_in_base: (..., 3) the matching platform position [m]; computed by FK
                when omitted.

        Returns:
            J (..., 3, 3) [m/rad] and J_dot (..., 3, 3) [m/(rad s)].
        """
        d = v.batch_of_vectors("delta", delta)
        dd = v.batch_of_vectors("delta_dot", delta_dot)
        rows, b, db, sb = self._constraint_rows(d, platform_pos_in_base)
        jac = np.linalg.solve(rows, _diag(sb))
        p_dot = np.einsum("...ij,...j->...i", jac, dd)
        rows_dot = p_dot[..., None, :] - b * dd[..., :, None]
        sb_dot = np.einsum("...ij,...ij->...i", rows_dot, b) + dd * np.einsum(
            "...ij,...ij->...i", rows, db
        )
        jac_dot = np.linalg.solve(rows, _diag(sb_dot) - rows_dot @ jac)
        return jac, jac_dot

    def joint_rates(
        self, delta: np.ndarray, platform_pos: np.ndarray, platform_vel: np.ndarray
    ) -> np.ndarray:
        """delta_dot = J^-1 p_dot.

        Args:
            delta: (..., 3) active joint angles [rad].
            platform_pos: (..., 3) matching platform position [m].
            platform_vel: (..., 3) platform velocity [m/s].

        Returns:
            (..., 3) joint rates [rad/s].
        """
        inv = self.inverse_jacobian(delta, platform_pos)
        return np.einsum("...ij,...j->...i", inv, platform_vel)

    def joint_accelerations(
        self,
        delta: np.ndarray,
        delta_dot: np.ndarray,
        platform_pos: np.ndarray,
        platform_acc: np.ndarray,
    ) -> np.ndarray:
        """delta_ddot = J^-1 (p_ddot - J_dot delta_dot).

        Args:
            delta: (..., 3) active joint angles [rad].
            delta_dot: (..., 3) active joint rates [rad/s].
            platform_pos: (..., 3) matching platform position [m].
            platform_acc: (..., 3) platform acceleration [m/s^2].

        Returns:
            (..., 3) joint accelerations [rad/s^2].
        """
        _, jac_dot = self.jacobian_and_rate(delta, delta_dot, platform_pos)
        inv = self.inverse_jacobian(delta, platform_pos)
        rhs = np.asarray(platform_acc, dtype=float) - np.einsum(
            "...ij,...j->...i", jac_dot, delta_dot
        )
        return np.einsum("...ij,...j->...i", inv, rhs)

    def home_position(self) -> np.ndarray:
        """Platform centre at the paper's home angles (0.3322 rad on every arm) [m]."""
        return self.forward_kinematics(np.full(3, HOME_DELTA))

    def scalar(self) -> ScalarKinematics:
        """The single-configuration kinematics kernel for per-tick use (cached)."""
        from delta_arc.robot.kinematics import ScalarKinematics

        kernel = self.__dict__.get("_scalar")
        if kernel is None:
            kernel = ScalarKinematics(self)
            object.__setattr__(self, "_scalar", kernel)
        return kernel


def vec3(name: str, x) -> np.ndarray:
    """Three numbers as a writable contiguous float64 array, what the kernels take.

    The kernels check no shape. Writable as the compiled loop's arrays are (`_validate.writable`),
    so a kernel called with an observation's read-only views does not compile again.

    Raises:
        ShapeError: Unless x has shape (3,).
    """
    arr = np.asarray(x, dtype=np.float64)
    if arr.shape != (3,):
        raise ShapeError(name, arr.shape, (3,))
    return v.writable(arr)


def _diag(x: np.ndarray) -> np.ndarray:
    """(..., n) -> (..., n, n) diagonal matrices."""
    out = np.zeros(x.shape + (x.shape[-1],))
    idx = np.arange(x.shape[-1])
    out[..., idx, idx] = x
    return out
