"""The compiled loop: a block of control ticks over the plant in one compiled call.

`block_runner` composes the plant's kernels (`delta_arc.dynamics.plants.CompiledPlant`:
observe, set control, step, check, record, configuration), captured by a closure, with the
sensing and actuation stages' kernels into one kernel. The controller's ``step``
(`delta_arc.control.CompiledController`) and the nominal model's ``terms``
(`delta_arc.dynamics.nominal.CompiledNominal`) come in as arguments, each a
`delta_arc._native.NativeKernel` called through its address: one compiled loop per plant serves
every controller and model, built-in or the user's, and a new controller compiles only its own
kernel. The runner never asks which class a component is, nor which engine the plant is. One
call runs up to a block of ticks, each:

1. checks the state the last period left (the plant's divergence check), for every tick but
   the run's first;
2. observes the actuated joints through the sensing stage (`delta_arc.sim.sensing.sense`),
   evaluates the nominal model at the measured state, calls the controller with it;
3. saturates the torque (``actuation.torque_limit``), writes the tick's row (with the plant's
   log fields and the uncertainty's signals at the tick), refuses a torque past
   ``run.max_torque`` (the divergence test of an exploding controller);
4. passes the command through the actuation stage (`delta_arc.sim.actuation.actuate`), hands
   the applied torque to the plant and steps it ``n_substeps`` physics steps.

Everything is sized by n, the number of actuated joints, and addressed through the named
offsets below (`row_layout`, `row_offsets`, `ref_width`). The stages' noise is drawn by the runner
for the block and handed in as arrays, so the Python loop, calling the same kernels, gives the
same log bit for bit.

It stops early with a status code (`delta_arc.status`: the plant's range, ``STATUS_TORQUE``
of the loop's, or the nominal model's) the runner turns into the divergence's reason. The
closure is compiled by `delta_arc._jit.compose`: once per plant's kernels, then loaded from the
disk cache in every later process; an edit of a user's controller file recompiles only the
controller's kernel (numba's own cache), not the loop.
"""

from __future__ import annotations

import functools

import numpy as np
from numba import typeof, types

from delta_arc import status
from delta_arc._borrow import borrowed
from delta_arc._jit import compose, kernel
from delta_arc._native import call
from delta_arc.control.base import OBS_Q, OBS_Q_D, OBS_Q_DOT, obs_offset, obs_size
from delta_arc.dynamics.plants import base as plant_base
from delta_arc.sim.actuation import actuate
from delta_arc.sim.sensing import sense

STATUS_OK = status.OK
STATUS_TORQUE = status.LOOP.start  # the torque passed max_torque (or is nan); out[0] = the peak

# --- the row of a tick ---------------------------------------------------------------------------

#: The fields of a row, in order, with their widths: ``"n"`` the actuated joints, ``"s"`` the
#: controller's signals, ``"p"`` the plant's log fields (`plant_base.LOG_FIELDS`); the
#: configuration (nq) follows when it is recorded.
ROW_FIELDS = (
    ("delta", "n"), ("delta_dot", "n"), ("tau", "n"), ("delta_meas", "n"),
    ("delta_dot_meas", "n"), ("tau_applied", "n"), ("signals", "s"), ("plant", "p"),
)  # fmt: skip


def row_layout(n: int, n_signals: int) -> dict[str, tuple[int, int]]:
    """``name -> (start, stop)`` of `ROW_FIELDS` (and ``"qpos"`` from the end of them)."""
    widths = {"n": n, "s": n_signals, "p": plant_base.log_width(n)}
    out, start = {}, 0
    for name, w in ROW_FIELDS:
        out[name] = (start, start + widths[w])
        start += widths[w]
    out["qpos"] = (start, -1)
    return out


def row_width(n: int, n_signals: int, nq: int) -> int:
    """Width of a row with the configuration (nq) recorded."""
    return row_layout(n, n_signals)["qpos"][0] + nq


@kernel
def row_offsets(n, n_signals):  # pragma: no cover - compiled
    """Where each field of a row starts, in the `row_layout` order.

    ``(q, q_dot, tau, q_meas, q_dot_meas, tau_applied, signals, plant, qpos)``. The block
    writes a row element by element at these offsets: a view of the row per field costs
    reference counting at every tick.
    """
    plant = 6 * n + n_signals
    return (0, n, 2 * n, 3 * n, 4 * n, 5 * n, 6 * n, plant, plant + plant_base.log_width(n))


def ref_width(n: int) -> int:
    """Width of a reference row: t, then q_d, q_d_dot, q_d_ddot (n each)."""
    return 1 + 3 * n


#: Layout of the loop's own parameters.
LOOP_FIELDS = ("torque_limit", "max_torque")
L_TORQUE_LIMIT, L_MAX_TORQUE = 0, 1


#: The types of the arrays the block makes itself (np.empty): C-contiguous float64.
VECTOR, MATRIX = types.float64[::1], types.float64[:, ::1]


def step_types(params: np.ndarray, state: np.ndarray, signals: np.ndarray) -> tuple:
    """The types the block calls a controller's ``step`` with (its arrays as the block gets them).

    ``step(obs, mass, coriolis, gravity, params, state, dt, tau, signals)``.
    """
    vec, mat = VECTOR, MATRIX
    return (vec, mat, mat, vec, typeof(params), typeof(state), types.float64, vec,
            typeof(signals))  # fmt: skip


def terms_types(fparams: np.ndarray, iparams: np.ndarray) -> tuple:
    """The types the block calls a nominal model's ``terms`` with.

    ``terms(delta, delta_dot, fparams, iparams, mass, coriolis, gravity)``.
    """
    return (VECTOR, VECTOR, typeof(fparams), typeof(iparams), MATRIX, MATRIX, VECTOR)


@kernel
def zero_terms(delta, rate, fparams, iparams, mass, cor, grav):  # pragma: no cover - compiled
    """The nominal terms of a controller without a model: all zero."""
    n = grav.shape[0]
    for i in range(n):
        grav[i] = 0.0
        for j in range(n):
            mass[i, j] = 0.0
            cor[i, j] = 0.0
    return 0


@functools.cache
def block_runner(plant_kernels):
    """The compiled block kernel for this plant's kernels (memoised).

    Args:
        plant_kernels: `CompiledPlant.kernels`.

    Returns:
        ``run(k0, n_ticks, pa, pi, pf, limits, ref, terms, nom_f, nom_i, controller_step,
        c_params, c_state, c_signals, n_signals, s_params, s_state, s_noise, a_params, a_state,
        a_noise, dt, substeps, lp, record_qpos, rows, out) -> status``: runs ticks k0 .. k0 +
        n_ticks - 1 (``ref``, ``rows`` and the stages' noise hold this block's rows; ``pa``,
        ``pi``, ``pf`` the plant's arrays and parameters, ``limits`` its divergence limits,
        ``terms`` and ``controller_step`` the model's and the controller's `NativeKernel`
        (`step_types`, `terms_types`), ``lp`` the `LOOP_FIELDS`), leaving in ``out`` [value of
        the status, rows written].
    """
    observe, set_control, step, check, record, configuration = plant_kernels

    def run_block(
        k0, n_ticks, pa, pi, pf, limits, ref, terms, nom_f, nom_i, controller_step, c_params,
        c_state, c_signals, n_signals, s_params, s_state, s_noise, a_params, a_state, a_noise,
        dt, substeps, lp, record_qpos, rows, out,
    ):  # fmt: skip  # pragma: no cover - compiled
        # The arrays borrowed (the caller holds them): no reference counting in the loop.
        (pa, pi, pf, limits, ref, rows, out, nom_f, nom_i, c_params, c_state, c_signals,
         s_params, s_state, s_noise, a_params, a_state, a_noise, lp) = borrowed((
            pa, pi, pf, limits, ref, rows, out, nom_f, nom_i, c_params, c_state, c_signals,
            s_params, s_state, s_noise, a_params, a_state, a_noise, lp,
        ))  # fmt: skip
        n = s_noise.shape[1]
        obs = np.empty(obs_size(n))
        q, rate = np.empty(n), np.empty(n)
        q_m, rate_m, applied = np.empty(n), np.empty(n), np.empty(n)
        mass, cor, grav = np.empty((n, n)), np.empty((n, n)), np.empty(n)
        tau = np.empty(n)
        measured, measured_rate = obs_offset(OBS_Q, n), obs_offset(OBS_Q_DOT, n)
        reference = obs_offset(OBS_Q_D, n)  # q_d, q_d_dot, q_d_ddot: the ref row after t
        limit, max_torque = lp[L_TORQUE_LIMIT], lp[L_MAX_TORQUE]
        (at_q, at_rate, at_tau, at_qm, at_ratem, at_applied, at_signals, at_plant,
         at_qpos) = row_offsets(n, n_signals)  # fmt: skip
        out[1] = 0.0
        for i in range(n_ticks):
            if k0 + i > 0:
                code = check(pa, pi, pf, limits, out)
                if code != STATUS_OK:
                    return code
            t = ref[i, 0]
            obs[0] = t
            observe(pa, pi, pf, q, rate)
            sense(q, rate, s_noise[i], s_params, s_state, q_m, rate_m)
            for j in range(n):
                obs[measured + j], obs[measured_rate + j] = q_m[j], rate_m[j]
            for j in range(3 * n):
                obs[reference + j] = ref[i, 1 + j]
            code = call(terms, q_m, rate_m, nom_f, nom_i, mass, cor, grav)
            if code != STATUS_OK:
                return code
            for j in range(c_signals.shape[0]):
                c_signals[j] = np.nan
            call(controller_step, obs, mass, cor, grav, c_params, c_state, dt, tau, c_signals)
            peak = 0.0
            for j in range(n):
                if tau[j] > limit:  # comparisons keep a nan torque nan: reported below
                    tau[j] = limit
                elif tau[j] < -limit:
                    tau[j] = -limit
                rows[i, at_q + j], rows[i, at_rate + j], rows[i, at_tau + j] = q[j], rate[j], tau[j]
                rows[i, at_qm + j], rows[i, at_ratem + j] = q_m[j], rate_m[j]
                if abs(tau[j]) > peak or tau[j] != tau[j]:  # a nan becomes and stays the peak
                    peak = abs(tau[j])
            for j in range(n_signals):
                rows[i, at_signals + j] = c_signals[j]
            record(pa, pi, pf, t, rows[i, at_plant:at_qpos])
            actuate(tau, a_noise[i], a_params, a_state, applied)
            for j in range(n):
                rows[i, at_applied + j] = applied[j]
            if record_qpos:
                configuration(pa, pi, pf, rows[i, at_qpos:])
            out[1] = i + 1.0
            if not peak <= max_torque:
                out[0] = peak
                return STATUS_TORQUE
            set_control(pa, pi, pf, applied)
            step(pa, pi, pf, substeps)
        return STATUS_OK

    return compose(run_block, nogil=True)  # the runner samples the next reference meanwhile


__all__ = [
    "LOOP_FIELDS",
    "ROW_FIELDS",
    "STATUS_TORQUE",
    "block_runner",
    "ref_width",
    "row_layout",
    "row_offsets",
    "row_width",
    "zero_terms",
]
