"""The plant's uncertainty (the paper's section 5.2): its compiled kernels, and its values.

The values (`Uncertainty`, `StribeckFriction`, the array layout the kernels read) are defined,
without numba, in `delta_arc.dynamics.uncertainty_model` and re-exported here.
"""

from __future__ import annotations

import math

import numpy as np

from delta_arc._jit import kernel
from delta_arc.dynamics.uncertainty_model import (
    U_DFE,
    U_DFN,
    U_DISTURBANCE_ON,
    U_DM,
    U_FE,
    U_FRICTION_ARM,
    U_FRICTION_ON,
    U_MU_D,
    U_MU_S,
    U_MU_V,
    U_NORMAL_FORCE,
    U_PHASE_E,
    U_PHASE_M,
    U_PHASE_N,
    U_PLATFORM_MASS,
    U_STRIBECK_VELOCITY,
    UNCERTAINTY_FIELDS,
    UNCERTAINTY_SCALARS,
    StribeckFriction,
    Uncertainty,
    uncertainty_fields,
    uncertainty_params,
)

__all__ = [
    "UNCERTAINTY_FIELDS",
    "UNCERTAINTY_SCALARS",
    "StribeckFriction",
    "Uncertainty",
    "apply_uncertainty",
    "disturbance_into",
    "joint_load",
    "normal_force_of",
    "uncertainty_fields",
    "uncertainty_params",
    "uncertainty_signals",
]


# --- compiled kernels -----------------------------------------------------------------------------


@kernel
def disturbance_into(t, u, out):  # pragma: no cover - compiled
    """Fe(t) (n,) into ``out`` [N m]; zeros when the disturbance is off."""
    n = out.shape[0]
    if u[U_DISTURBANCE_ON] != 0.0:
        scale = 1.0 + u[U_DFE] * math.cos(2.0 * t + u[U_PHASE_E])
        for k in range(n):
            out[k] = u[U_FE + k] * scale
    else:
        for k in range(n):
            out[k] = 0.0


@kernel
def normal_force_of(t, u):  # pragma: no cover - compiled
    """Fn(t) [N] (whether or not friction is on)."""
    return u[U_NORMAL_FORCE] * (1.0 + u[U_DFN] * math.sin(t + u[U_PHASE_N]))


@kernel
def joint_load(t, rates, u, out):  # pragma: no cover - compiled
    """Fe(t) + Mf(delta_dot, t) on the n actuated joints into ``out`` (n,) [N m]."""
    n = out.shape[0]
    disturbance_into(t, u, out)
    if u[U_FRICTION_ON] != 0.0:
        fn = normal_force_of(t, u)
        coulomb, static = u[U_MU_D] * fn, u[U_MU_S] * fn
        inv_vs = 1.0 / u[U_STRIBECK_VELOCITY]
        for k in range(n):
            rate = rates[k]
            if rate != 0.0:
                x = rate * inv_vs
                level = coulomb + (static - coulomb) * math.exp(-x * x)
                out[k] += (math.copysign(level, rate) + u[U_MU_V] * rate) * u[U_FRICTION_ARM]


@kernel
def uncertainty_signals(t, u, mass, fn, disturbance):  # pragma: no cover - compiled
    """The log's signals mo(t), Fn(t) and Fe(t).

    Into ``mass[0]``, ``fn[0]`` and ``disturbance`` (n,): the values
    `Uncertainty.platform_mass_at`, ``normal_force_at`` and ``disturbance_at`` give.
    """
    mass[0] = u[U_PLATFORM_MASS] * (1.0 + u[U_DM] * math.sin(t + u[U_PHASE_M]))
    fn[0] = normal_force_of(t, u) if u[U_FRICTION_ON] != 0.0 else 0.0
    disturbance_into(t, u, disturbance)


@kernel
def apply_uncertainty(
    t, qvel, dadr, u, payload, mass0, inertia0, body_mass, body_inertia, qfrc_applied
):  # pragma: no cover - compiled
    """One physics step's uncertainty on a MuJoCo model/data: mo(t) and -(Fe + Mf) on the joints.

    The payload body's mass becomes ``mass0 + mo_bar (1 + Dm sin(t + phase_m) - 1)`` with its
    inertia scaled alike (only when Dm != 0); ``qfrc_applied`` at the actuated dofs ``dadr``
    (n,) gets the load.
    """
    if u[U_DM] != 0.0:
        mass = mass0 + u[U_PLATFORM_MASS] * ((1.0 + u[U_DM] * math.sin(t + u[U_PHASE_M])) - 1.0)
        body_mass[payload] = mass
        for j in range(3):
            body_inertia[payload, j] = inertia0[j] * (mass / mass0)
    n = dadr.shape[0]
    rates = np.empty(n)
    for k in range(n):
        rates[k] = qvel[dadr[k]]
    load = np.empty(n)
    joint_load(t, rates, u, load)
    for k in range(n):
        qfrc_applied[dadr[k]] = -load[k]
