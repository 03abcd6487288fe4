"""Compiled (numba) kernels: the per-tick arithmetic, written once and used by both loops.

Kinematics, the lumped model, the uncertainty, the ARC law, a compiled twin of the Pinocchio
reduction and the runner's compiled tick live here, in one file on purpose: numba's disk cache
of a function is invalidated by changes to its own file only, and the tick inlines the rest.
The Python classes
(`geometry.ScalarKinematics`, `nominal.LumpedNominal`, `uncertainty.Uncertainty`, `control.ARC`,
`plant.DeltaPlant`) validate their inputs, call these kernels and turn status codes into
exceptions; the runner's compiled loop (``run.loop = "compiled"``) calls them from one compiled
tick, so a control period costs a few microseconds of Python instead of a hundred. Both paths run
the same floating-point operations: their logs agree bit for bit (tested).

Parameters travel as small float64 arrays whose layouts are the ``*_FIELDS`` tuples below, built
by the ``*_params`` helpers; status codes are the ``STATUS_*`` constants (0 = fine).

Functions are compiled on first use and cached on disk (``cache=True``): the first run on a
machine compiles for some seconds, later ones load the cache. `warm_up` compiles the loop's
kernels up front so that no run's wall time includes compilation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Layout of the geometry array (`geometry_params`).
GEOMETRY_FIELDS = (
    "la", "offset", "lp2", "ca0", "ca1", "ca2", "sa0", "sa1", "sa2",
    "delta_min", "delta_max", "serial_tol", "parallel_tol",
)  # fmt: skip
#: Layout of the uncertainty array (`uncertainty_params`).
UNCERTAINTY_FIELDS = (
    "disturbance_on", "dfe", "phase_e", "fe0", "fe1", "fe2",
    "friction_on", "normal_force", "dfn", "phase_n",
    "mu_d", "mu_s", "mu_v", "stribeck_velocity", "friction_arm",
    "dm", "platform_mass", "phase_m",
)  # fmt: skip
#: Layout of the controller array (`controller_params`).
CONTROLLER_FIELDS = (
    "kind", "a", "b", "d", "gamma", "eps", "v1", "v2", "v3",
    "leakage_negative", "dead_zone_paper", "gamma_quadratic", "integrator_exact",
    "torque_limit", "kp", "kd",
)  # fmt: skip
#: Controller kinds in the ``kind`` slot.
KIND_ARC, KIND_NOMINAL, KIND_PD = 0.0, 1.0, 2.0

STATUS_OK = 0
STATUS_UNASSEMBLABLE = 1
STATUS_JOINT_RANGE = 10  # + arm index
STATUS_SERIAL = 20  # + arm index
STATUS_PARALLEL = 30


def geometry_params(geometry) -> np.ndarray:
    """The `GEOMETRY_FIELDS` array of a `DeltaGeometry`."""
    from delta_arc.geometry import ARM_AZIMUTHS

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


def uncertainty_params(u) -> np.ndarray:
    """The `UNCERTAINTY_FIELDS` array of an `Uncertainty`."""
    f = u.friction
    return np.array(
        [
            float(u.disturbance_on),
            u.dfe,
            u.phase_e,
            *u.disturbance,
            float(u.friction_on),
            u.normal_force,
            u.dfn,
            u.phase_n,
            f.mu_d,
            f.mu_s,
            f.mu_v,
            f.stribeck_velocity,
            f.friction_arm,
            u.dm,
            u.platform_mass,
            u.phase_m,
        ],
        dtype=float,
    )


def controller_params(kind: float, params=None, torque_limit=None, kp=0.0, kd=0.0) -> np.ndarray:
    """The `CONTROLLER_FIELDS` array.

    Args:
        kind: `KIND_ARC`, `KIND_NOMINAL` or `KIND_PD`.
        params: The `ARCParameters` (ARC and nominal control).
        torque_limit: Per-motor limit [N m] or ``None`` (inf: none).
        kp: PD proportional gain.
        kd: PD derivative gain.
    """
    p = params
    arc = (
        [
            p.a,
            p.b,
            p.d,
            p.gamma,
            p.eps,
            p.v1,
            p.v2,
            p.v3,
            float(p.leakage_exponent == "negative"),
            float(p.dead_zone == "paper"),
            float(p.gamma_form == "quadratic"),
            float(p.adaptation_integrator == "exact"),
        ]
        if p is not None
        else [0.0] * 12
    )
    limit = math.inf if torque_limit is None else float(torque_limit)
    return np.array([kind, *arc, limit, kp, kd], dtype=float)


# --- kinematics ----------------------------------------------------------------------------------


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
def _workspace_status(delta, sb, det, geo):  # pragma: no cover - compiled
    for k in range(3):
        if not geo[9] <= delta[k] <= geo[10]:
            return STATUS_JOINT_RANGE + k
        if abs(sb[k]) <= geo[11]:
            return STATUS_SERIAL + k
    if abs(det) <= geo[12]:
        return STATUS_PARALLEL
    return STATUS_OK


@njit(cache=True)
def workspace_status(delta, rows, geo):  # pragma: no cover - compiled
    """`STATUS_OK` or why delta (with its forearm rows from `forward`) is outside the workspace."""
    la = geo[0]
    sb = np.empty(3)
    for k in range(3):
        s, c = math.sin(delta[k]), math.cos(delta[k])
        sb[k] = -la * (s * (geo[3 + k] * rows[k, 0] + geo[6 + k] * rows[k, 1]) + c * rows[k, 2])
    inv = np.empty((3, 3))
    return _workspace_status(delta, sb, _inverse3(rows, inv), geo)


@njit(cache=True)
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


# --- the lumped model ----------------------------------------------------------------------------


@njit(cache=True)
def lumped_terms(delta, rate, geo, lump, mass, cor, grav):  # pragma: no cover - compiled
    """Appendix-A M, C, G into the given arrays; a status code (workspace checked).

    ``lump = [arm_inertia, arm_gravity, moving_mass, gravity_accel]``.
    """
    p, rows = np.empty(3), np.empty((3, 3))
    jac, jac_dot = np.empty((3, 3)), np.empty((3, 3))
    status = jacobians(delta, rate, geo, True, p, rows, jac, jac_dot)
    if status != STATUS_OK:
        return status
    a, ag, m = lump[0], lump[1], lump[2]
    mg = m * lump[3]
    for i in range(3):
        for j in range(3):
            mass[i, j] = m * (jac[0, i] * jac[0, j] + jac[1, i] * jac[1, j] + jac[2, i] * jac[2, j])
            cor[i, j] = m * (
                jac[0, i] * jac_dot[0, j] + jac[1, i] * jac_dot[1, j] + jac[2, i] * jac_dot[2, j]
            )
        mass[i, i] += a
        grav[i] = -ag * math.cos(delta[i]) + mg * jac[2, i]
    return STATUS_OK


# --- uncertainty ---------------------------------------------------------------------------------


@njit(cache=True)
def joint_load(t, rates, u, out):  # pragma: no cover - compiled
    """Fe(t) + Mf(delta_dot, t) on the active joints into ``out`` (3,) [N m]."""
    if u[0] != 0.0:
        scale = 1.0 + u[1] * math.cos(2.0 * t + u[2])
        for k in range(3):
            out[k] = u[3 + k] * scale
    else:
        for k in range(3):
            out[k] = 0.0
    if u[6] != 0.0:
        fn = u[7] * (1.0 + u[8] * math.sin(t + u[9]))
        coulomb, static = u[10] * fn, u[11] * fn
        inv_vs = 1.0 / u[13]
        for k in range(3):
            rate = rates[k]
            if rate != 0.0:
                x = rate * inv_vs
                level = coulomb + (static - coulomb) * math.exp(-x * x)
                out[k] += (math.copysign(level, rate) + u[12] * rate) * u[14]


@njit(cache=True)
def apply_uncertainty(
    t, qvel, dadr, u, platform, mass0, inertia0, body_mass, body_inertia, qfrc_applied
):  # pragma: no cover - compiled
    """One physics step's uncertainty on a MuJoCo model/data: mo(t) and -(Fe + Mf) on the joints.

    The platform body's mass becomes ``mass0 + mo_bar (1 + Dm sin(t + phase_m) - 1)`` with its
    inertia scaled alike (only when Dm != 0); ``qfrc_applied`` at the active dofs gets the load.
    """
    if u[15] != 0.0:
        mass = mass0 + u[16] * ((1.0 + u[15] * math.sin(t + u[17])) - 1.0)
        body_mass[platform] = mass
        for j in range(3):
            body_inertia[platform, j] = inertia0[j] * (mass / mass0)
    rates = np.empty(3)
    for k in range(3):
        rates[k] = qvel[dadr[k]]
    load = np.empty(3)
    joint_load(t, rates, u, load)
    for k in range(3):
        qfrc_applied[dadr[k]] = -load[k]


# --- the controllers -----------------------------------------------------------------------------


@njit(cache=True)
def arc_parts(
    mass, cor, grav, load, delta, rate, d_d, d_dot, d_ddot, prm, c1, c2, s
):  # pragma: no cover - compiled
    """C1, C2 and s into the given arrays; returns the bound factor g (`control.ARC.parts`)."""
    a = prm[1]
    r, r_dot = np.empty(3), np.empty(3)
    acc_ref, vel_ref = np.empty(3), np.empty(3)
    for k in range(3):
        r[k] = delta[k] - d_d[k]
        r_dot[k] = rate[k] - d_dot[k]
        acc_ref[k] = d_ddot[k] - a * r_dot[k]  # delta_d_ddot - A r_dot
        vel_ref[k] = d_dot[k] - a * r[k]  # delta_d_dot - A r
    for i in range(3):
        acc = 0.0
        for j in range(3):
            acc += mass[i, j] * acc_ref[j] + cor[i, j] * vel_ref[j]
        c1[i] = acc + grav[i] + load[i]
        c2[i] = -prm[2] * r[i] - prm[3] * r_dot[i]
        s[i] = r_dot[i] + a * r[i]
    norm_vel = math.sqrt(vel_ref[0] ** 2 + vel_ref[1] ** 2 + vel_ref[2] ** 2)
    g = math.sqrt(acc_ref[0] ** 2 + acc_ref[1] ** 2 + acc_ref[2] ** 2) + norm_vel + 1.0
    if prm[11] != 0.0:
        g += norm_vel * norm_vel
    return g


@njit(cache=True)
def adapt(rho, s_norm, g, dt, prm):  # pragma: no cover - compiled
    """rho_hat after one control period of the adaptive law (leakage + dead zone)."""
    exponent = -s_norm if prm[9] != 0.0 else s_norm
    leak = prm[7] * math.exp(exponent) + prm[8]
    adapting = prm[10] == 0.0 or s_norm * g > prm[5]
    drive = prm[6] * s_norm * g if adapting else 0.0
    if prm[12] == 0.0 or leak == 0.0:
        return rho + dt * (drive - leak * rho)
    # rho_dot = drive - leak rho with both held: rho -> drive/leak exponentially.
    target = drive / leak
    return target + (rho - target) * math.exp(-leak * dt)


@njit(cache=True)
def control_torque(
    mass, cor, grav, load, delta, rate, d_d, d_dot, d_ddot, prm, state, dt, tau
):  # pragma: no cover - compiled
    """The torque of the controller ``prm[0]`` into ``tau`` (limited), advancing ``state``.

    ``state = [rho_hat, gamma_bound]``: on entry rho_hat is the estimate this torque uses; on
    return it is advanced one period and gamma_bound is the bound used (both nan when unused).
    """
    kind = prm[0]
    if kind == KIND_PD:
        for k in range(3):
            tau[k] = grav[k] - prm[14] * (delta[k] - d_d[k]) - prm[15] * (rate[k] - d_dot[k])
    else:
        c1, c2, s = np.empty(3), np.empty(3), np.empty(3)
        g = arc_parts(mass, cor, grav, load, delta, rate, d_d, d_dot, d_ddot, prm, c1, c2, s)
        if kind == KIND_ARC:
            gamma_bound = state[0] * g
            state[1] = gamma_bound
            gain = -prm[4] * gamma_bound * gamma_bound
            s_norm = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
            state[0] = adapt(state[0], s_norm, g, dt, prm)
            for k in range(3):
                tau[k] = c1[k] + c2[k] + gain * s[k]
        else:
            for k in range(3):
                tau[k] = c1[k] + c2[k]
    limit = prm[13]
    for k in range(3):  # comparisons keep a nan torque nan: the runner reports it
        if tau[k] > limit:
            tau[k] = limit
        elif tau[k] < -limit:
            tau[k] = -limit


# --- monitoring ----------------------------------------------------------------------------------


@njit(cache=True)
def closure_error(efc_pos, loop_rows):  # pragma: no cover - compiled
    """Largest rod-end / anchor gap among the loop-closure equality rows of ``efc_pos`` [m]."""
    worst = 0.0
    for i in range(0, loop_rows.shape[0], 3):
        g0, g1, g2 = efc_pos[loop_rows[i]], efc_pos[loop_rows[i + 1]], efc_pos[loop_rows[i + 2]]
        gap2 = g0 * g0 + g1 * g1 + g2 * g2
        if gap2 > worst or gap2 != gap2:  # a nan becomes and stays the result
            worst = gap2
    return math.sqrt(worst)


# --- the compiled twin of PinocchioNominal's reduction -----------------------------------------
#
# `PinocchioNominal` calls Pinocchio for every rigid-body quantity; each call costs microseconds
# of Python overhead, ~70 us per (M, C, G). Here the same reduction runs as one compiled kernel
# (`pin_terms`) on arrays exported from the Pinocchio model (`export_pinocchio`): the kinematic
# tree (joint types, parents, placements), the body inertias, the loop-closure sites and gravity.
# It evaluates what Pinocchio does, in its conventions (spatial vectors linear then angular,
# expressed in the world frame):
#
# - world joint placements and motion subspaces J (``computeJointJacobians``) and their time
#   variation ``dJ_c = v_c x J_c`` (``computeJointJacobiansTimeVariation``);
# - the loop-closure Jacobian K (rod-end minus anchor point Jacobians) and K_dot, then
#   ``S = [I; -K_p^-1 K_a]`` and ``S_dot = [0; -K_p^-1 K_dot S]``;
# - with ``A_b = J_b S`` per body b and its spatial inertia I_b: ``M = sum A_b^T I_b A_b``
#   (crba), ``G = sum A_b^T I_b a_g`` (computeGeneralizedGravity) and
#   ``C = sum A_b^T (I_b A_dot_b + B_b A_b)`` with Pinocchio's Coriolis factorisation
#   ``B_b = I_b.variation(v_b / 2) + forceCross(I_b v_b / 2)`` (computeCoriolisMatrix), which is
#   ``S^T (M_q S_dot + C_q S)``.
#
# It equals `PinocchioNominal.terms` to rounding (tests/test_kernels.py); Pinocchio stays the
# reference, and the compiled loop runs this twin for the Pinocchio nominal models. The model
# travels as two flat arrays (``ints``, ``floats``) whose layout `export_pinocchio` records in the
# first entries of ``ints`` (`PIN_INT_FIELDS`, `PIN_FLOAT_FIELDS`).

#: Joint type codes.
RX, RY, RZ, PX, PY, PZ, SPHERICAL = range(7)
_JOINT_CODES = {
    "JointModelRX": RX, "JointModelRY": RY, "JointModelRZ": RZ,
    "JointModelPX": PX, "JointModelPY": PY, "JointModelPZ": PZ,
    "JointModelSpherical": SPHERICAL,
}  # fmt: skip

#: Integer arrays, in order, after the 4-entry header [njoints, nv, nq, nframes].
PIN_INT_FIELDS = (
    "jtype", "parent", "idx_q", "idx_v", "nvj", "support", "frame_joint", "active_v",
    "passive_v", "iq_active", "iq_rods", "iq_slides", "iq_ball",
)  # fmt: skip
#: Float arrays, in order.
PIN_FLOAT_FIELDS = (
    "rot", "trans", "mass", "lever", "inertia", "frame_rot", "frame_trans", "gravity", "p0",
    "config",
)  # fmt: skip
_HEADER = 4
_NI = len(PIN_INT_FIELDS)
#: Most velocity columns a joint and its ancestors span (the ``support`` rows, -1 padded).
MAX_SUPPORT = 8
#: `pin_terms` status for a singular loop-closure Jacobian (the other codes: `kernels`).
STATUS_SINGULAR = 50


def export_pinocchio(nominal) -> tuple[np.ndarray, np.ndarray]:
    """The ``(ints, floats)`` arrays of a `nominal.PinocchioNominal` (its current platform mass).

    Raises:
        ModelError: For a joint type the kernel does not implement.
    """
    from delta_arc.errors import ModelError

    model, cmap = nominal.model, nominal.map
    nj, nv = model.njoints, model.nv
    ints: dict[str, np.ndarray] = {}
    floats: dict[str, np.ndarray] = {}
    jtype, support = np.zeros(nj, np.int64), np.full((nj, MAX_SUPPORT), -1, np.int64)
    for i in range(1, nj):
        name = model.joints[i].shortname()
        if name not in _JOINT_CODES:
            raise ModelError(nominal.path, f"joint {model.names[i]!r} is a {name}: no kernel")
        jtype[i] = _JOINT_CODES[name]
        cols: list[int] = []
        j = i
        while j > 0:
            lo = model.joints[j].idx_v
            cols.extend(range(lo, lo + model.joints[j].nv))
            j = model.parents[j]
        if len(cols) > MAX_SUPPORT:
            raise ModelError(nominal.path, f"joint {model.names[i]!r} has over {MAX_SUPPORT} dofs")
        support[i, : len(cols)] = sorted(cols)
    ints["jtype"] = jtype
    ints["parent"] = np.array(model.parents, np.int64)
    ints["idx_q"] = np.array([max(j.idx_q, 0) for j in model.joints], np.int64)
    ints["idx_v"] = np.array([max(j.idx_v, 0) for j in model.joints], np.int64)
    ints["nvj"] = np.array([0] + [model.joints[i].nv for i in range(1, nj)], np.int64)
    ints["support"] = support
    frames = nominal._frame_list  # rod end, anchor, rod end, anchor, ...
    ints["frame_joint"] = np.array([model.frames[f].parentJoint for f in frames], np.int64)
    ints["active_v"] = np.asarray(nominal._active_v, np.int64)
    ints["passive_v"] = np.asarray(nominal._passive_v, np.int64)
    ints["iq_active"] = np.array(nominal._iq_active, np.int64)
    ints["iq_rods"] = np.array(nominal._iq_rods, np.int64)  # (arm, side, [pitch, roll])
    ints["iq_slides"] = np.array(nominal._iq_slides, np.int64)
    ints["iq_ball"] = np.array([cmap.ball_q], np.int64)
    floats["rot"] = np.array([m.rotation for m in model.jointPlacements])
    floats["trans"] = np.array([m.translation for m in model.jointPlacements])
    floats["mass"] = np.array([y.mass for y in model.inertias])
    floats["lever"] = np.array([y.lever for y in model.inertias])
    floats["inertia"] = np.array([y.inertia for y in model.inertias])
    floats["frame_rot"] = np.array([model.frames[f].placement.rotation for f in frames])
    floats["frame_trans"] = np.array([model.frames[f].placement.translation for f in frames])
    floats["gravity"] = np.array(model.gravity.linear)
    floats["p0"] = np.array(nominal._p0)
    floats["config"] = np.array(
        [nominal._a0, 1.0 / nominal.geometry.lp, *nominal._cos_alpha, *nominal._sin_alpha]
    )
    # The kernels' fixed sizes: 3 active joints, 2 rods per arm, a square loop-closure block.
    sizes = (len(ints["active_v"]), ints["iq_rods"].size, len(frames) % 2)
    if sizes != (3, 12, 0) or nv - 3 != 3 * (len(frames) // 2):
        raise ModelError(
            nominal.path,
            f"the compiled twin needs 3 active joints, 12 rod joints and nv - 3 = 3 x loops; "
            f"got {sizes[0]} active, {sizes[1]} rod joints, nv={nv}, {len(frames) // 2} loops",
        )
    header = [nj, nv, model.nq, len(frames)]
    int_parts = [ints[k].ravel() for k in PIN_INT_FIELDS]
    float_parts = [np.ascontiguousarray(floats[k], dtype=float).ravel() for k in PIN_FLOAT_FIELDS]
    offsets, at = [], _HEADER + len(PIN_INT_FIELDS) + len(PIN_FLOAT_FIELDS)
    for part in int_parts:
        offsets.append(at)
        at += part.size
    at = 0
    for part in float_parts:
        offsets.append(at)
        at += part.size
    packed_ints = np.concatenate([np.array(header + offsets, np.int64), *int_parts])
    return packed_ints, np.concatenate(float_parts)


@njit(cache=True, inline="always")
def _ints(pi, k, n):  # pragma: no cover - compiled
    at = pi[_HEADER + k]
    return pi[at : at + n]


@njit(cache=True, inline="always")
def _floats(pi, pf, k, n):  # pragma: no cover - compiled
    at = pi[_HEADER + _NI + k]
    return pf[at : at + n]


@njit(cache=True)
def configuration(delta, p, rows, pi, pf, q):  # pragma: no cover - compiled
    """Pinocchio q of the closed chain (`PinocchioNominal.configuration`), into ``q``."""
    nq = pi[2]
    iq_active, iq_rods = _ints(pi, 9, 3), _ints(pi, 10, 12)
    iq_slides, iq_ball = _ints(pi, 11, 3), _ints(pi, 12, 1)
    p0, config = _floats(pi, pf, 8, 3), _floats(pi, pf, 9, 8)
    a0, inv_lp = config[0], config[1]
    for j in range(nq):
        q[j] = 0.0
    q[iq_ball[0] + 3] = 1.0  # identity quaternion, x y z w
    for k in range(3):
        d = delta[k]
        q[iq_active[k]] = d
        ux, uy, uz = rows[k, 0] * inv_lp, rows[k, 1] * inv_lp, rows[k, 2] * inv_lp
        # Into the arm frame (Rz(alpha)^T), then the upper arm's frame (Ry(delta)^T).
        ca, sa = config[2 + k], config[5 + k]
        ax, ay = ca * ux + sa * uy, -sa * ux + ca * uy
        c, s = math.cos(d), math.sin(d)
        bx, bz = c * ax - s * uz, s * ax + c * uz
        roll = math.asin(max(-1.0, min(1.0, ay)))
        pitch = math.atan2(-bx, -bz) - a0
        for side in range(2):
            q[iq_rods[4 * k + 2 * side]] = pitch
            q[iq_rods[4 * k + 2 * side + 1]] = roll
    for k in range(3):
        q[iq_slides[k]] = p[k] - p0[k]


@njit(cache=True, inline="always")
def _joint_rotation(jtype, angle, out):  # pragma: no cover - compiled
    c, s = math.cos(angle), math.sin(angle)
    for a in range(3):
        for b in range(3):
            out[a, b] = 1.0 if a == b else 0.0
    if jtype == RX:
        out[1, 1], out[1, 2], out[2, 1], out[2, 2] = c, -s, s, c
    elif jtype == RY:
        out[0, 0], out[0, 2], out[2, 0], out[2, 2] = c, s, -s, c
    elif jtype == RZ:
        out[0, 0], out[0, 1], out[1, 0], out[1, 1] = c, -s, s, c


@njit(cache=True, inline="always")
def _quat_rotation(x, y, z, w, out):  # pragma: no cover - compiled
    n = 1.0 / math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x * n, y * n, z * n, w * n
    out[0, 0], out[0, 1] = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w)
    out[0, 2], out[1, 0] = 2 * (x * z + y * w), 2 * (x * y + z * w)
    out[1, 1], out[1, 2] = 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    out[2, 0], out[2, 1] = 2 * (x * z - y * w), 2 * (y * z + x * w)
    out[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True)
def _lu_factor(a, piv):  # pragma: no cover - compiled
    """In-place LU with partial pivoting of a square a (row swaps in piv); False if singular."""
    n = a.shape[0]
    for k in range(n):
        best, row = abs(a[k, k]), k
        for r in range(k + 1, n):
            if abs(a[r, k]) > best:
                best, row = abs(a[r, k]), r
        if best == 0.0:
            return False
        piv[k] = row
        if row != k:
            for c in range(n):
                a[k, c], a[row, c] = a[row, c], a[k, c]
        inv = 1.0 / a[k, k]
        for r in range(k + 1, n):
            f = a[r, k] * inv
            a[r, k] = f
            if f != 0.0:
                for c in range(k + 1, n):
                    a[r, c] -= f * a[k, c]
    return True


@njit(cache=True)
def _lu_solve(lu, piv, b):  # pragma: no cover - compiled
    """Solves lu x = b in place for every column of b (n, m)."""
    n, m = b.shape
    for k in range(n):
        if piv[k] != k:
            for c in range(m):
                b[k, c], b[piv[k], c] = b[piv[k], c], b[k, c]
    for k in range(n):
        for r in range(k + 1, n):
            f = lu[r, k]
            if f != 0.0:
                for c in range(m):
                    b[r, c] -= f * b[k, c]
    for k in range(n - 1, -1, -1):
        inv = 1.0 / lu[k, k]
        for c in range(m):
            b[k, c] *= inv
        for r in range(k):
            f = lu[r, k]
            if f != 0.0:
                for c in range(m):
                    b[r, c] -= f * b[k, c]


@njit(cache=True)
def kinematics(q, pi, pf, orot, opos, jac):  # pragma: no cover - compiled
    """World joint placements (orot, opos) and motion subspaces ``jac`` (6, nv) at q.

    Element indexing throughout: in numba a sub-array view costs reference counting, which
    dominated this kernel when it used views.
    """
    nj = pi[0]
    jtype, parent = _ints(pi, 0, nj), _ints(pi, 1, nj)
    idx_q, idx_v = _ints(pi, 2, nj), _ints(pi, 3, nj)
    rot = _floats(pi, pf, 0, 9 * nj).reshape((nj, 3, 3))
    trans = _floats(pi, pf, 1, 3 * nj).reshape((nj, 3))
    local, prot, ppos = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    jac[:, :] = 0.0
    for r in range(3):
        opos[0, r] = 0.0
        for c in range(3):
            orot[0, r, c] = 1.0 if r == c else 0.0
    for i in range(1, nj):
        t, up = jtype[i], parent[i]
        # liMi = placement * joint motion; oMi = oM_parent * liMi.
        for r in range(3):
            for c in range(3):
                prot[r, c] = (
                    orot[up, r, 0] * rot[i, 0, c]
                    + orot[up, r, 1] * rot[i, 1, c]
                    + orot[up, r, 2] * rot[i, 2, c]
                )
            ppos[r] = (
                orot[up, r, 0] * trans[i, 0]
                + orot[up, r, 1] * trans[i, 1]
                + orot[up, r, 2] * trans[i, 2]
                + opos[up, r]
            )
        if PX <= t <= PZ:
            axis = t - PX
            for r in range(3):
                for c in range(3):
                    orot[i, r, c] = prot[r, c]
                opos[i, r] = ppos[r] + prot[r, axis] * q[idx_q[i]]
                jac[r, idx_v[i]] = prot[r, axis]
            continue
        if t == SPHERICAL:
            a = idx_q[i]
            _quat_rotation(q[a], q[a + 1], q[a + 2], q[a + 3], local)
        else:
            _joint_rotation(t, q[idx_q[i]], local)
        for r in range(3):
            opos[i, r] = ppos[r]
            for c in range(3):
                orot[i, r, c] = (
                    prot[r, 0] * local[0, c] + prot[r, 1] * local[1, c] + prot[r, 2] * local[2, c]
                )
        px, py, pz = opos[i, 0], opos[i, 1], opos[i, 2]
        for k in range(1 if t <= RZ else 3):
            axis = t if t <= RZ else k
            col = idx_v[i] + k
            wx, wy, wz = orot[i, 0, axis], orot[i, 1, axis], orot[i, 2, axis]
            # Linear part at the world origin: p x w.
            jac[0, col], jac[1, col], jac[2, col] = (
                py * wz - pz * wy,
                pz * wx - px * wz,
                px * wy - py * wx,
            )
            jac[3, col], jac[4, col], jac[5, col] = wx, wy, wz


@njit(cache=True, inline="always")
def _inertia_row(m, cx, cy, cz, ic, src, ks, dst, kd):  # pragma: no cover - compiled
    """dst[kd] = Y src[ks] for the world spatial inertia Y (mass m, centre c, inertia ic about c).

    Y = [[m E, -m [c]x], [m [c]x, I_c - m [c]x [c]x]]: lin = m (x_l - c x x_a),
    ang = c x lin + I_c x_a.
    """
    ax, ay, az = src[ks, 3], src[ks, 4], src[ks, 5]
    lx = m * (src[ks, 0] - (cy * az - cz * ay))
    ly = m * (src[ks, 1] - (cz * ax - cx * az))
    lz = m * (src[ks, 2] - (cx * ay - cy * ax))
    dst[kd, 0], dst[kd, 1], dst[kd, 2] = lx, ly, lz
    dst[kd, 3] = cy * lz - cz * ly + ic[0, 0] * ax + ic[0, 1] * ay + ic[0, 2] * az
    dst[kd, 4] = cz * lx - cx * lz + ic[1, 0] * ax + ic[1, 1] * ay + ic[1, 2] * az
    dst[kd, 5] = cx * ly - cy * lx + ic[2, 0] * ax + ic[2, 1] * ay + ic[2, 2] * az


@njit(cache=True)
def pin_terms(delta, rate, geo, pi, pf, mass, cor, grav):  # pragma: no cover - compiled
    """M, C, G of the reduced Pinocchio model into the given arrays; a status code.

    The `STATUS_*` codes of `jacobians`, or `STATUS_SINGULAR`.
    """
    nj, nv, nq, nf = pi[0], pi[1], pi[2], pi[3]
    p, rows = np.empty(3), np.empty((3, 3))
    if not forward(delta, geo, p, rows):
        return STATUS_UNASSEMBLABLE
    status = workspace_status(delta, rows, geo)
    if status != STATUS_OK:
        return status
    q = np.empty(nq)
    configuration(delta, p, rows, pi, pf, q)
    orot, opos = np.empty((nj, 3, 3)), np.empty((nj, 3))
    jac = np.empty((6, nv))
    kinematics(q, pi, pf, orot, opos, jac)
    support = _ints(pi, 5, nj * MAX_SUPPORT).reshape((nj, MAX_SUPPORT))
    frame_joint = _ints(pi, 6, nf)
    active, passive = _ints(pi, 7, 3), _ints(pi, 8, nv - 3)
    ft = _floats(pi, pf, 6, 3 * nf).reshape((nf, 3))
    # Loop-closure points and K: rows 3l..3l+2 = J(rod end) - J(anchor), linear, at each point:
    # column c contributes v_c + w_c x x.
    nrows = 3 * (nf // 2)
    points = np.empty((nf, 3))
    kmat = np.zeros((nrows, nv))
    for f in range(nf):
        j = frame_joint[f]
        for r in range(3):
            points[f, r] = (
                orot[j, r, 0] * ft[f, 0] + orot[j, r, 1] * ft[f, 1] + orot[j, r, 2] * ft[f, 2]
            ) + opos[j, r]
        x0, x1, x2 = points[f, 0], points[f, 1], points[f, 2]
        sign = 1.0 if f % 2 == 0 else -1.0
        r0 = 3 * (f // 2)
        for n in range(MAX_SUPPORT):
            c = support[j, n]
            if c < 0:
                break
            wx, wy, wz = jac[3, c], jac[4, c], jac[5, c]
            kmat[r0, c] += sign * (jac[0, c] + wy * x2 - wz * x1)
            kmat[r0 + 1, c] += sign * (jac[1, c] + wz * x0 - wx * x2)
            kmat[r0 + 2, c] += sign * (jac[2, c] + wx * x1 - wy * x0)
    kp, sp = np.empty((nrows, nrows)), np.empty((nrows, 3))
    for r in range(nrows):
        for c in range(nrows):
            kp[r, c] = kmat[r, passive[c]]
        for c in range(3):
            sp[r, c] = -kmat[r, active[c]]
    piv = np.empty(nrows, np.int64)
    if not _lu_factor(kp, piv):
        return STATUS_SINGULAR
    _lu_solve(kp, piv, sp)
    # S = [I; -K_p^-1 K_a] (rows in velocity order).
    smat = np.zeros((nv, 3))
    for c in range(3):
        smat[active[c], c] = 1.0
    for r in range(nrows):
        for c in range(3):
            smat[passive[r], c] = sp[r, c]
    qdot = np.empty(nv)
    for c in range(nv):
        qdot[c] = smat[c, 0] * rate[0] + smat[c, 1] * rate[1] + smat[c, 2] * rate[2]
    # Body velocities v_i = J_i qdot, then dJ columns v_i x J_c for the joint's own columns.
    ov = np.zeros((nj, 6))
    for i in range(1, nj):
        for n in range(MAX_SUPPORT):
            c = support[i, n]
            if c < 0:
                break
            for r in range(6):
                ov[i, r] += jac[r, c] * qdot[c]
    idx_v, nvj = _ints(pi, 3, nj), _ints(pi, 4, nj)
    djac = np.empty((6, nv))
    for i in range(1, nj):
        vx, vy, vz, wx, wy, wz = ov[i, 0], ov[i, 1], ov[i, 2], ov[i, 3], ov[i, 4], ov[i, 5]
        for c in range(idx_v[i], idx_v[i] + nvj[i]):
            lx, ly, lz, ax, ay, az = (
                jac[0, c],
                jac[1, c],
                jac[2, c],
                jac[3, c],
                jac[4, c],
                jac[5, c],
            )
            # Motion cross product (w x m_l + v_l x m_w, w x m_w).
            djac[0, c] = wy * lz - wz * ly + vy * az - vz * ay
            djac[1, c] = wz * lx - wx * lz + vz * ax - vx * az
            djac[2, c] = wx * ly - wy * lx + vx * ay - vy * ax
            djac[3, c] = wy * az - wz * ay
            djac[4, c] = wz * ax - wx * az
            djac[5, c] = wx * ay - wy * ax
    # K_dot S: d/dt (v_c + w_c x x) = dv_c + dw_c x x + w_c x x_dot, x_dot the point's velocity.
    kdot_s = np.zeros((nrows, 3))
    for f in range(nf):
        j = frame_joint[f]
        sign = 1.0 if f % 2 == 0 else -1.0
        r0 = 3 * (f // 2)
        x0, x1, x2 = points[f, 0], points[f, 1], points[f, 2]
        xd0 = xd1 = xd2 = 0.0
        for n in range(MAX_SUPPORT):
            c = support[j, n]
            if c < 0:
                break
            wx, wy, wz = jac[3, c], jac[4, c], jac[5, c]
            xd0 += (jac[0, c] + wy * x2 - wz * x1) * qdot[c]
            xd1 += (jac[1, c] + wz * x0 - wx * x2) * qdot[c]
            xd2 += (jac[2, c] + wx * x1 - wy * x0) * qdot[c]
        for n in range(MAX_SUPPORT):
            c = support[j, n]
            if c < 0:
                break
            wx, wy, wz = jac[3, c], jac[4, c], jac[5, c]
            dx, dy, dz = djac[3, c], djac[4, c], djac[5, c]
            e0 = sign * (djac[0, c] + dy * x2 - dz * x1 + wy * xd2 - wz * xd1)
            e1 = sign * (djac[1, c] + dz * x0 - dx * x2 + wz * xd0 - wx * xd2)
            e2 = sign * (djac[2, c] + dx * x1 - dy * x0 + wx * xd1 - wy * xd0)
            for k in range(3):
                kdot_s[r0, k] += e0 * smat[c, k]
                kdot_s[r0 + 1, k] += e1 * smat[c, k]
                kdot_s[r0 + 2, k] += e2 * smat[c, k]
    _lu_solve(kp, piv, kdot_s)
    sdot = np.zeros((nv, 3))
    for r in range(nrows):
        for c in range(3):
            sdot[passive[r], c] = -kdot_s[r, c]
    # Sum over bodies of A^T Y A, A^T (Y A_dot + B A), A^T Y a_g (world frame), A = J_body S.
    body_mass = _floats(pi, pf, 2, nj)
    lever = _floats(pi, pf, 3, 3 * nj).reshape((nj, 3))
    inertia = _floats(pi, pf, 4, 9 * nj).reshape((nj, 3, 3))
    gravity = _floats(pi, pf, 7, 3)
    mass[:, :] = 0.0
    cor[:, :] = 0.0
    grav[:] = 0.0
    big_a, big_adot = np.empty((3, 6)), np.empty((3, 6))  # row k: column k of A, A_dot
    ya, xs, terms = np.empty((3, 6)), np.empty((3, 6)), np.empty((3, 6))
    half, h = np.empty((1, 6)), np.empty((1, 6))
    tmp, ic = np.empty((3, 3)), np.empty((3, 3))
    for i in range(1, nj):
        m = body_mass[i]
        if m == 0.0 and not np.any(inertia[i]):
            continue  # no inertia at all (the carriages): nothing to add
        big_a[:, :] = 0.0
        big_adot[:, :] = 0.0
        for n in range(MAX_SUPPORT):
            c = support[i, n]
            if c < 0:
                break
            for k in range(3):
                s_ck, sd_ck = smat[c, k], sdot[c, k]
                for r in range(6):
                    big_a[k, r] += jac[r, c] * s_ck
                    big_adot[k, r] += djac[r, c] * s_ck + jac[r, c] * sd_ck
        cx, cy, cz = (
            (
                orot[i, 0, 0] * lever[i, 0]
                + orot[i, 0, 1] * lever[i, 1]
                + orot[i, 0, 2] * lever[i, 2]
            )
            + opos[i, 0],
            (
                orot[i, 1, 0] * lever[i, 0]
                + orot[i, 1, 1] * lever[i, 1]
                + orot[i, 1, 2] * lever[i, 2]
            )
            + opos[i, 1],
            (
                orot[i, 2, 0] * lever[i, 0]
                + orot[i, 2, 1] * lever[i, 1]
                + orot[i, 2, 2] * lever[i, 2]
            )
            + opos[i, 2],
        )
        for r in range(3):  # R I R^T
            for c in range(3):
                tmp[r, c] = (
                    orot[i, r, 0] * inertia[i, 0, c]
                    + orot[i, r, 1] * inertia[i, 1, c]
                    + orot[i, r, 2] * inertia[i, 2, c]
                )
        for r in range(3):
            for c in range(3):
                ic[r, c] = (
                    tmp[r, 0] * orot[i, c, 0]
                    + tmp[r, 1] * orot[i, c, 1]
                    + tmp[r, 2] * orot[i, c, 2]
                )
        for r in range(6):
            half[0, r] = 0.5 * (
                big_a[0, r] * rate[0] + big_a[1, r] * rate[1] + big_a[2, r] * rate[2]
            )
        _inertia_row(m, cx, cy, cz, ic, half, 0, h, 0)  # h / 2 = Y v / 2
        vx, vy, vz, wx, wy, wz = (
            half[0, 0],
            half[0, 1],
            half[0, 2],
            half[0, 3],
            half[0, 4],
            half[0, 5],
        )
        hx, hy, hz, gx, gy, gz = h[0, 0], h[0, 1], h[0, 2], h[0, 3], h[0, 4], h[0, 5]
        for k in range(3):
            _inertia_row(m, cx, cy, cz, ic, big_a, k, ya, k)
            lx, ly, lz = big_a[k, 0], big_a[k, 1], big_a[k, 2]
            ax, ay, az = big_a[k, 3], big_a[k, 4], big_a[k, 5]
            # x = a_dot - (v/2) x a (motion cross), then Y x.
            xs[k, 0] = big_adot[k, 0] - (wy * lz - wz * ly + vy * az - vz * ay)
            xs[k, 1] = big_adot[k, 1] - (wz * lx - wx * lz + vz * ax - vx * az)
            xs[k, 2] = big_adot[k, 2] - (wx * ly - wy * lx + vx * ay - vy * ax)
            xs[k, 3] = big_adot[k, 3] - (wy * az - wz * ay)
            xs[k, 4] = big_adot[k, 4] - (wz * ax - wx * az)
            xs[k, 5] = big_adot[k, 5] - (wx * ay - wy * ax)
            _inertia_row(m, cx, cy, cz, ic, xs, k, terms, k)
            # + (v/2) x* (Y a) (force cross: (w x f_l, v x f_l + w x f_a)) + X(h/2) a with
            # X(f) a = (-f_l x a_a, -f_l x a_l - f_a x a_a) (Pinocchio's forceCross).
            fx, fy, fz = ya[k, 0], ya[k, 1], ya[k, 2]
            tx, ty, tz = ya[k, 3], ya[k, 4], ya[k, 5]
            terms[k, 0] += wy * fz - wz * fy - (hy * az - hz * ay)
            terms[k, 1] += wz * fx - wx * fz - (hz * ax - hx * az)
            terms[k, 2] += wx * fy - wy * fx - (hx * ay - hy * ax)
            terms[k, 3] += (
                vy * fz - vz * fy + wy * tz - wz * ty - (hy * lz - hz * ly) - (gy * az - gz * ay)
            )
            terms[k, 4] += (
                vz * fx - vx * fz + wz * tx - wx * tz - (hz * lx - hx * lz) - (gz * ax - gx * az)
            )
            terms[k, 5] += (
                vx * fy - vy * fx + wx * ty - wy * tx - (hx * ly - hy * lx) - (gx * ay - gy * ax)
            )
        for k in range(3):
            for j in range(3):
                mj = 0.0
                cj = 0.0
                for r in range(6):
                    mj += big_a[j, r] * ya[k, r]
                    cj += big_a[j, r] * terms[k, r]
                mass[j, k] += mj
                cor[j, k] += cj
            # a_g = -gravity (linear): the generalized force that holds the body up.
            grav[k] -= ya[k, 0] * gravity[0] + ya[k, 1] * gravity[1] + ya[k, 2] * gravity[2]
    return STATUS_OK


# --- the compiled loop ---------------------------------------------------------------------------
#
# The runner's compiled loop: one control tick (`tick`) and the divergence test (`check`). A tick
# on a MuJoCo plant observes the state, evaluates the nominal model (`lumped_terms` or
# `pin_terms`), computes the torque (`control_torque`), writes the log row, sets the motor
# controls and applies the first physics step's uncertainty. `runner` drives it.

#: Nominal model kinds of `tick`.
NOMINAL_LUMPED, NOMINAL_PINOCCHIO = 0, 1

#: Layout of the integer index array of `tick` (built by `runner`).
INDEX_FIELDS = (
    "qadr0", "qadr1", "qadr2", "dadr0", "dadr1", "dadr2",
    "slide_qadr0", "slide_qadr1", "slide_qadr2", "ctrl0", "ctrl1", "ctrl2",
    "platform_body", "record_qpos",
)  # fmt: skip
#: Layout of the plant float array of `tick` and `check`.
PLANT_FIELDS = (
    "mass0", "inertia0_x", "inertia0_y", "inertia0_z", "slide_origin_x", "slide_origin_y",
    "slide_origin_z", "max_torque", "max_joint_speed", "max_loop_closure_error",
)  # fmt: skip
#: Columns of the row buffer `tick` writes, before the qpos columns.
ROW_FIELDS = {
    "delta": (0, 3), "delta_dot": (3, 6), "tau": (6, 9), "rho_hat": (9, 10),
    "gamma_bound": (10, 11), "platform_pos": (11, 14), "loop_closure_error": (14, 15),
}  # fmt: skip
ROW_QPOS = 15
#: Reference columns: t, delta_d, delta_d_dot, delta_d_ddot.
REF_WIDTH = 10

STATUS_TORQUE = 40  # the torque passed max_torque (or is nan); out[0] = the peak
STATUS_NONFINITE = 41  # this and the next two: `check`'s
STATUS_SPEED = 42  # out[0] = the speed
STATUS_CLOSURE = 43  # out[0] = the loop-closure error
CHECK_STATUSES = (STATUS_NONFINITE, STATUS_SPEED, STATUS_CLOSURE)


@njit(cache=True)
def tick(
    k, t_phys, qpos, qvel, efc_pos, loop_rows, ctrl, qfrc_applied, body_mass, body_inertia,
    idx, plant, ref, geo, nominal, lump, pin_i, pin_f, prm, u_plant, u_nominal, state, dt,
    rows, out,
):  # fmt: skip  # pragma: no cover - compiled
    """One control tick of the runner on a MuJoCo plant.

    ``nominal`` picks the model: `NOMINAL_LUMPED` (``lump``, see `kernels.lumped_terms`) or
    `NOMINAL_PINOCCHIO` (``pin_i``, ``pin_f`` from `export_pinocchio`).

    Observes, computes the torque (`control_torque`), writes row k of ``rows`` (`ROW_FIELDS`,
    then qpos when ``idx[13]``), sets ``ctrl`` and applies the first physics step's uncertainty at
    ``t_phys``. For k > 0 it first runs `check` on the state the last period left. Returns a
    status: one of `check`'s (nothing written), a workspace code (nothing written),
    `STATUS_TORQUE` (row written, ``ctrl`` untouched) or `STATUS_OK`.
    """
    if k > 0:
        status = check(qpos, qvel, efc_pos, loop_rows, idx, plant, out)
        if status != STATUS_OK:
            return status
    delta, rate = np.empty(3), np.empty(3)
    for j in range(3):
        delta[j] = qpos[idx[j]]
        rate[j] = qvel[idx[3 + j]]
    r = ref[k]
    d_d, d_dot, d_ddot = r[1:4], r[4:7], r[7:10]
    mass, cor, grav = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    if nominal == NOMINAL_LUMPED:
        status = lumped_terms(delta, rate, geo, lump, mass, cor, grav)
    else:
        status = pin_terms(delta, rate, geo, pin_i, pin_f, mass, cor, grav)
    if status != STATUS_OK:
        return status
    load = np.empty(3)
    joint_load(0.0, rate, u_nominal, load)  # the nominal friction and disturbance C1 cancels
    rho = state[0]
    tau = np.empty(3)
    control_torque(mass, cor, grav, load, delta, rate, d_d, d_dot, d_ddot, prm, state, dt, tau)
    row = rows[k]
    peak = 0.0
    for j in range(3):
        row[j], row[3 + j], row[6 + j] = delta[j], rate[j], tau[j]
        row[11 + j] = qpos[idx[6 + j]] + plant[4 + j]
        if abs(tau[j]) > peak or tau[j] != tau[j]:  # a nan becomes and stays the peak
            peak = abs(tau[j])
    row[9], row[10] = rho, state[1]
    row[14] = closure_error(efc_pos, loop_rows)
    if idx[13]:
        for j in range(qpos.shape[0]):
            row[ROW_QPOS + j] = qpos[j]
    if not peak <= plant[7]:
        out[0] = peak
        return STATUS_TORQUE
    for j in range(3):
        ctrl[idx[9 + j]] = tau[j]
    inertia0 = plant[1:4]
    apply_uncertainty(
        t_phys, qvel, idx[3:6], u_plant, idx[12], plant[0], inertia0, body_mass, body_inertia,
        qfrc_applied,
    )  # fmt: skip
    return STATUS_OK


@njit(cache=True)
def check(qpos, qvel, efc_pos, loop_rows, idx, plant, out):  # pragma: no cover - compiled
    """The runner's divergence test after a control period: a `STATUS_*` code, value in out[0]."""
    total = 0.0
    for j in range(qpos.shape[0]):
        total += qpos[j]
    for j in range(qvel.shape[0]):
        total += qvel[j]
    if not math.isfinite(total):
        return STATUS_NONFINITE
    speed = 0.0
    for j in range(3):
        speed = max(speed, abs(qvel[idx[3 + j]]))
    if speed > plant[8]:
        out[0] = speed
        return STATUS_SPEED
    closure = closure_error(efc_pos, loop_rows)
    if closure > plant[9]:
        out[0] = closure
        return STATUS_CLOSURE
    return STATUS_OK
