"""Compiled (numba) kernels: the per-tick arithmetic, written once and used by both loops.

Kinematics, the lumped model, the uncertainty and the ARC law live here. The Python classes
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


# --- the compiled loop ---------------------------------------------------------------------------

#: Layout of the integer index array of `tick` (`plant_indices`).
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
STATUS_NONFINITE = 41
STATUS_SPEED = 42  # out[0] = the speed
STATUS_CLOSURE = 43  # out[0] = the loop-closure error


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


@njit(cache=True)
def tick(
    k, t_phys, qpos, qvel, efc_pos, loop_rows, ctrl, qfrc_applied, body_mass, body_inertia,
    idx, plant, ref, geo, lump, prm, u_plant, u_nominal, state, dt, rows, out,
):  # fmt: skip  # pragma: no cover - compiled
    """One control tick of the runner on a MuJoCo plant with the lumped nominal model.

    Observes, computes the torque (`control_torque`), writes row k of ``rows`` (`ROW_FIELDS`,
    then qpos when ``idx[13]``), sets ``ctrl`` and applies the first physics step's uncertainty at
    ``t_phys``. Returns a status: a workspace code (nothing written), `STATUS_TORQUE` (row
    written, ``ctrl`` untouched) or `STATUS_OK`.
    """
    delta, rate = np.empty(3), np.empty(3)
    for j in range(3):
        delta[j] = qpos[idx[j]]
        rate[j] = qvel[idx[3 + j]]
    r = ref[k]
    d_d, d_dot, d_ddot = r[1:4], r[4:7], r[7:10]
    mass, cor, grav = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    status = lumped_terms(delta, rate, geo, lump, mass, cor, grav)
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
