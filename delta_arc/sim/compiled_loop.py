"""The compiled loop: a block of control ticks over MuJoCo in one compiled call.

`block_runner` composes the components' compiled forms into one kernel: the controller's
``step`` (`delta_arc.control.CompiledController`) and the nominal model's ``terms``
(`delta_arc.dynamics.nominal.CompiledNominal`), captured by a closure, with the MuJoCo plant's
arrays, the uncertainty kernel and MuJoCo's own ``mj_step`` (`delta_arc.dynamics.mujoco_c`).
Built-in and user components go through the same door: the runner never asks which class a
component is. One call runs up to a block of ticks, each:

1. checks the state the last period left (non-finite, joint speed, loop-closure error), for
   every tick but the run's first;
2. observes the active joints through the sensing stage (`delta_arc.sim.sensing.sense`),
   evaluates the nominal model at the measured state, calls the controller with it;
3. saturates the torque (``actuation.torque_limit``), writes the tick's row, refuses a torque
   past ``run.max_torque`` (the divergence test of an exploding controller);
4. passes the command through the actuation stage (`delta_arc.sim.actuation.actuate`) and holds
   the applied torque over ``n_substeps`` physics steps, applying the uncertainty before each.

The stages' noise is drawn by the runner for the block and handed in as arrays, so the Python
loop, calling the same stage kernels, gives the same log bit for bit.

It stops early with a status code (``STATUS_*``) the runner turns into the divergence's reason.
The closure is cached on disk like every kernel; its source stamp includes the captured
kernels' files (`delta_arc._jit`), so an edit of a user's controller recompiles it.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from delta_arc._jit import kernel
from delta_arc.dynamics.mujoco_c import mj_step
from delta_arc.dynamics.plant import closure_error
from delta_arc.dynamics.uncertainty import apply_uncertainty
from delta_arc.sim.actuation import actuate
from delta_arc.sim.sensing import sense

#: Layout of the plant's integer array (`delta_arc.dynamics.plant.DeltaPlant.compiled_arrays`).
PLANT_INT_FIELDS = (
    "qadr0", "qadr1", "qadr2", "dadr0", "dadr1", "dadr2",
    "slide_qadr0", "slide_qadr1", "slide_qadr2", "ctrl0", "ctrl1", "ctrl2",
    "platform_body", "record_qpos",
)  # fmt: skip
#: Layout of the plant's float array.
PLANT_FLOAT_FIELDS = (
    "mass0", "inertia0_x", "inertia0_y", "inertia0_z", "slide_origin_x", "slide_origin_y",
    "slide_origin_z", "max_torque", "max_joint_speed", "max_loop_closure_error",
    "torque_limit", "physics_dt",
)  # fmt: skip
#: Columns of a row, before the qpos columns.
ROW_FIELDS = {
    "delta": (0, 3), "delta_dot": (3, 6), "tau": (6, 9), "rho_hat": (9, 10),
    "gamma_bound": (10, 11), "platform_pos": (11, 14), "loop_closure_error": (14, 15),
    "delta_meas": (15, 18), "delta_dot_meas": (18, 21), "tau_applied": (21, 24),
}  # fmt: skip
ROW_QPOS = 24
#: Reference columns: t, delta_d, delta_d_dot, delta_d_ddot.
REF_WIDTH = 10

STATUS_OK = 0
STATUS_TORQUE = 40  # the torque passed max_torque (or is nan); out[0] = the peak
STATUS_NONFINITE = 41  # this and the next two: `check_state`'s
STATUS_SPEED = 42  # out[0] = the speed
STATUS_CLOSURE = 43  # out[0] = the loop-closure error
CHECK_STATUSES = (STATUS_NONFINITE, STATUS_SPEED, STATUS_CLOSURE)
#: Any other non-zero status is the nominal model's (`NominalModel.status_error`).


@kernel
def check_state(qpos, qvel, efc_pos, loop_rows, pi, pf, out):  # pragma: no cover - compiled
    """The divergence test after a control period: a ``STATUS_*`` code, the value in out[0]."""
    total = 0.0
    for j in range(qpos.shape[0]):
        total += qpos[j]
    for j in range(qvel.shape[0]):
        total += qvel[j]
    if not math.isfinite(total):
        return STATUS_NONFINITE
    speed = 0.0
    for j in range(3):
        speed = max(speed, abs(qvel[pi[3 + j]]))
    if speed > pf[8]:
        out[0] = speed
        return STATUS_SPEED
    closure = closure_error(efc_pos, loop_rows)
    if closure > pf[9]:
        out[0] = closure
        return STATUS_CLOSURE
    return STATUS_OK


@kernel
def zero_terms(delta, rate, fparams, iparams, mass, cor, grav):  # pragma: no cover - compiled
    """The nominal terms of a controller without a model: all zero."""
    for i in range(3):
        grav[i] = 0.0
        for j in range(3):
            mass[i, j] = 0.0
            cor[i, j] = 0.0
    return 0


def _block_decorator(*captured):
    """``kernel`` (cached on disk) when every captured kernel is the package's, else ``njit``.

    A user's kernel may live in a module another process cannot import under the same name
    (a file loaded by path, a script's ``sys.path``); a cached closure over it would poison the
    shared cache index for those processes. So a loop over a user's kernel compiles per process
    (about a second), and the built-ins' loops load from the cache.
    """
    import numba

    from delta_arc._jit import PACKAGE_DIR

    def in_package(fn) -> bool:
        return Path(fn.py_func.__code__.co_filename).resolve().is_relative_to(PACKAGE_DIR)

    return kernel if all(in_package(fn) for fn in captured) else numba.njit


@functools.cache
def block_runner(controller_step, nominal_terms):
    """The compiled block kernel for this controller step and nominal model (memoised).

    Args:
        controller_step: A `CompiledController.step`.
        nominal_terms: A `CompiledNominal.terms`.

    Returns:
        ``run(k0, n, model_address, data_address, qpos, qvel, efc_pos, ctrl, qfrc_applied,
        body_mass, body_inertia, plant_i, plant_f, loop_rows, u_plant, ref, nom_f, nom_i,
        c_params, c_state, s_params, s_state, s_noise, a_params, a_state, a_noise, dt,
        substeps, rows, out) -> status``: runs ticks k0 .. k0 + n - 1 (``ref``, ``rows`` and
        the stages' ``s_noise`` / ``a_noise`` hold this block's n rows), leaving in ``out``
        [value of the status, rows written, physics time].
    """

    @_block_decorator(controller_step, nominal_terms)
    def run_block(
        k0, n, model_address, data_address, qpos, qvel, efc_pos, ctrl, qfrc_applied,
        body_mass, body_inertia, pi, pf, loop_rows, u_plant, ref, nom_f, nom_i,
        c_params, c_state, s_params, s_state, s_noise, a_params, a_state, a_noise, dt,
        substeps, rows, out,
    ):  # fmt: skip  # pragma: no cover - compiled
        obs = np.empty(16)
        delta, rate = np.empty(3), np.empty(3)
        delta_m, rate_m, applied = np.empty(3), np.empty(3), np.empty(3)
        mass, cor, grav = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
        tau, signals = np.empty(3), np.empty(2)
        inertia0 = pf[1:4]
        dadr = pi[3:6]
        platform = pi[12]
        limit, max_torque, physics_dt = pf[10], pf[7], pf[11]
        t_phys = out[2]
        out[1] = 0.0
        for i in range(n):
            if k0 + i > 0:
                status = check_state(qpos, qvel, efc_pos, loop_rows, pi, pf, out)
                if status != STATUS_OK:
                    return status
            r = ref[i]
            obs[0] = r[0]
            for j in range(3):
                delta[j] = qpos[pi[j]]
                rate[j] = qvel[pi[3 + j]]
            sense(delta, rate, s_noise[i], s_params, s_state, delta_m, rate_m)
            for j in range(3):
                obs[1 + j], obs[4 + j] = delta_m[j], rate_m[j]
            for j in range(9):
                obs[7 + j] = r[1 + j]
            status = nominal_terms(delta_m, rate_m, nom_f, nom_i, mass, cor, grav)
            if status != STATUS_OK:
                return status
            signals[0], signals[1] = math.nan, math.nan
            controller_step(obs, mass, cor, grav, c_params, c_state, dt, tau, signals)
            row = rows[i]
            peak = 0.0
            for j in range(3):
                if tau[j] > limit:  # comparisons keep a nan torque nan: reported below
                    tau[j] = limit
                elif tau[j] < -limit:
                    tau[j] = -limit
                row[j], row[3 + j], row[6 + j] = delta[j], rate[j], tau[j]
                row[11 + j] = qpos[pi[6 + j]] + pf[4 + j]
                row[15 + j], row[18 + j] = delta_m[j], rate_m[j]
                if abs(tau[j]) > peak or tau[j] != tau[j]:  # a nan becomes and stays the peak
                    peak = abs(tau[j])
            row[9], row[10] = signals[0], signals[1]
            row[14] = closure_error(efc_pos, loop_rows)
            actuate(tau, a_noise[i], a_params, a_state, applied)
            for j in range(3):
                row[21 + j] = applied[j]
            if pi[13]:
                for j in range(qpos.shape[0]):
                    row[ROW_QPOS + j] = qpos[j]
            out[1] = i + 1.0
            if not peak <= max_torque:
                out[0] = peak
                return STATUS_TORQUE
            for j in range(3):
                ctrl[pi[9 + j]] = applied[j]
            for _ in range(substeps):
                apply_uncertainty(
                    t_phys, qvel, dadr, u_plant, platform, pf[0], inertia0, body_mass,
                    body_inertia, qfrc_applied,
                )  # fmt: skip
                mj_step(model_address, data_address)
                t_phys += physics_dt  # as mj_step advances d.time, bit for bit
            out[2] = t_phys
        return STATUS_OK

    return run_block
