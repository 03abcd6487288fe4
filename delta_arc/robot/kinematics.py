"""Closed-form kinematics of one configuration, compiled: FK, J, J_dot and the workspace test.

The batched numpy functions of `delta_arc.robot.geometry` cost tens of microseconds for a single
3-vector; a control tick needs one configuration. The kernels here take the geometry as a small
float64 array (`geometry_params`, layout `GEOMETRY_FIELDS`) and return a status code
(``STATUS_*``, 0 = inside the workspace); `ScalarKinematics` wraps them for Python callers and
turns the codes into exceptions. The nominal models' kernels call them inside the compiled loop.
"""

from __future__ import annotations

import math

import numpy as np

from delta_arc._jit import kernel
from delta_arc.errors import (
    ConfigurationOutsideWorkspace,
    ShapeError,
    UnassemblableConfiguration,
)
from delta_arc.robot.geometry import ARM_AZIMUTHS, DeltaGeometry, vec3

#: Layout of the geometry array (`geometry_params`).
GEOMETRY_FIELDS = (
    "la", "offset", "lp2", "ca0", "ca1", "ca2", "sa0", "sa1", "sa2",
    "delta_min", "delta_max", "serial_tol", "parallel_tol",
)  # fmt: skip

STATUS_OK = 0
STATUS_UNASSEMBLABLE = 1
STATUS_JOINT_RANGE = 10  # + arm index
STATUS_SERIAL = 20  # + arm index
STATUS_PARALLEL = 30


def geometry_params(geometry) -> np.ndarray:
    """The `GEOMETRY_FIELDS` array of a `DeltaGeometry`."""
    g = geometry
    return np.array(
        [
            g.la,
            g.rf - g.rm,
            g.lp**2,
            *(math.cos(a) for a in ARM_AZIMUTHS),
            *(math.sin(a) for a in ARM_AZIMUTHS),
            g.delta_min,
            g.delta_max,
            g.singularity_margin * g.lp * g.la,
            g.singularity_margin * g.lp**3,
        ]
    )


@kernel
def forward(delta, geo, p, rows):  # pragma: no cover - compiled
    """Platform position p (3,) and forearm rows s_i = p - c_i (3, 3); False if unassemblable."""
    la, off, lp2 = geo[0], geo[1], geo[2]
    for k in range(3):
        radial = off + la * math.cos(delta[k])
        rows[k, 0] = geo[3 + k] * radial
        rows[k, 1] = geo[6 + k] * radial
        rows[k, 2] = -la * math.sin(delta[k])
    x1, y1, z1 = rows[0, 0], rows[0, 1], rows[0, 2]
    ax, ay, az = rows[1, 0] - x1, rows[1, 1] - y1, rows[1, 2] - z1
    bx, by, bz = rows[2, 0] - x1, rows[2, 1] - y1, rows[2, 2] - z1
    nx, ny, nz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    n2 = nx * nx + ny * ny + nz * nz
    aa, bb = ax * ax + ay * ay + az * az, bx * bx + by * by + bz * bz
    scale = 0.5 / n2 if n2 > 0.0 else math.inf
    dx = (aa * (by * nz - bz * ny) + bb * (ny * az - nz * ay)) * scale
    dy = (aa * (bz * nx - bx * nz) + bb * (nz * ax - nx * az)) * scale
    dz = (aa * (bx * ny - by * nx) + bb * (nx * ay - ny * ax)) * scale
    h2 = lp2 - (dx * dx + dy * dy + dz * dz)
    if not h2 >= 0.0:
        return False
    f = math.sqrt(h2 / n2)
    if nz > 0.0:
        f = -f
    p[0], p[1], p[2] = x1 + dx + f * nx, y1 + dy + f * ny, z1 + dz + f * nz
    for k in range(3):
        for j in range(3):
            rows[k, j] = p[j] - rows[k, j]
    return True


@kernel
def _inverse3(m, inv):  # pragma: no cover - compiled
    """Writes m^-1 of a 3x3 m into inv; returns det (inf entries when singular)."""
    a, b, c = m[0, 0], m[0, 1], m[0, 2]
    d, e, f = m[1, 0], m[1, 1], m[1, 2]
    g, h, i = m[2, 0], m[2, 1], m[2, 2]
    c0, c1, c2 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * c0 + b * c1 + c * c2
    r = 1.0 / det if det != 0.0 else math.inf
    inv[0, 0], inv[0, 1], inv[0, 2] = c0 * r, (c * h - b * i) * r, (b * f - c * e) * r
    inv[1, 0], inv[1, 1], inv[1, 2] = c1 * r, (a * i - c * g) * r, (c * d - a * f) * r
    inv[2, 0], inv[2, 1], inv[2, 2] = c2 * r, (b * g - a * h) * r, (a * e - b * d) * r
    return det


@kernel
def _workspace_status(delta, sb, det, geo):  # pragma: no cover - compiled
    for k in range(3):
        if not geo[9] <= delta[k] <= geo[10]:
            return STATUS_JOINT_RANGE + k
        if abs(sb[k]) <= geo[11]:
            return STATUS_SERIAL + k
    if abs(det) <= geo[12]:
        return STATUS_PARALLEL
    return STATUS_OK


@kernel
def workspace_status(delta, rows, geo):  # pragma: no cover - compiled
    """`STATUS_OK` or why delta (with its forearm rows from `forward`) is outside the workspace."""
    la = geo[0]
    sb = np.empty(3)
    for k in range(3):
        s, c = math.sin(delta[k]), math.cos(delta[k])
        sb[k] = -la * (s * (geo[3 + k] * rows[k, 0] + geo[6 + k] * rows[k, 1]) + c * rows[k, 2])
    inv = np.empty((3, 3))
    return _workspace_status(delta, sb, _inverse3(rows, inv), geo)


@kernel
def jacobians(delta, rate, geo, check, p, rows, jac, jac_dot):  # pragma: no cover - compiled
    """p, forearm rows, J (p_dot = J delta_dot) and J_dot into the given arrays; a status code.

    With ``check``, angles outside the workspace give their `STATUS_*` code.
    """
    if not forward(delta, geo, p, rows):
        return STATUS_UNASSEMBLABLE
    la = geo[0]
    inv = np.empty((3, 3))
    det = _inverse3(rows, inv)
    b = np.empty((3, 3))
    sb = np.empty(3)
    sdb = np.empty(3)
    for k in range(3):
        s, c = math.sin(delta[k]), math.cos(delta[k])
        ca, sa = geo[3 + k], geo[6 + k]
        b[k, 0], b[k, 1], b[k, 2] = -la * s * ca, -la * s * sa, -la * c
        sb[k] = rows[k, 0] * b[k, 0] + rows[k, 1] * b[k, 1] + rows[k, 2] * b[k, 2]
        sdb[k] = rows[k, 0] * (-la * c * ca) + rows[k, 1] * (-la * c * sa) + rows[k, 2] * (la * s)
    if check:
        status = _workspace_status(delta, sb, det, geo)
        if status != STATUS_OK:
            return status
    # J = S^-1 diag(s_i . b_i): column k of S^-1 scaled by s_k . b_k.
    for i in range(3):
        for k in range(3):
            jac[i, k] = inv[i, k] * sb[k]
    p_dot = np.empty(3)
    for i in range(3):
        p_dot[i] = jac[i, 0] * rate[0] + jac[i, 1] * rate[1] + jac[i, 2] * rate[2]
    # J_dot = S^-1 (diag(sb_dot) - S_dot J), s_dot_k = p_dot - b_k rate_k.
    rhs = np.empty((3, 3))
    for k in range(3):
        rk = rate[k]
        e0, e1, e2 = p_dot[0] - b[k, 0] * rk, p_dot[1] - b[k, 1] * rk, p_dot[2] - b[k, 2] * rk
        for m in range(3):
            rhs[k, m] = -(e0 * jac[0, m] + e1 * jac[1, m] + e2 * jac[2, m])
        rhs[k, k] += e0 * b[k, 0] + e1 * b[k, 1] + e2 * b[k, 2] + rk * sdb[k]
    for i in range(3):
        for m in range(3):
            jac_dot[i, m] = inv[i, 0] * rhs[0, m] + inv[i, 1] * rhs[1, m] + inv[i, 2] * rhs[2, m]
    return STATUS_OK


@kernel
def path_reference(p, p_dot, p_ddot, geo, delta, delta_dot, delta_ddot):  # pragma: no cover
    """The joint reference of a sampled platform path, each (T, 3), into the given arrays.

    Closed-form IK (the elbow-out branch of `DeltaGeometry.inverse_kinematics`), then, from
    ``|s_i|^2 = lp^2`` with ``s_i = p - c_i(delta_i)`` and ``b_i = dc_i / d delta_i``:
    ``delta_dot_i = s_i . p_dot / (s_i . b_i)`` and
    ``delta_ddot_i = (|s_dot_i|^2 + s_i . p_ddot - delta_dot_i^2 s_i . db_i) / (s_i . b_i)``,
    the rows of ``J^-1 p_dot`` and ``J^-1 (p_ddot - J_dot delta_dot)``.

    Returns:
        -1, or the index of the first sample outside the workspace (no real IK in the joint
        range, or within the singularity margin: `DeltaGeometry.is_reachable`); the samples
        before it are written.
    """
    la, off, lp2 = geo[0], geo[1], geo[2]
    rows, b = np.empty((3, 3)), np.empty((3, 3))
    sin_cos = np.empty((3, 2))  # of each delta, for the rates below
    for t in range(p.shape[0]):
        px, py, pz = p[t, 0], p[t, 1], p[t, 2]
        for k in range(3):
            ca, sa = geo[3 + k], geo[6 + k]
            big_x = ca * px + sa * py - off  # the arm frame: x' = R_i^T p
            y = -sa * px + ca * py
            a, bb = -2.0 * la * big_x, 2.0 * la * pz
            r = math.hypot(a, bb)
            ratio = (lp2 - big_x * big_x - y * y - pz * pz - la * la) / r if r > 0.0 else math.inf
            if not abs(ratio) <= 1.0:
                return t
            d = math.atan2(bb, a) + math.acos(ratio)
            d = (d + math.pi) % (2.0 * math.pi) - math.pi
            if not geo[9] <= d <= geo[10]:
                return t
            delta[t, k] = d
            s, c = math.sin(d), math.cos(d)
            sin_cos[k, 0], sin_cos[k, 1] = s, c
            radial = off + la * c
            rows[k, 0], rows[k, 1], rows[k, 2] = px - ca * radial, py - sa * radial, pz + la * s
            b[k, 0], b[k, 1], b[k, 2] = -la * s * ca, -la * s * sa, -la * c
        det = (
            rows[0, 0] * (rows[1, 1] * rows[2, 2] - rows[1, 2] * rows[2, 1])
            + rows[0, 1] * (rows[1, 2] * rows[2, 0] - rows[1, 0] * rows[2, 2])
            + rows[0, 2] * (rows[1, 0] * rows[2, 1] - rows[1, 1] * rows[2, 0])
        )
        if not abs(det) > geo[12]:
            return t
        for k in range(3):
            sb = rows[k, 0] * b[k, 0] + rows[k, 1] * b[k, 1] + rows[k, 2] * b[k, 2]
            if not abs(sb) > geo[11]:
                return t
            s, c, ca, sa = sin_cos[k, 0], sin_cos[k, 1], geo[3 + k], geo[6 + k]
            rate = (
                rows[k, 0] * p_dot[t, 0] + rows[k, 1] * p_dot[t, 1] + rows[k, 2] * p_dot[t, 2]
            ) / sb
            e0 = p_dot[t, 0] - b[k, 0] * rate
            e1 = p_dot[t, 1] - b[k, 1] * rate
            e2 = p_dot[t, 2] - b[k, 2] * rate
            sdb = -la * c * (rows[k, 0] * ca + rows[k, 1] * sa) + la * s * rows[k, 2]
            spdd = rows[k, 0] * p_ddot[t, 0] + rows[k, 1] * p_ddot[t, 1] + rows[k, 2] * p_ddot[t, 2]
            delta_dot[t, k] = rate
            delta_ddot[t, k] = (e0 * e0 + e1 * e1 + e2 * e2 + spdd - rate * rate * sdb) / sb
    return -1


class ScalarKinematics:
    """FK, J and J_dot of one configuration, computed by the compiled kernels above.

    The batched numpy functions above cost tens of microseconds for a single 3-vector (call
    overhead); a control tick needs one configuration. Results equal the batched ones to rounding
    (tested); the runner's compiled loop calls the same kernels directly.

    Args:
        geometry: The robot.
    """

    def __init__(self, geometry: DeltaGeometry) -> None:
        self.geometry = geometry
        self.params = geometry_params(geometry)
        self.params.setflags(write=False)
        self._cos_alpha = [math.cos(a) for a in ARM_AZIMUTHS]
        self._sin_alpha = [math.sin(a) for a in ARM_AZIMUTHS]

    def forward(self, delta) -> tuple[list[float], list[list[float]]]:
        """Platform position and the forearm rows s_i = p - c_i for one configuration.

        Args:
            delta: Three joint angles [rad].

        Returns:
            ``(p, rows)``: p as [x, y, z] [m] and rows as three [x, y, z] lists [m].

        Raises:
            UnassemblableConfiguration: If the forearm spheres do not meet.
        """
        d = vec3("delta", delta)
        p, rows = np.empty(3), np.empty((3, 3))
        if not forward(d, self.params, p, rows):
            raise self.error(STATUS_UNASSEMBLABLE, d)
        return p.tolist(), rows.tolist()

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
        d = vec3("delta", delta)
        p, rows, jac, jac_dot = np.empty(3), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
        rate = vec3("delta_dot", delta_dot)
        status = jacobians(d, rate, self.params, check, p, rows, jac, jac_dot)
        if status:
            raise self.error(status, d)
        return p.tolist(), rows.tolist(), jac.tolist(), jac_dot.tolist()

    def check(self, delta, rows) -> None:
        """Raises ConfigurationOutsideWorkspace unless delta (with its forearm rows) is inside.

        Args:
            delta: Three joint angles [rad].
            rows: The forearm rows from `forward`.
        """
        d = vec3("delta", delta)
        rows = np.asarray(rows, dtype=float)
        if rows.shape != (3, 3):
            raise ShapeError("rows", rows.shape, (3, 3))
        status = workspace_status(d, np.ascontiguousarray(rows), self.params)
        if status:
            raise self.error(status, d)

    def error(self, status: int, delta) -> ConfigurationOutsideWorkspace:
        """The exception for a kernel's non-zero ``STATUS_*`` code at ``delta``."""
        g = self.geometry
        if status == STATUS_UNASSEMBLABLE:
            return UnassemblableConfiguration(delta, "the forearm spheres do not intersect")
        if status == STATUS_PARALLEL:
            return ConfigurationOutsideWorkspace(
                delta, "the forearms are near coplanar (parallel singularity)"
            )
        arm = status % 10
        if status - arm == STATUS_SERIAL:
            return ConfigurationOutsideWorkspace(
                delta, f"arm {arm + 1} is at its serial singularity (forearm along the arm)"
            )
        return ConfigurationOutsideWorkspace(
            delta,
            f"delta_{arm + 1}={float(delta[arm]):.4f} rad is outside the joint range "
            f"[{g.delta_min:.4f}, {g.delta_max:.4f}]",
        )
