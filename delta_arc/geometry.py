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

import numpy as np

from delta_arc import _validate as v
from delta_arc.errors import (
    ConfigError,
    ConfigurationOutsideWorkspace,
    UnassemblableConfiguration,
    UnreachablePoint,
)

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

    def elbows(self, delta: np.ndarray) -> np.ndarray:
        """Physical elbow centres e_i (the end of each upper arm).

        Args:
            delta: (..., 3) active joint angles [rad].

        Returns:
            (..., 3, 3) elbow positions in the base frame [m], row i for arm i.
        """
        return self._arm_points(np.asarray(delta, dtype=float), self.rf)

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
        kernel = self.__dict__.get("_scalar")
        if kernel is None:
            kernel = ScalarKinematics(self)
            object.__setattr__(self, "_scalar", kernel)
        return kernel


class ScalarKinematics:
    """FK, J and J_dot of one configuration in plain Python floats.

    The batched numpy functions above cost tens of microseconds for a single 3-vector (call
    overhead); a control tick needs one configuration, and plain float arithmetic does it in a few
    microseconds. Results equal the batched ones to rounding (tested).

    Args:
        geometry: The robot.
    """

    def __init__(self, geometry: DeltaGeometry) -> None:
        self.geometry = geometry
        self._cos_alpha = [math.cos(a) for a in ARM_AZIMUTHS]
        self._sin_alpha = [math.sin(a) for a in ARM_AZIMUTHS]
        self._offset = geometry.rf - geometry.rm
        self._la = geometry.la
        self._lp2 = geometry.lp**2

    def forward(self, delta) -> tuple[list[float], list[list[float]]]:
        """Platform position and the forearm rows s_i = p - c_i for one configuration.

        Args:
            delta: Three joint angles [rad].

        Returns:
            ``(p, rows)``: p as [x, y, z] [m] and rows as three [x, y, z] lists [m].

        Raises:
            UnassemblableConfiguration: If the forearm spheres do not meet.
        """
        la, off = self._la, self._offset
        ca, sa = self._cos_alpha, self._sin_alpha
        cs = []
        for k, d in enumerate(_floats(delta)):
            radial = off + la * math.cos(d)
            cs.append((ca[k] * radial, sa[k] * radial, -la * math.sin(d)))
        (x1, y1, z1), (x2, y2, z2), (x3, y3, z3) = cs
        ax, ay, az = x2 - x1, y2 - y1, z2 - z1
        bx, by, bz = x3 - x1, y3 - y1, z3 - z1
        nx, ny, nz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
        n2 = nx * nx + ny * ny + nz * nz
        aa, bb = ax * ax + ay * ay + az * az, bx * bx + by * by + bz * bz
        scale = 0.5 / n2 if n2 > 0.0 else math.inf
        dx = (aa * (by * nz - bz * ny) + bb * (ny * az - nz * ay)) * scale
        dy = (aa * (bz * nx - bx * nz) + bb * (nz * ax - nx * az)) * scale
        dz = (aa * (bx * ny - by * nx) + bb * (nx * ay - ny * ax)) * scale
        h2 = self._lp2 - (dx * dx + dy * dy + dz * dz)
        if not h2 >= 0.0:
            raise UnassemblableConfiguration(delta, "the forearm spheres do not intersect")
        f = math.sqrt(h2 / n2)
        if nz > 0.0:
            f = -f
        p = [x1 + dx + f * nx, y1 + dy + f * ny, z1 + dz + f * nz]
        rows = [[p[0] - c[0], p[1] - c[1], p[2] - c[2]] for c in cs]
        return p, rows

    def jacobians(
        self, delta, delta_dot, check: bool = True
    ) -> tuple[list[float], list[list[float]], list[list[float]], list[list[float]]]:
        """Platform position, forearm rows, J and J_dot for one configuration.

        Args:
            delta: Three joint angles [rad].
            delta_dot: Three joint rates [rad/s].
            check: Refuse angles outside the joint range or too close to a singularity (the
                workspace of `DeltaGeometry.inverse_kinematics`).

        Returns:
            ``(p, rows, J, J_dot)``; J and J_dot as row-major 3x3 nested lists.

        Raises:
            ConfigurationOutsideWorkspace: With ``check``, for angles outside the workspace.
        """
        p, rows = self.forward(delta)
        la, ca, sa = self._la, self._cos_alpha, self._sin_alpha
        inv, det = _inverse3(rows)
        r0, r1, r2 = rate = _floats(delta_dot)
        b, sb, sdb = [], [], []
        for k, d in enumerate(_floats(delta)):
            s, c = math.sin(d), math.cos(d)
            bk = (-la * s * ca[k], -la * s * sa[k], -la * c)
            dbk = (-la * c * ca[k], -la * c * sa[k], la * s)
            row = rows[k]
            b.append(bk)
            sb.append(row[0] * bk[0] + row[1] * bk[1] + row[2] * bk[2])
            sdb.append(row[0] * dbk[0] + row[1] * dbk[1] + row[2] * dbk[2])
        if check:
            self._check(delta, sb, det)
        # J = S^-1 diag(s_i . b_i): column k of S^-1 scaled by s_k . b_k.
        jac = [[inv[i][0] * sb[0], inv[i][1] * sb[1], inv[i][2] * sb[2]] for i in range(3)]
        p_dot = [j[0] * r0 + j[1] * r1 + j[2] * r2 for j in jac]
        # J_dot = S^-1 (diag(sb_dot) - S_dot J), s_dot_k = p_dot - b_k rate_k.
        rhs = []
        for k in range(3):
            bk, rk = b[k], rate[k]
            e0, e1, e2 = p_dot[0] - bk[0] * rk, p_dot[1] - bk[1] * rk, p_dot[2] - bk[2] * rk
            row = [
                -(e0 * jac[0][0] + e1 * jac[1][0] + e2 * jac[2][0]),
                -(e0 * jac[0][1] + e1 * jac[1][1] + e2 * jac[2][1]),
                -(e0 * jac[0][2] + e1 * jac[1][2] + e2 * jac[2][2]),
            ]
            row[k] += e0 * bk[0] + e1 * bk[1] + e2 * bk[2] + rk * sdb[k]
            rhs.append(row)
        jac_dot = [
            [
                inv[i][0] * rhs[0][m] + inv[i][1] * rhs[1][m] + inv[i][2] * rhs[2][m]
                for m in range(3)
            ]
            for i in range(3)
        ]
        return p, rows, jac, jac_dot

    def check(self, delta, rows) -> None:
        """Raises ConfigurationOutsideWorkspace unless delta (with its forearm rows) is inside.

        Args:
            delta: Three joint angles [rad].
            rows: The forearm rows from `forward`.
        """
        la, ca, sa = self._la, self._cos_alpha, self._sin_alpha
        sb = []
        for k, d in enumerate(_floats(delta)):
            s, c = math.sin(d), math.cos(d)
            row = rows[k]
            sb.append(-la * (s * (ca[k] * row[0] + sa[k] * row[1]) + c * row[2]))
        self._check(delta, sb, _inverse3(rows)[1])

    def _check(self, delta, sb: list[float], det: float) -> None:
        g = self.geometry
        for k, d in enumerate(_floats(delta)):
            if not g.delta_min <= d <= g.delta_max:
                raise ConfigurationOutsideWorkspace(
                    delta,
                    f"delta_{k + 1}={d:.4f} rad is outside the joint range "
                    f"[{g.delta_min:.4f}, {g.delta_max:.4f}]",
                )
            if abs(sb[k]) <= g.singularity_margin * g.lp * g.la:
                raise ConfigurationOutsideWorkspace(
                    delta, f"arm {k + 1} is at its serial singularity (forearm along the arm)"
                )
        if abs(det) <= g.singularity_margin * g.lp**3:
            raise ConfigurationOutsideWorkspace(
                delta, "the forearms are near coplanar (parallel singularity)"
            )


def _floats(x) -> list[float]:
    """Three numbers as Python floats (numpy scalars are slow in plain arithmetic)."""
    return x.tolist() if isinstance(x, np.ndarray) else [float(v) for v in x]


def _inverse3(m) -> tuple[list[list[float]], float]:
    (a, b, c), (d, e, f), (g, h, i) = m
    co = [e * i - f * h, f * g - d * i, d * h - e * g]
    det = a * co[0] + b * co[1] + c * co[2]
    r = 1.0 / det if det != 0.0 else math.inf
    return [
        [co[0] * r, (c * h - b * i) * r, (b * f - c * e) * r],
        [co[1] * r, (a * i - c * g) * r, (c * d - a * f) * r],
        [co[2] * r, (b * g - a * h) * r, (a * e - b * d) * r],
    ], det


def _diag(x: np.ndarray) -> np.ndarray:
    """(..., n) -> (..., n, n) diagonal matrices."""
    out = np.zeros(x.shape + (x.shape[-1],))
    idx = np.arange(x.shape[-1])
    out[..., idx, idx] = x
    return out
