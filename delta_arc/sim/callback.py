"""The controller as MuJoCo's control callback, at a fixed rate inside anyone's ``mj_step`` loop.

`ControlCallback` installs a controller with ``mujoco.set_mjcb_control``: every physics step
MuJoCo calls it after the position and velocity stages, and at every ``n_substeps``-th step
(the control period, a whole number of physics steps or it is refused) it runs the run's
control tick: the sensing stage, the nominal model and the controller, the saturation, the
actuation stage, and sets ``ctrl``; in between it holds that torque (zero-order hold). Every
step it applies the plant's uncertainty as the runner does: the joint load into
``qfrc_applied`` and the platform mass for the next step (MuJoCo has read this step's mass
before the callback fires). So a plain ``for _ in range(n): mujoco.mj_step(m, d)`` loop runs
``delta-arc simulate``'s trajectory, bit for bit (tests/sim/test_callback.py).

MuJoCo also calls the callback from every ``mj_forward``; the tick counts physics steps by
``d.time``, so a repeated call at one time holds the torque instead of ticking again. Time
going backwards (a reset, the viewer's reset button) restarts the controller and the stages.

A controller with a compiled form (a `KernelController` and a compiled nominal model) goes in
as a numba ``cfunc``: no Python runs inside ``mj_step``. The ``cfunc`` calls the controller's
``step`` and the model's ``terms`` through their addresses (`delta_arc._native`), read from the
slot with the arrays, so one compiled callback serves every controller and model. Any other
controller (or a compiled one whose kernels return other types than the callback's) runs
through a Python callback. MuJoCo's callback is one per process: installing a second one is
refused.
"""

from __future__ import annotations

import ctypes
import functools
import math
from typing import Any, cast

import llvmlite.binding as llvm
import mujoco
import numpy as np
from llvmlite import ir
from numba import carray, types
from numba.core import cgutils
from numba.core.imputils import impl_ret_borrowed
from numba.extending import intrinsic

import delta_arc.dynamics.plants.mujoco_c  # noqa: F401  (loads MuJoCo's library: mj_getState)
from delta_arc import _validate as v
from delta_arc import status
from delta_arc._jit import compose, kernel
from delta_arc._native import NativeKernel, NativeKernelType, call
from delta_arc.control import Controller, Observation
from delta_arc.dynamics.plants import base as plants
from delta_arc.dynamics.plants import mujoco as mp
from delta_arc.dynamics.plants.mujoco import MujocoPlant
from delta_arc.dynamics.uncertainty import apply_uncertainty
from delta_arc.errors import ConfigError, SimulationDiverged
from delta_arc.sim import compiled_loop as cl
from delta_arc.sim.actuation import Actuation, actuate
from delta_arc.sim.scenario import ActuationSettings, Scenario, SensingSettings
from delta_arc.sim.sensing import Sensing, sense
from delta_arc.trajectory import FixedPoint, Trajectory

#: Layout of the callback's state array; the held torque (n entries) follows at `HELD`.
STATE_FIELDS = ("last_step", "ticks", "status", "status_time", "status_value", "error_norm",
                "t_control")  # fmt: skip
LAST_STEP, TICKS, STATUS, STATUS_TIME, STATUS_VALUE, ERROR, T_CONTROL = range(7)
#: The held torque (n entries) starts here, then the controller's signals.
HELD = len(STATE_FIELDS)
#: The float settings, in this order: physics_dt, substeps, control_dt, torque_limit, max_torque,
#: max_joint_speed, max_loop_closure_error, mass0, inertia0 (3).
#: The integer settings: n, the platform body, the number of loops, then n qpos addresses, n dof
#: addresses, n actuators, the loops' rod-end sites and their anchor sites.
INT_HEAD = 3
STATUS_CONTROLLER = status.LOOP.start + 50  # a Python controller raised or returned a wrong torque


@kernel
def first_status(st, status, t, value):  # pragma: no cover - compiled
    """Records a divergence status, its time and value, unless one is recorded already."""
    if st[STATUS] == 0.0:
        st[STATUS], st[STATUS_TIME], st[STATUS_VALUE] = float(status), t, value


_VEC, _MAT = cl.VECTOR, cl.MATRIX  # as np.empty and carray make them
#: The types the tick calls a controller's ``step`` and a model's ``terms`` with (`read_only`:
#: the settings, as the compiled block passes them), and what each returns.
STEP_TYPE = NativeKernelType(
    types.none,
    (_VEC, _MAT, _MAT, _VEC, _VEC.copy(readonly=True), _VEC, types.float64, _VEC, _VEC),
)
TERMS_TYPE = NativeKernelType(
    types.int64,
    (_VEC, _VEC, _VEC.copy(readonly=True), types.int64[::1].copy(readonly=True), _MAT, _MAT,
     _VEC),
)  # fmt: skip


@functools.cache
def tick_kernel() -> Any:
    """The compiled callback body (memoised): one for every controller and model.

    Returns:
        ``on_step(time, qpos, qvel, ctrl, qfrc_applied, body_mass, body_inertia, site_xpos,
        ci, cf, u_plant, ref, nom_f, nom_i, c_params, c_state, c_state0, s_params, s_state,
        s_noise, a_params, a_state, a_noise, st, scratch, controller_step, nominal_terms)``: one
        call of MuJoCo's callback; the last two are the controller's and the model's kernels
        (`STEP_TYPE`, `TERMS_TYPE`).
    """

    def on_step(
        time, qpos, qvel, ctrl, qfrc_applied, body_mass, body_inertia, site_xpos, ci, cf,
        u_plant, ref, nom_f, nom_i, c_params, c_state, c_state0, s_params, s_state, s_noise,
        a_params, a_state, a_noise, st, scratch, controller_step, nominal_terms,
    ):  # fmt: skip  # pragma: no cover - compiled
        n, platform, loops = ci[0], ci[1], ci[2]
        qadr, dadr, act = (
            ci[INT_HEAD : INT_HEAD + n],
            ci[INT_HEAD + n : INT_HEAD + 2 * n],
            ci[INT_HEAD + 2 * n : INT_HEAD + 3 * n],
        )
        ends = ci[INT_HEAD + 3 * n : INT_HEAD + 3 * n + loops]
        anchors = ci[INT_HEAD + 3 * n + loops : INT_HEAD + 3 * n + 2 * loops]
        physics_dt, substeps, dt = cf[0], int(cf[1]), cf[2]
        step = int(math.floor(time / physics_dt + 0.5))
        if step < st[LAST_STEP]:  # time went back: restart the controller and the stages
            for j in range(c_state.shape[0]):  # a loop: numba types a[:] = b with the
                c_state[j] = c_state0[j]  # formatting of its shape error, 3 s of the compile
            s_state[:] = 0.0
            a_state[:] = 0.0
            st[:HELD] = 0.0
            st[LAST_STEP] = -1.0
            st[HELD : HELD + n] = 0.0
        if step % substeps == 0 and step != st[LAST_STEP]:
            tick = step // substeps
            if tick > 0:
                total = 0.0
                for j in range(qpos.shape[0]):
                    total += qpos[j]
                for j in range(qvel.shape[0]):
                    total += qvel[j]
                speed, gap = 0.0, 0.0
                for j in range(n):
                    speed = max(speed, abs(qvel[dadr[j]]))
                for k in range(loops):
                    g = 0.0
                    for a in range(3):
                        x = site_xpos[ends[k], a] - site_xpos[anchors[k], a]
                        g += x * x
                    gap = max(gap, g)
                if not math.isfinite(total):
                    first_status(st, plants.STATUS_NONFINITE, tick * dt, math.nan)
                elif speed > cf[5]:
                    first_status(st, plants.STATUS_SPEED, tick * dt, speed)
                elif math.sqrt(gap) > cf[6]:
                    first_status(st, plants.STATUS_CLOSURE, tick * dt, math.sqrt(gap))
            rows = ref.shape[0]
            i = min(tick, rows - 1)
            i_noise = min(tick, rows)  # the noise tables end with a row of zeros
            delta, rate = np.empty(n), np.empty(n)
            delta_m, rate_m, applied = np.empty(n), np.empty(n), np.empty(n)
            for j in range(n):
                delta[j], rate[j] = qpos[qadr[j]], qvel[dadr[j]]
            sense(delta, rate, s_noise[i_noise], s_params, s_state, delta_m, rate_m)
            obs = np.empty(1 + 5 * n)
            obs[0] = ref[i, 0] if tick < rows else tick * dt
            for j in range(n):
                obs[1 + j], obs[1 + n + j] = delta_m[j], rate_m[j]
                obs[1 + 2 * n + j] = ref[i, 1 + j]
                past = tick >= rows  # after the table: hold its last point, at rest
                obs[1 + 3 * n + j] = 0.0 if past else ref[i, 1 + n + j]
                obs[1 + 4 * n + j] = 0.0 if past else ref[i, 1 + 2 * n + j]
            mass, cor, grav = np.empty((n, n)), np.empty((n, n)), np.empty(n)
            tau, signals = np.empty(n), st[HELD + n :]
            status = call(nominal_terms, delta_m, rate_m, nom_f, nom_i, mass, cor, grav)
            st[LAST_STEP] = step
            st[T_CONTROL] = obs[0]
            if status != 0:
                first_status(st, status, tick * dt, math.nan)
            else:
                for j in range(signals.shape[0]):
                    signals[j] = math.nan
                call(controller_step, obs, mass, cor, grav, c_params, c_state, dt, tau, signals)
                peak, err = 0.0, 0.0
                for j in range(n):
                    if tau[j] > cf[3]:
                        tau[j] = cf[3]
                    elif tau[j] < -cf[3]:
                        tau[j] = -cf[3]
                    if abs(tau[j]) > peak or tau[j] != tau[j]:
                        peak = abs(tau[j])
                    e = delta[j] - obs[1 + 2 * n + j]
                    err += e * e
                actuate(tau, a_noise[i_noise], a_params, a_state, applied)
                if not peak <= cf[4]:
                    first_status(st, cl.STATUS_TORQUE, tick * dt, peak)
                for j in range(n):
                    st[HELD + j] = applied[j]
                st[TICKS] += 1.0
                st[ERROR] = math.sqrt(err)
        for j in range(n):
            ctrl[act[j]] = st[HELD + j]  # the hold
        inertia0 = cf[8:11]
        apply_uncertainty(time, qvel, dadr, u_plant, platform, cf[7], inertia0, body_mass,
                          body_inertia, qfrc_applied)  # fmt: skip
        # the platform mass MuJoCo reads at the next step (bit for bit the runner's d.time)
        apply_uncertainty(time + physics_dt, qvel, dadr, u_plant, platform, cf[7], inertia0,
                          body_mass, body_inertia, scratch)  # fmt: skip

    return compose(on_step)  # cached across processes, as the compiled loop is


# --- the compiled callback: a numba cfunc reading its arrays from one slot ---------------------

#: The installed callback's arrays: [installed, model address, data address, the controller's
#: step's and the model's terms' machine code addresses], then address, dim0, dim1 per array of
#: `_ARRAYS`. One per process, as MuJoCo's callback is.
_ARRAYS = (
    "qpos", "qvel", "ctrl", "qfrc_applied", "body_mass", "body_inertia", "site_xpos", "ci", "cf",
    "u_plant", "ref", "nom_f", "nom_i", "c_params", "c_state", "c_state0", "s_params", "s_state",
    "s_noise", "a_params", "a_state", "a_noise", "st", "scratch", "time",
)  # fmt: skip
_HEAD = 5
_SLOT = np.zeros(_HEAD + 3 * len(_ARRAYS), dtype=np.int64)
#: The slot reaches the machine code as a symbol the JIT linker resolves in each process (not as
#: a constant address), so the compiled callback is cached on disk like the compiled loop.
_SLOT_SYMBOL = "delta_arc_control_callback_slot"
llvm.add_symbol(_SLOT_SYMBOL, _SLOT.ctypes.data)


def _pointer_to(dtype):
    @intrinsic
    def to_pointer(typingctx, address):  # pragma: no cover - compiled
        ptr = types.CPointer(dtype)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(ptr))

        return ptr(types.int64), codegen

    return to_pointer


f64_ptr, i64_ptr = _pointer_to(types.float64), _pointer_to(types.int64)


@intrinsic
def slot_pointer(typingctx):  # pragma: no cover - compiled
    """The address of `_SLOT`, through the symbol `_SLOT_SYMBOL`."""

    def codegen(context, builder, signature, args):
        module = builder.module
        slot = module.globals.get(_SLOT_SYMBOL)
        if slot is None:
            slot = ir.GlobalVariable(module, ir.IntType(64), name=_SLOT_SYMBOL)
            slot.linkage = "external"
        return slot  # an i64*: the slot's first entry

    return types.CPointer(types.int64)(), codegen


@intrinsic
def address(typingctx, pointer):  # pragma: no cover - compiled
    def codegen(context, builder, signature, args):
        return builder.ptrtoint(args[0], ir.IntType(64))

    return types.int64(types.voidptr), codegen


@intrinsic
def get_time(typingctx, model, data, out):  # pragma: no cover - compiled
    """``mj_getState(m, d, out, mjSTATE_TIME)``: d.time into out[0]."""

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr, ptr, ir.IntType(32)])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "mj_getState")
        out_ptr = builder.bitcast(args[2], ptr)
        flag = ir.Constant(ir.IntType(32), int(mujoco.mjtState.mjSTATE_TIME))
        builder.call(fn, [args[0], args[1], out_ptr, flag])
        return context.get_dummy_value()

    return types.void(types.voidptr, types.voidptr, types.CPointer(types.float64)), codegen


def _kernel_at(kernel_type: NativeKernelType) -> Any:
    @intrinsic
    def kernel_at(typingctx, address):  # pragma: no cover - compiled
        """A `NativeKernel` of ``kernel_type`` from its address (the slot holds it)."""

        def codegen(context, builder, signature, args):
            return args[0]  # a NativeKernel is its address

        return kernel_type(types.int64), codegen

    return kernel_at


step_at, terms_at = _kernel_at(STEP_TYPE), _kernel_at(TERMS_TYPE)


@kernel(inline="always")
def vec(slot, j):  # pragma: no cover - compiled
    return carray(f64_ptr(slot[j]), (slot[j + 1],))


@kernel(inline="always")
def mat(slot, j):  # pragma: no cover - compiled
    return carray(f64_ptr(slot[j]), (slot[j + 1], slot[j + 2]))


@kernel(inline="always")
def ivec(slot, j):  # pragma: no cover - compiled
    return carray(i64_ptr(slot[j]), (slot[j + 1],))


@intrinsic
def read_only(typingctx, array):  # pragma: no cover - compiled
    """The same array typed read-only, as the compiled block passes the settings it never writes.

    The tick kernel's callees (the controller's step, the nominal model's terms, the sensing,
    actuation and uncertainty kernels) then take the argument types the block gives them, so
    the callback loads their machine code from the block's cache entries instead of compiling
    a second one of each (the Delta's Pinocchio twin alone takes some 17 s).
    """
    if not isinstance(array, types.Array):
        return None
    typed = array.copy(readonly=True)

    def codegen(context, builder, signature, args):
        return impl_ret_borrowed(context, builder, signature.return_type, args[0])

    return typed(array), codegen


@functools.cache
def _cfunc(on_step: Any) -> tuple[Any, Any]:
    """The ``cfunc`` for a tick kernel and its ctypes pointer for ``set_mjcb_control``.

    Composed like the compiled loop (`delta_arc._jit.compose`): compiled once, then loaded from
    the disk cache in every later process.
    """
    size = _SLOT.size
    idx = [_HEAD + 3 * i for i in range(len(_ARRAYS))]
    (qpos, qvel, ctrl, qfrc, bmass, binertia, sxpos, ci, cf, u, ref, nomf, nomi, cp, cs, cs0,
     sp, ss, sn, ap, ast, an, st, scratch, tbuf) = idx  # fmt: skip

    def callback(m, d):  # pragma: no cover - compiled
        slot = carray(slot_pointer(), (size,))
        if slot[0] == 0 or address(d) != slot[2] or address(m) != slot[1]:
            return
        get_time(m, d, f64_ptr(slot[tbuf]))
        time = vec(slot, tbuf)[0]
        on_step(
            time, vec(slot, qpos), vec(slot, qvel), vec(slot, ctrl), vec(slot, qfrc),
            vec(slot, bmass), mat(slot, binertia), mat(slot, sxpos), ivec(slot, ci),
            vec(slot, cf), read_only(vec(slot, u)), mat(slot, ref), read_only(vec(slot, nomf)),
            read_only(ivec(slot, nomi)), read_only(vec(slot, cp)), vec(slot, cs), vec(slot, cs0),
            read_only(vec(slot, sp)), vec(slot, ss), mat(slot, sn), read_only(vec(slot, ap)),
            vec(slot, ast), mat(slot, an), vec(slot, st),
            vec(slot, scratch), step_at(slot[3]), terms_at(slot[4]),
        )  # fmt: skip

    compiled = compose(callback, cfunc="void(voidptr, voidptr)")
    address_of: Any = compiled.address
    pointer = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(address_of)
    return compiled, pointer


# --- the callback object -------------------------------------------------------------------------

_ACTIVE: list[ControlCallback] = []  # the installed one (MuJoCo has one callback per process)


class ControlCallback:
    """A controller in MuJoCo's control callback, at a fixed rate (see the module docstring).

    Args:
        controller: The controller (compiled: a numba ``cfunc``; Python: a Python callback).
        plant: The MuJoCo plant (`MujocoPlant`); its model and data are the ones driven.
        rate_hz: The control rate [Hz]; it must divide the physics rate into whole steps.
        trajectory: The reference (default: hold the platform where it is now).
        duration: Seconds of reference sampled ahead (after them, its last point, at rest).
        sensing: The sensing stage's settings (default ideal).
        actuation: The actuation stage's settings (default ideal).
        seed: The stages' noise seed (``run.seed``).
        limits: The divergence limits (``max_torque``, ``max_joint_speed``,
            ``max_loop_closure_error`` of a `RunSettings`; default its defaults).
        kinematics: What maps the trajectory to joints (default the plant's Delta geometry;
            a `delta_arc.Robot` for another robot).

    Raises:
        ConfigError: For a plant that is not MuJoCo's, a rate that does not divide the physics
            rate, or a controller that is not one.
    """

    def __init__(
        self,
        controller: Controller,
        plant: MujocoPlant,
        rate_hz: float,
        *,
        trajectory: Trajectory | None = None,
        duration: float = 10.0,
        sensing: SensingSettings | None = None,
        actuation: ActuationSettings | None = None,
        seed: int = 0,
        limits: Any = None,
        kinematics: Any = None,
    ) -> None:
        from delta_arc.sim.scenario import RunSettings

        if not isinstance(plant, MujocoPlant):
            raise ConfigError(
                "plant", type(plant).__name__,
                "a MuJoCo plant (run.plant = 'mujoco' or 'mujoco-lumped')",
                "the control callback runs inside MuJoCo's mj_step",
            )  # fmt: skip
        if not isinstance(controller, Controller):
            raise ConfigError("controller", controller, "a delta_arc.Controller")
        self.controller, self.plant = controller, plant
        self.substeps = _substeps(rate_hz, plant.physics_dt)
        self.rate_hz = float(rate_hz)
        self.dt = self.substeps * plant.physics_dt
        limits = limits if limits is not None else RunSettings()
        self.n = n = plant.n_actuated
        self.kinematics = kinematics if kinematics is not None else getattr(plant, "geometry", None)
        self._initial = (plant.q, plant.q_dot, plant.time)
        self.trajectory = trajectory or FixedPoint(tuple(plant.end_effector_pos.tolist()))
        self.duration = float(duration)
        self.sensing = Sensing(sensing or SensingSettings(), self.dt, seed, n)
        self.actuation = Actuation(actuation or ActuationSettings(), self.dt, seed, n)
        form = plant.compiled()
        ints, floats = form.ints, form.floats
        ends, anchors = _loop_site_pairs(plant.model)
        self._ci = np.concatenate([
            [n, ints[mp.I_PAYLOAD], len(ends)], ints[mp.I_ADDRESSES : mp.I_ADDRESSES + 3 * n],
            ends, anchors,
        ]).astype(np.int64)  # fmt: skip
        self._cf = np.array([
            plant.physics_dt, self.substeps, self.dt, self.actuation.limit, limits.max_torque,
            limits.max_joint_speed, limits.max_loop_closure_error, floats[mp.F_MASS0],
            *floats[mp.F_INERTIA0 : mp.F_INERTIA0 + 3],
        ])  # fmt: skip
        self._signal_names = tuple(controller.signals)
        self._limits = plants.limits_array(limits.max_joint_speed, limits.max_loop_closure_error)
        self._max_torque = float(limits.max_torque)
        self._st = np.zeros(HELD + n + max(1, len(self._signal_names)))
        self._scratch = np.zeros(plant.model.nv)
        self._time = np.zeros(1)
        self._reference()
        self._compiled = self._compiled_form()
        self._previous: Any = None
        self._bound: dict[str, np.ndarray] = {}
        self.reset(plant_state=False)

    @classmethod
    def from_scenario(
        cls, scenario: Scenario, controller: Controller | None = None
    ) -> ControlCallback:
        """The scenario's controller, plant (at its initial state), stages and path.

        Args:
            scenario: The scenario (its ``run.plant`` must be a MuJoCo one).
            controller: A controller instead of the scenario's.

        Raises:
            ConfigError: For the ``ode`` plant.
        """
        from delta_arc.sim import runner

        if not isinstance(scenario, Scenario):
            raise ConfigError("scenario", scenario, "a Scenario (delta_arc.load_scenario(...))")
        rs = scenario.run
        if rs.plant == "ode":
            raise ConfigError(
                "run.plant", rs.plant, "'mujoco' or 'mujoco-lumped' for the control callback",
                "the ode plant is not MuJoCo: the callback runs inside mj_step",
            )  # fmt: skip
        geometry = scenario.robot()
        uncertainty = runner.build_uncertainty(scenario)
        if controller is None:
            nominal = runner.build_nominal(scenario, geometry)
            controller = runner.build_controller(scenario, nominal, uncertainty)
        plant: Any = runner.build_plant(scenario, uncertainty, geometry)
        robot = scenario.mechanism()  # None: the Delta of [geometry]
        initial = scenario.initial
        if initial.delta:
            q0 = np.array(initial.delta, dtype=float)
        else:  # the robot's keyframe, as the runner starts
            from delta_arc.robot.geometry import HOME_DELTA

            q0 = np.full(3, HOME_DELTA) if robot is None else np.array(robot.home)
        plant.reset(q=q0, q_dot=np.array(initial.delta_dot) if initial.delta_dot else None)
        return cls(
            controller, plant, rs.control_rate_hz, trajectory=runner.build_trajectory(scenario),
            duration=rs.duration, sensing=scenario.sensing, actuation=scenario.actuation,
            seed=rs.seed, limits=rs, kinematics=geometry if robot is None else robot,
        )  # fmt: skip

    # --- what users read -------------------------------------------------------------------------

    @property
    def model(self) -> mujoco.MjModel:
        """The plant's MuJoCo model."""
        return self.plant.model

    @property
    def data(self) -> mujoco.MjData:
        """The plant's MuJoCo data (the callback drives this one only)."""
        return self.plant.data

    @property
    def compiled(self) -> bool:
        """Whether the controller runs as a compiled ``cfunc`` (else a Python callback)."""
        return self._compiled is not None

    @property
    def installed(self) -> bool:
        """Whether this callback is MuJoCo's control callback now."""
        return bool(_ACTIVE) and _ACTIVE[0] is self

    @property
    def ticks(self) -> int:
        """Control ticks computed since the last reset."""
        return int(self._st[TICKS])

    @property
    def torque(self) -> np.ndarray:
        """(n,) the torque held now [N m] (after the actuation stage)."""
        return self._st[HELD : HELD + self.n].copy()

    @property
    def signals(self) -> dict[str, float]:
        """The controller's signals at the last tick, by name (ARC: rho_hat, gamma_bound)."""
        values = self._st[HELD + self.n :]
        return {name: float(values[k]) for k, name in enumerate(self._signal_names)}

    @property
    def tracking_error(self) -> float:
        """|delta - delta_d| at the last tick [rad] (true angles)."""
        return float(self._st[ERROR])

    @property
    def control_time(self) -> float:
        """The time of the last tick [s]."""
        return float(self._st[T_CONTROL])

    @property
    def payload_body(self) -> int:
        """The body id of the platform (the payload the uncertainty varies)."""
        return int(self._ci[1])

    def actuated_positions(self, data: mujoco.MjData | None = None) -> np.ndarray:
        """(n,) the actuated joints' angles in ``data`` (default the plant's) [rad]."""
        d = data if data is not None else self.data
        return d.qpos[self._ci[INT_HEAD : INT_HEAD + self.n]].copy()

    @property
    def divergence(self) -> SimulationDiverged | None:
        """The first divergence seen (the runner's reasons), or None."""
        from delta_arc.sim import runner

        status = int(self._st[STATUS])
        if not status:
            return None
        t, value = float(self._st[STATUS_TIME]), float(self._st[STATUS_VALUE])
        if status in (plants.STATUS_NONFINITE, plants.STATUS_SPEED, plants.STATUS_CLOSURE):
            reason = plants.divergence_reason(status, value, self._limits)
        elif status == cl.STATUS_TORQUE:
            reason = runner._torque_reason(value, _Limits(self._max_torque))
        elif status == STATUS_CONTROLLER:
            reason = self._controller_error
        elif self.controller.model is not None:
            model = self.controller.model
            reason = "left the workspace: " + model.status_error(status, self.plant.q).reason
        else:
            reason = f"status {status}"
        return SimulationDiverged(t, reason)

    # --- installing --------------------------------------------------------------------------

    def install(self, *, replace: bool = False) -> ControlCallback:
        """Makes this MuJoCo's control callback.

        Args:
            replace: Take the place of a callback installed by other code (restored by
                `uninstall`); without it such a callback is refused.

        Raises:
            ConfigError: If another callback is installed.
        """
        if self.installed:
            return self
        if _ACTIVE:
            raise ConfigError(
                "ControlCallback.install", f"while the callback of {_ACTIVE[0].controller.name!r} "
                "is installed", "one control callback per process (MuJoCo's is global)",
                "uninstall it first (leave its with block or call .uninstall())",
            )  # fmt: skip
        current = mujoco.get_mjcb_control()
        if current is not None and not replace:
            raise ConfigError(
                "ControlCallback.install", f"while another callback is installed ({current!r})",
                "no other control callback (MuJoCo's is global)",
                "mujoco.set_mjcb_control(None) first, or install(replace=True) to put it back "
                "on uninstall",
            )  # fmt: skip
        self._previous = current
        _ACTIVE.append(self)
        self._bind()
        mujoco.set_mjcb_control(self._compiled[1] if self._compiled else self._python_step)
        return self

    def uninstall(self) -> None:
        """Restores the callback that was there before `install` (idempotent)."""
        if not self.installed:
            return
        _SLOT[0] = 0
        mujoco.set_mjcb_control(self._previous)
        self._bound.clear()  # the slot no longer points at these arrays
        self._previous = None
        _ACTIVE.clear()

    def __enter__(self) -> ControlCallback:
        return self.install()

    def __exit__(self, exc_type, exc, tb) -> None:
        self.uninstall()

    def reset(self, plant_state: bool = True) -> None:
        """Back to the start: controller, stages, ticks; the plant's state too by default."""
        installed = self.installed
        if installed:  # the plant's reset calls mj_forward: not a tick
            mujoco.set_mjcb_control(None)
        if plant_state:
            delta, delta_dot, t = self._initial
            self.plant.reset(q=delta, q_dot=delta_dot, time=t)
        self.controller.reset()
        self.sensing.reset()
        self.actuation.reset()
        self._draw_noise()
        self._st[:] = 0.0
        self._st[LAST_STEP] = -1.0
        self._controller_error = ""
        if self._compiled is not None:
            self._c_state0 = self._form.state.copy()
            self._c_state = self._form.state.copy()
        if installed:
            self._bind()
            mujoco.set_mjcb_control(self._compiled[1] if self._compiled else self._python_step)

    # --- internals -----------------------------------------------------------------------------

    def _reference(self) -> None:
        """The reference table: t, delta_d, its rate and acceleration, tick by tick."""
        from delta_arc.sim.runner import BLOCK_TICKS

        ticks = max(1, int(math.floor(self.duration / self.dt + 1e-9)))
        parts, kinematics = [], cast(Any, self.kinematics)  # a geometry or a Robot
        for k0 in range(0, ticks, BLOCK_TICKS):  # the runner's blocks: the same samples
            ref = self.trajectory.reference(
                (k0 + np.arange(min(BLOCK_TICKS, ticks - k0))) * self.dt, kinematics
            )
            parts.append(np.column_stack([ref.t, ref.delta, ref.delta_dot, ref.delta_ddot]))
        self._ref = np.ascontiguousarray(np.concatenate(parts))

    def _draw_noise(self) -> None:
        """The stages' noise for the table's ticks, drawn in the runner's blocks, then zeros."""
        from delta_arc.sim.runner import BLOCK_TICKS

        ticks = len(self._ref)
        sn, an = [], []
        for k0 in range(0, ticks, BLOCK_TICKS):
            n = min(BLOCK_TICKS, ticks - k0)
            sn.append(self.sensing.draw(n).copy())
            an.append(self.actuation.draw(n).copy())
        zero = np.zeros((1, self.n))
        self._s_noise = np.ascontiguousarray(np.concatenate([*sn, zero]))
        self._a_noise = np.ascontiguousarray(np.concatenate([*an, zero]))

    def _compiled_form(self) -> tuple[Any, Any] | None:
        from delta_arc.dynamics.nominal import CompiledNominal
        from delta_arc.sim.runner import compiled_unsupported

        if compiled_unsupported(self.plant, self.controller) is not None:
            return None
        form = self.controller.compiled()
        if form is None:  # compiled_unsupported said it has one
            return None
        model = self.controller.model
        model_form = model.compiled() if model is not None else None
        if model_form is None:
            model_form = CompiledNominal(cl.zero_terms, np.zeros(1), np.zeros(1, np.int64))
        step = NativeKernel(form.step, STEP_TYPE.args)
        terms = NativeKernel(model_form.terms, TERMS_TYPE.args)
        if (step.numba_type, terms.numba_type) != (STEP_TYPE, TERMS_TYPE):
            return None  # returns another type than the callback's: the Python callback
        self._form, self._kernels = form, (step, terms)  # kept alive while the slot has them
        self._c_params = np.array(form.params, dtype=np.float64)
        self._nom_f = np.array(model_form.fparams, dtype=np.float64)
        self._nom_i = np.array(model_form.iparams, dtype=np.int64)
        return _cfunc(tick_kernel())

    def _bind(self) -> None:
        """Writes this callback's arrays into the slot the cfunc reads."""
        if self._compiled is None:
            return
        m, d = self.model, self.data
        arrays = {
            "qpos": d.qpos, "qvel": d.qvel, "ctrl": d.ctrl, "qfrc_applied": d.qfrc_applied,
            "body_mass": m.body_mass, "body_inertia": m.body_inertia, "site_xpos": d.site_xpos,
            "ci": self._ci, "cf": self._cf, "u_plant": self.plant.uncertainty.params,
            "ref": self._ref, "nom_f": self._nom_f, "nom_i": self._nom_i,
            "c_params": self._c_params, "c_state": self._c_state, "c_state0": self._c_state0,
            "s_params": self.sensing.params, "s_state": self.sensing.state,
            "s_noise": self._s_noise, "a_params": self.actuation.params,
            "a_state": self.actuation.state, "a_noise": self._a_noise, "st": self._st,
            "scratch": self._scratch, "time": self._time,
        }  # fmt: skip
        self._bound = arrays  # kept alive while the slot points at them
        for i, name in enumerate(_ARRAYS):
            a = arrays[name]
            if not a.flags.c_contiguous:
                raise ConfigError(f"callback array {name}", "not contiguous", "C-contiguous")
            j = _HEAD + 3 * i
            _SLOT[j] = a.ctypes.data
            _SLOT[j + 1] = a.shape[0]
            _SLOT[j + 2] = a.shape[1] if a.ndim > 1 else 1
        _SLOT[1], _SLOT[2] = m._address, d._address
        _SLOT[3], _SLOT[4] = self._kernels[0].address, self._kernels[1].address
        _SLOT[0] = 1

    def _python_step(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        """The callback for a Python controller: the same tick as the compiled one."""
        if d._address != self.data._address:
            return
        st, cf, ci, n = self._st, self._cf, self._ci, self.n
        qadr, dadr = ci[INT_HEAD : INT_HEAD + n], ci[INT_HEAD + n : INT_HEAD + 2 * n]
        act = ci[INT_HEAD + 2 * n : INT_HEAD + 3 * n]
        physics_dt, dt = cf[0], cf[2]
        step = int(math.floor(d.time / physics_dt + 0.5))
        if step < st[LAST_STEP]:
            self.controller.reset()
            self.sensing.state[:] = 0.0
            self.actuation.state[:] = 0.0
            st[:] = 0.0
            st[LAST_STEP] = -1.0
        if step % self.substeps == 0 and step != st[LAST_STEP]:
            self._python_tick(step // self.substeps, d, qadr, dadr, dt)
            st[LAST_STEP] = step
        d.ctrl[act] = st[HELD : HELD + n]
        inertia0 = cf[8:11]
        args = (dadr, self.plant.uncertainty.params, int(ci[1]), cf[7], inertia0)
        apply_uncertainty(d.time, d.qvel, *args, m.body_mass, m.body_inertia, d.qfrc_applied)
        apply_uncertainty(d.time + physics_dt, d.qvel, *args, m.body_mass, m.body_inertia,
                          self._scratch)  # fmt: skip

    def _python_tick(self, tick: int, d, qadr, dadr, dt: float) -> None:
        st, ref, rows = self._st, self._ref, len(self._ref)
        n = self.n
        i, i_noise = min(tick, rows - 1), min(tick, rows)
        if tick > 0 and not st[STATUS]:
            self._python_check(tick * dt, d, dadr)
        delta, rate = d.qpos[qadr].copy(), d.qvel[dadr].copy()
        delta_m, rate_m = self.sensing.measure(delta, rate, self._s_noise[i_noise])
        past = tick >= rows
        t = float(ref[i, 0]) if not past else tick * dt
        desired = ref[i, 1 : 1 + n]
        arrays = (delta_m, rate_m, desired, ref[i, 1 + n : 1 + 2 * n] * (not past),
                  ref[i, 1 + 2 * n :] * (not past))  # fmt: skip
        obs = Observation(t, *(v.read_only(a.view()) for a in arrays))  # as the runner's loop
        st[T_CONTROL] = t
        try:
            tau = np.asarray(self.controller.step(obs, dt), dtype=float)
            if tau.shape != (n,):
                raise ValueError(f"torque of shape {tau.shape}, not ({n},)")
        except Exception as exc:  # the user's code: recorded as a divergence, torque held
            if not st[STATUS]:
                from delta_arc.sim.runner import controller_failure

                self._controller_error = controller_failure(self.controller.name, exc)
                st[STATUS], st[STATUS_TIME] = STATUS_CONTROLLER, tick * dt
            return
        limit = self._cf[3]
        tau = np.clip(tau, -limit, limit)
        applied = self.actuation.apply(tau, self._a_noise[i_noise])
        peak = float(np.max(np.abs(tau)))
        if not peak <= self._cf[4] and not st[STATUS]:
            st[STATUS], st[STATUS_TIME], st[STATUS_VALUE] = cl.STATUS_TORQUE, tick * dt, peak
        st[HELD : HELD + n] = applied
        st[TICKS] += 1
        values = self.controller.signal_values
        st[HELD + n : HELD + n + len(values)] = values
        st[ERROR] = float(np.linalg.norm(delta - desired))

    def _python_check(self, t: float, d, dadr) -> None:
        st, cf = self._st, self._cf
        speed = float(np.max(np.abs(d.qvel[dadr])))
        ends, anchors = self._loop_sites()
        gap = float(
            np.sqrt(np.max(np.sum((d.site_xpos[ends] - d.site_xpos[anchors]) ** 2, axis=1)))
        )
        if not math.isfinite(float(d.qpos.sum()) + float(d.qvel.sum())):
            st[STATUS], st[STATUS_TIME], st[STATUS_VALUE] = plants.STATUS_NONFINITE, t, math.nan
        elif speed > cf[5]:
            st[STATUS], st[STATUS_TIME], st[STATUS_VALUE] = plants.STATUS_SPEED, t, speed
        elif gap > cf[6]:
            st[STATUS], st[STATUS_TIME], st[STATUS_VALUE] = plants.STATUS_CLOSURE, t, gap

    def _loop_sites(self) -> tuple[np.ndarray, np.ndarray]:
        n, loops = self.n, int(self._ci[2])
        start = INT_HEAD + 3 * n
        return self._ci[start : start + loops], self._ci[start + loops : start + 2 * loops]


class _Limits:
    """``run.max_torque`` under `RunSettings`' name (for the runner's reason)."""

    def __init__(self, max_torque: float) -> None:
        self.max_torque = max_torque


def _loop_site_pairs(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """The site ids of every site-form ``connect`` loop closure: (first sites, second sites).

    The loop-closure check compares their positions (current, from the position stage).
    """
    ends, anchors = [], []
    for k in range(model.neq):
        if (
            model.eq_type[k] == mujoco.mjtEq.mjEQ_CONNECT
            and model.eq_objtype[k] == mujoco.mjtObj.mjOBJ_SITE
        ):
            ends.append(int(model.eq_obj1id[k]))
            anchors.append(int(model.eq_obj2id[k]))
    return np.array(ends, dtype=np.int64), np.array(anchors, dtype=np.int64)


def _substeps(rate_hz: float, physics_dt: float) -> int:
    """Physics steps per control period; refuses a rate that does not divide the physics rate."""
    physics_hz = 1.0 / physics_dt
    ok = isinstance(rate_hz, int | float) and not isinstance(rate_hz, bool)
    ratio = physics_hz / rate_hz if ok and rate_hz > 0 else math.nan
    n = round(ratio) if math.isfinite(ratio) else 0
    if n < 1 or abs(ratio - n) > 1e-9 * ratio:
        choices = ", ".join(f"{physics_hz / k:g}" for k in (1, 2, 4, 8, 10) if physics_hz / k >= 1)
        raise ConfigError(
            "rate_hz", rate_hz,
            f"a control rate dividing the physics rate {physics_hz:g} Hz into whole steps",
            f"e.g. {choices} Hz",
        )  # fmt: skip
    return n


__all__ = ["ControlCallback", "HELD", "STATE_FIELDS", "tick_kernel"]
