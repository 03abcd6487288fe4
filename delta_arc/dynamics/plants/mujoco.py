"""The MuJoCo plant: a closed chain whose loops MuJoCo closes by equality constraints.

`MujocoPlant` drives any MJCF by name: its actuated joints and their actuators, the body that
carries the payload, the end-effector site, the loop-closure equalities. The uncertainty is
applied at every physics step: the payload body's mass (and inertia) follow mo(t), and the joint
load Fe(t) + Mf(q_dot, t) enters as a generalized force on the actuated joints
(``qfrc_applied``); the motor torques go through ``ctrl``. Its compiled form (`CompiledPlant`)
calls MuJoCo's own ``mj_step`` from numba (`delta_arc.dynamics.plants.mujoco_c`), and its Python
methods call the same kernels, so both loops step it identically.

`DeltaPlant` is the paper's Delta: the generated MJCF, its closed-form loop completion and the
platform read from its slide joints.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from delta_arc import _validate as v
from delta_arc._jit import kernel
from delta_arc.dynamics.plants import base
from delta_arc.dynamics.plants.base import CompiledPlant, Plant
from delta_arc.dynamics.plants.mujoco_c import mj_step
from delta_arc.dynamics.uncertainty import Uncertainty, apply_uncertainty, uncertainty_signals
from delta_arc.errors import ConfigError, ModelError, UnknownNameError
from delta_arc.robot import loading, mjcf
from delta_arc.robot.geometry import DeltaGeometry


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str, path: Path | str) -> int:
    idx = mujoco.mj_name2id(model, kind, name)
    if idx < 0:
        raise ModelError(path, f"no {kind.name.removeprefix('mjOBJ_').lower()} named {name!r}")
    return idx


def _apply_invweight_scale(model: mujoco.MjModel) -> float:
    """The file's own loop settings and invweight0 factor (`loading.apply_constraint_settings`).

    MuJoCo's regularisation of the loop constraints follows these weights and MJCF cannot set
    them; the factor travels in the model file. Returns the factor (1 when the file has none).
    """
    return loading.apply_constraint_settings(model, "as-written")


def load_model(path: str | Path) -> tuple[mujoco.MjModel, float]:
    """The MJCF at ``path`` compiled, its invweight0 factor applied: ``(model, factor)``.

    Raises:
        ModelError: With MuJoCo's message, for a file MuJoCo cannot load.
    """
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except (ValueError, OSError) as exc:
        raise ModelError(path, f"MuJoCo cannot load it: {exc}".splitlines()[0]) from None
    return model, _apply_invweight_scale(model)


# --- the compiled form's layout ------------------------------------------------------------------

#: The arrays of the compiled form, in this order (`MujocoPlant.compiled`).
ARRAY_FIELDS = (
    "addresses", "qpos", "qvel", "efc_pos", "ctrl", "qfrc_applied", "body_mass",
    "body_inertia", "site_xpos", "loop_rows", "uncertainty", "clock",
)  # fmt: skip
#: Layout of the integer parameters: these, then the actuated qpos addresses (n), dof addresses
#: (n) and actuator ids (n).
INT_FIELDS = ("n", "payload_body", "end_effector_site", "slides", "slide0", "slide1", "slide2")
I_N, I_PAYLOAD, I_SITE, I_SLIDES, I_SLIDE0 = 0, 1, 2, 3, 4
I_ADDRESSES = len(INT_FIELDS)  # qadr at I_ADDRESSES + j, dadr + n + j, actuator + 2 n + j
#: Layout of the float parameters.
FLOAT_FIELDS = (
    "mass0", "inertia0_x", "inertia0_y", "inertia0_z", "slide_origin_x", "slide_origin_y",
    "slide_origin_z", "physics_dt",
)  # fmt: skip
F_MASS0, F_INERTIA0, F_SLIDE_ORIGIN, F_PHYSICS_DT = 0, 1, 4, 7


@kernel
def closure_error(efc_pos, loop_rows):  # pragma: no cover - compiled
    """Largest gap among the loop-closure equality rows of ``efc_pos`` (3 rows a loop) [m]."""
    worst = 0.0
    for i in range(0, loop_rows.shape[0], 3):
        g0, g1, g2 = efc_pos[loop_rows[i]], efc_pos[loop_rows[i + 1]], efc_pos[loop_rows[i + 2]]
        gap2 = g0 * g0 + g1 * g1 + g2 * g2
        if gap2 > worst or gap2 != gap2:  # a nan becomes and stays the result
            worst = gap2
    return math.sqrt(worst)


@kernel
def mujoco_observe(arrays, pi, pf, q, q_dot):  # pragma: no cover - compiled
    """The actuated joints' positions and rates (`CompiledPlant.observe`)."""
    _, qpos, qvel, _, _, _, _, _, _, _, _, _ = arrays
    n = pi[I_N]
    for j in range(n):
        q[j] = qpos[pi[I_ADDRESSES + j]]
        q_dot[j] = qvel[pi[I_ADDRESSES + n + j]]


@kernel
def mujoco_set_control(arrays, pi, pf, tau):  # pragma: no cover - compiled
    """The actuators' controls (`CompiledPlant.set_control`)."""
    _, _, _, _, ctrl, _, _, _, _, _, _, _ = arrays
    n = pi[I_N]
    for j in range(n):
        ctrl[pi[I_ADDRESSES + 2 * n + j]] = tau[j]


@kernel
def mujoco_step(arrays, pi, pf, n_steps):  # pragma: no cover - compiled
    """``n_steps`` of ``mj_step``, the uncertainty applied before each (`CompiledPlant.step`)."""
    addresses, _, qvel, _, _, qfrc_applied, body_mass, body_inertia, _, _, u, clock = arrays
    n = pi[I_N]
    dadr = pi[I_ADDRESSES + n : I_ADDRESSES + 2 * n]
    inertia0 = pf[F_INERTIA0 : F_INERTIA0 + 3]
    t = clock[0]
    for _ in range(n_steps):
        apply_uncertainty(
            t, qvel, dadr, u, pi[I_PAYLOAD], pf[F_MASS0], inertia0, body_mass, body_inertia,
            qfrc_applied,
        )  # fmt: skip
        mj_step(addresses[0], addresses[1])
        t += pf[F_PHYSICS_DT]  # as mj_step advances d.time, bit for bit
    clock[0] = t


@kernel
def mujoco_check(arrays, pi, pf, limits, out):  # pragma: no cover - compiled
    """The divergence check (`Plant.check_divergence`): a status, the value in ``out[0]``."""
    _, qpos, qvel, efc_pos, _, _, _, _, _, loop_rows, _, _ = arrays
    total = 0.0
    for j in range(qpos.shape[0]):
        total += qpos[j]
    for j in range(qvel.shape[0]):
        total += qvel[j]
    if not math.isfinite(total):
        return base.STATUS_NONFINITE
    n = pi[I_N]
    speed = 0.0
    for j in range(n):
        speed = max(speed, abs(qvel[pi[I_ADDRESSES + n + j]]))
    if speed > limits[base.LIMIT_SPEED]:
        out[0] = speed
        return base.STATUS_SPEED
    closure = closure_error(efc_pos, loop_rows)
    if closure > limits[base.LIMIT_CLOSURE]:
        out[0] = closure
        return base.STATUS_CLOSURE
    return 0


@kernel
def mujoco_record(arrays, pi, pf, t, part):  # pragma: no cover - compiled
    """The log fields at tick time ``t`` (`CompiledPlant.record`).

    The end effector: from the slide joints when the model has them (the Delta's platform, exact
    in the current state), else the end-effector site as of the last physics step.
    """
    _, qpos, _, efc_pos, _, _, _, _, site_xpos, loop_rows, u, _ = arrays
    ee = base.LOG_END_EFFECTOR
    if pi[I_SLIDES]:
        for j in range(3):
            part[ee + j] = qpos[pi[I_SLIDE0 + j]] + pf[F_SLIDE_ORIGIN + j]
    else:
        for j in range(3):
            part[ee + j] = site_xpos[pi[I_SITE], j]
    part[base.LOG_CLOSURE] = closure_error(efc_pos, loop_rows)
    n = pi[I_N]
    uncertainty_signals(
        t, u, part[base.LOG_PAYLOAD : base.LOG_PAYLOAD + 1],
        part[base.LOG_NORMAL_FORCE : base.LOG_NORMAL_FORCE + 1],
        part[base.LOG_DISTURBANCE : base.LOG_DISTURBANCE + n],
    )  # fmt: skip


@kernel
def mujoco_configuration(arrays, pi, pf, out):  # pragma: no cover - compiled
    """MuJoCo's qpos (`CompiledPlant.configuration`)."""
    _, qpos, _, _, _, _, _, _, _, _, _, _ = arrays
    for j in range(qpos.shape[0]):
        out[j] = qpos[j]


class MujocoPlant(Plant):
    """MuJoCo model and data of a closed chain, read and driven by name (module docstring).

    Args:
        path: The MJCF file.
        actuated_joints: Names of the actuated joints (hinge or slide), in control order.
        actuators: Names of the actuators driving them, in the same order.
        payload_body: The body whose mass the uncertainty varies.
        end_effector: The end-effector site (logged as ``platform_pos``).
        loops: Names of the loop-closure equalities (``None``: every equality of the model).
        uncertainty: The injected uncertainty (its disturbance has one entry per actuated joint).
        keyframe: The rest state `reset` starts from without ``q``.
        complete: ``complete(model, q) -> qpos``: the configuration of the closed chain with
            the actuated joints at ``q`` (``None``: a start only from the keyframe).
        platform_slides: Slide joints whose positions plus the first carriage's offset give the
            end effector exactly (the Delta's platform); ``None``: the site.
        model: The compiled model to drive (``None``: ``path`` loaded with its own settings).
        home: The actuated positions `reset` starts from without ``q`` (instead of the
            keyframe's raw qpos; completed by ``complete``).

    Raises:
        ModelError: For a model MuJoCo cannot load or a name it does not have.
        ConfigError: For an uncertainty sized for another number of actuated joints.
    """

    def __init__(
        self,
        path: str | Path,
        actuated_joints: Sequence[str],
        actuators: Sequence[str],
        payload_body: str,
        end_effector: str,
        loops: Sequence[str] | None = None,
        uncertainty: Uncertainty | None = None,
        keyframe: str | None = None,
        complete: Callable[[mujoco.MjModel, np.ndarray], np.ndarray] | None = None,
        platform_slides: tuple[Sequence[str], str] | None = None,
        model: mujoco.MjModel | None = None,
        home: np.ndarray | None = None,
    ) -> None:
        self.path = Path(path)
        if model is None:
            self.model, self.invweight_scale = load_model(self.path)
        else:
            self.model, self.invweight_scale = model, math.nan
        self._home = None if home is None else np.array(home, dtype=float)
        self.data = mujoco.MjData(self.model)
        m, p = self.model, self.path
        n = len(actuated_joints)
        if n < 1 or len(actuators) != n:
            raise ConfigError(
                "actuators", list(actuators), f"one actuator per actuated joint ({n})"
            )
        self.uncertainty = uncertainty if uncertainty is not None else Uncertainty.none(n)
        if self.uncertainty.n != n:
            raise ConfigError(
                "uncertainty.disturbance", list(self.uncertainty.disturbance),
                f"{n} numbers, one per actuated joint of {self.path.name}",
            )  # fmt: skip
        joint = mujoco.mjtObj.mjOBJ_JOINT
        self.actuated_joints = tuple(actuated_joints)
        ids = [_id(m, joint, name, p) for name in actuated_joints]
        self._qadr = np.array([m.jnt_qposadr[j] for j in ids], dtype=np.int64)
        self._dadr = np.array([m.jnt_dofadr[j] for j in ids], dtype=np.int64)
        self._ctrl = np.array(
            [_id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name, p) for name in actuators], dtype=np.int64
        )
        body = self.uncertainty.payload_body or payload_body
        self._payload = _id(m, mujoco.mjtObj.mjOBJ_BODY, body, p)
        self._site = _id(m, mujoco.mjtObj.mjOBJ_SITE, end_effector, p)
        if loops is None:
            loops = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_EQUALITY, k) for k in range(m.neq)]
        for name in loops:
            _id(m, mujoco.mjtObj.mjOBJ_EQUALITY, name, p)
        self._slides = np.zeros(3, dtype=np.int64)
        self._slide_origin = np.zeros(3)
        if platform_slides is not None:
            names, carriage = platform_slides
            self._slides[:] = [m.jnt_qposadr[_id(m, joint, s, p)] for s in names]
            self._slide_origin[:] = m.body_pos[_id(m, mujoco.mjtObj.mjOBJ_BODY, carriage, p)]
        self._has_slides = platform_slides is not None
        self._mass0 = float(m.body_mass[self._payload])
        self._inertia0 = m.body_inertia[self._payload].copy()
        self._keyframe = keyframe
        self._complete = complete
        self._clock = np.zeros(1)
        self._form: CompiledPlant | None = None
        self._closure_cache = (math.nan, 0.0)
        self._loop_rows = np.zeros(0, dtype=np.int64)
        self.reset()
        eq = mujoco.mjtConstraint.mjCNSTR_EQUALITY
        self._loop_rows = np.flatnonzero(self.data.efc_type[: self.data.nefc] == eq)

    # --- state -----------------------------------------------------------------------------------

    @property
    def n_actuated(self) -> int:
        """Number of actuated joints."""
        return len(self._qadr)

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    @property
    def physics_dt(self) -> float:
        """Physics timestep [s]."""
        return float(self.model.opt.timestep)

    @physics_dt.setter
    def physics_dt(self, value: float) -> None:
        self.model.opt.timestep = v.positive("run.physics_dt", value)

    @property
    def nq(self) -> int:
        """MuJoCo's nq."""
        return int(self.model.nq)

    @property
    def q(self) -> np.ndarray:
        """(n,) actuated joint positions (a copy)."""
        return self.data.qpos[self._qadr].copy()

    @property
    def q_dot(self) -> np.ndarray:
        """(n,) actuated joint rates (a copy)."""
        return self.data.qvel[self._dadr].copy()

    @property
    def torque(self) -> np.ndarray:
        """(n,) actuator torques currently held [N m] (a copy)."""
        return self.data.ctrl[self._ctrl].copy()

    @property
    def end_effector_pos(self) -> np.ndarray:
        """(3,) end effector in the base frame [m] (as the log records it)."""
        part = np.empty(base.log_width(self.n_actuated))
        self.record(self.time, part)
        return part[base.LOG_END_EFFECTOR : base.LOG_END_EFFECTOR + 3].copy()

    @property
    def payload_mass_extra(self) -> float:
        """How much heavier the payload body is now than in the model file [kg]."""
        return float(self.model.body_mass[self._payload]) - self._mass0

    @property
    def info(self) -> dict[str, Any]:
        """The model file."""
        return {"model_path": str(self.path)}

    def keyframes(self) -> list[str]:
        """Names of the model's keyframes."""
        m = self.model
        return [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_KEY, k) for k in range(m.nkey)]

    def reset(self, q=None, q_dot=None, time: float = 0.0, keyframe: str | None = None) -> None:
        """Resets time, state and torques, to a keyframe or to given actuated joint positions.

        Args:
            q: (n,) actuated joint positions; the rest of the chain is completed (``complete``).
            q_dot: (n,) actuated joint rates; the passive rates follow from the loop-closure
                constraint Jacobian. Zero when omitted.
            time: Simulated time to start from [s] (the uncertainty signals depend on it).
            keyframe: Keyframe to start from without ``q`` (default: the plant's own).

        Raises:
            UnknownNameError: For a keyframe that does not exist (lists the valid ones).
            ConfigError: For ``q`` on a plant built without a loop completion.
        """
        m, d = self.model, self.data
        n = self.n_actuated
        if q is None and keyframe is None and self._home is not None:
            q = self._home
        if q is None:
            key = keyframe or self._keyframe
            if key is None:
                mujoco.mj_resetData(m, d)
            else:
                names = self.keyframes()
                if key not in names:
                    raise UnknownNameError("keyframe", str(key), names)
                mujoco.mj_resetDataKeyframe(m, d, names.index(key))
        else:
            if self._complete is None:
                raise ConfigError(
                    "initial", "given positions", "a start from the keyframe on this plant"
                )
            qpos = self._complete(m, v.vector("q", q, n))
            mujoco.mj_resetData(m, d)
            d.qpos[:] = qpos
        if q_dot is not None:
            d.qvel[:] = self.consistent_velocity(v.vector("q_dot", q_dot, n))
        d.time = v.finite("time", time)
        self._clock[0] = d.time
        self._closure_cache = (math.nan, 0.0)
        d.ctrl[self._ctrl] = 0.0
        self._apply_uncertainty()
        mujoco.mj_forward(m, d)

    def constraint_jacobian(self) -> np.ndarray:
        """(rows, nv) Jacobian of the loop-closure residuals (MuJoCo's equality rows)."""
        m, d = self.model, self.data
        mujoco.mj_forward(m, d)
        jac = np.zeros((d.nefc, m.nv))
        if mujoco.mj_isSparse(m):
            mujoco.mju_sparse2dense(jac, d.efc_J, d.efc_J_rownnz, d.efc_J_rowadr, d.efc_J_colind)
        else:
            jac[:] = d.efc_J.reshape(d.nefc, m.nv)
        eq = mujoco.mjtConstraint.mjCNSTR_EQUALITY
        return jac[d.efc_type[: d.nefc] == eq]

    def consistent_velocity(self, q_dot: np.ndarray) -> np.ndarray:
        """(nv,) qvel with the given actuated rates that satisfies the loop-closure constraint."""
        k = self.constraint_jacobian()
        passive = np.setdiff1d(np.arange(self.model.nv), self._dadr)
        qvel = np.zeros(self.model.nv)
        qvel[self._dadr] = q_dot
        rhs = -k[:, self._dadr] @ q_dot
        qvel[passive] = np.linalg.lstsq(k[:, passive], rhs, rcond=None)[0]
        return qvel

    # --- driving ---------------------------------------------------------------------------------

    def set_control(self, tau) -> None:
        """Holds the actuator torques until the next call [N m], shape (n,)."""
        tau = v.vector("joint_torque", tau, self.n_actuated)
        f = self._form_now()
        f.set_control(f.arrays, f.ints, f.floats, tau)

    def step(self, n_steps: int = 1) -> None:
        """Advances the physics by ``n_steps`` steps, applying the uncertainty before each."""
        f = self._form_now()
        self._clock[0] = self.data.time  # also after a caller stepped MuJoCo itself
        f.step(f.arrays, f.ints, f.floats, int(n_steps))

    def _apply_uncertainty(self) -> None:
        m, d = self.model, self.data
        apply_uncertainty(
            d.time, d.qvel, self._dadr, self.uncertainty.params, self._payload, self._mass0,
            self._inertia0, m.body_mass, m.body_inertia, d.qfrc_applied,
        )  # fmt: skip

    def torque_for_acceleration(self, q_ddot: np.ndarray) -> np.ndarray:
        """Actuator torques with which MuJoCo's forward dynamics gives ``q_ddot`` in this state.

        The forward dynamics (soft equality constraints only, Newton solver) is affine in the
        torques, so n extra evaluations give the map. Time and state are unchanged; the
        uncertainty (mass, friction, disturbance) at the current time is included.

        Args:
            q_ddot: (n,) wanted actuated joint accelerations [rad/s^2].

        Returns:
            (n,) torques [N m].
        """
        m, d = self.model, self.data
        n = self.n_actuated
        target = v.vector("delta_ddot", q_ddot, n)
        held = self.torque
        self._apply_uncertainty()

        def accel(tau: np.ndarray) -> np.ndarray:
            d.ctrl[self._ctrl] = tau
            mujoco.mj_forward(m, d)
            return d.qacc[self._dadr].copy()

        free = accel(np.zeros(n))
        gain = np.column_stack([accel(e) - free for e in np.eye(n)])
        d.ctrl[self._ctrl] = held
        mujoco.mj_forward(m, d)
        return np.linalg.solve(gain, target - free)

    def joint_load(self) -> np.ndarray:
        """(n,) Fe + Mf acting on the actuated joints now [N m] (eq. 3's left-hand side terms)."""
        return self.uncertainty.joint_load(self.time, self.data.qvel[self._dadr])

    # --- the compiled form -----------------------------------------------------------------------

    def _form_now(self) -> CompiledPlant:
        """The compiled form, rebuilt when MuJoCo moved its constraint arrays.

        Also when the timestep changed (``model.opt.timestep`` may be set directly).
        """
        f, d = self._form, self.data
        efc = d.efc_pos
        if (
            f is None
            or f.arrays[3].ctypes.data != efc.ctypes.data
            or f.arrays[3].shape != efc.shape
            or f.floats[F_PHYSICS_DT] != self.model.opt.timestep
        ):
            f = self._form = self._compiled_form()
        return f

    def _compiled_form(self) -> CompiledPlant:
        m, d = self.model, self.data
        arrays = (
            np.array([m._address, d._address], dtype=np.int64), d.qpos, d.qvel, d.efc_pos,
            d.ctrl, d.qfrc_applied, m.body_mass, m.body_inertia, d.site_xpos,
            np.asarray(self._loop_rows, dtype=np.int64), self.uncertainty.params, self._clock,
        )  # fmt: skip
        ints = np.array(
            [
                self.n_actuated, self._payload, self._site, int(self._has_slides),
                *self._slides, *self._qadr, *self._dadr, *self._ctrl,
            ],
            dtype=np.int64,
        )  # fmt: skip
        floats = np.array(
            [self._mass0, *self._inertia0, *self._slide_origin, self.physics_dt], dtype=float
        )
        return CompiledPlant(
            mujoco_observe, mujoco_set_control, mujoco_step, mujoco_check, mujoco_record,
            mujoco_configuration, arrays, ints, floats,
        )  # fmt: skip

    def compiled(self) -> CompiledPlant:
        """The kernels and arrays the compiled loop runs this plant with (`CompiledPlant`).

        The runner asks for it before each block: MuJoCo may move its constraint arrays.
        """
        self._clock[0] = self.data.time
        return self._form_now()

    # --- monitoring ------------------------------------------------------------------------------

    def check_divergence(self, limits: np.ndarray) -> tuple[int, float]:
        """See `Plant.check_divergence` (the compiled loop runs the same kernel)."""
        f, out = self._form_now(), np.zeros(1)
        code = int(f.check(f.arrays, f.ints, f.floats, np.asarray(limits, dtype=float), out))
        return code, float(out[0])

    def record(self, t: float, part: np.ndarray) -> None:
        """See `Plant.record` (the compiled loop runs the same kernel)."""
        f = self._form_now()
        f.record(f.arrays, f.ints, f.floats, float(t), part)

    def qpos(self) -> np.ndarray:
        """(nq,) MuJoCo's qpos (a copy)."""
        return self.data.qpos.copy()

    def loop_closure_error(self) -> float:
        """Largest gap of a loop-closure equality, current state [m] (fresh kinematics)."""
        m, d = self.model, self.data
        mujoco.mj_forward(m, d)
        return float(closure_error(d.efc_pos, self._loop_rows))

    def last_loop_closure_error(self) -> float:
        """The loop-closure error as of the start of the last physics step (no extra kinematics).

        MuJoCo's equality residuals ``efc_pos`` from the last ``mj_step``: one physics step
        stale, and cheap enough to log every control tick [m].
        """
        d = self.data
        if self._closure_cache[0] != d.time:
            worst = float(closure_error(d.efc_pos, self._loop_rows))
            self._closure_cache = (d.time, worst)
        return self._closure_cache[1]

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far: name -> count (empty when none)."""
        out = {}
        for k, w in enumerate(self.data.warning):
            if w.number:
                out[mujoco.mjtWarning(k).name] = int(w.number)
        return out

    def is_finite(self) -> bool:
        """Whether qpos and qvel are all finite."""
        return base.is_finite(self.data.qpos, self.data.qvel)


def robot_plant(robot, uncertainty: Uncertainty | None = None) -> MujocoPlant:
    """The MuJoCo plant of a `delta_arc.Robot` (any closed chain from its MJCF).

    The model comes from the robot's loader (its constraint settings applied); the actuators are
    those that drive the actuated joints; the payload is ``uncertainty.payload_body`` (default:
    the end effector's body); a run starts from the keyframe's actuated positions, the chain
    completed by the robot's Newton.

    Raises:
        ConfigError: For an actuated joint no actuator drives, or a robot without an end effector.
    """
    model = robot.load_model()
    jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in robot.actuated_joints]
    actuators = []
    for name, jid in zip(robot.actuated_joints, jids, strict=True):
        driving = [
            a for a in range(model.nu)
            if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)
            and int(model.actuator_trnid[a, 0]) == jid
        ]  # fmt: skip
        if not driving:
            raise ConfigError("robot.actuated", name, "joints an <actuator> drives")
        actuators.append(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, driving[0]))
    if robot.end_effector is None:
        raise ConfigError("robot.end_effector", None, "the end-effector site of the robot")
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, robot.end_effector)
    body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(model.site_bodyid[site]))

    def complete(_model: mujoco.MjModel, q: np.ndarray) -> np.ndarray:
        return robot.complete(q)

    return MujocoPlant(
        robot.path, robot.actuated_joints, actuators, body, robot.end_effector,
        loops=robot.loops, uncertainty=uncertainty, keyframe=robot.keyframe, complete=complete,
        model=model, home=robot.home,
    )  # fmt: skip


class DeltaPlant(MujocoPlant):
    """The paper's Delta robot in MuJoCo (see `MujocoPlant`), with its closed forms.

    Args:
        variant: ``"distributed"`` (default true plant) or ``"lumped"``; ignored with ``path``.
        uncertainty: The injected uncertainty; ``Uncertainty.off()`` for the nominal plant.
        geometry: The geometry the model was generated from (for kinematics and masses).
        path: An explicit MJCF file instead of the committed scene.
    """

    def __init__(
        self,
        variant: str = "distributed",
        uncertainty: Uncertainty | None = None,
        geometry: DeltaGeometry | None = None,
        path: str | Path | None = None,
    ) -> None:
        self.geometry = geometry or DeltaGeometry()
        self.variant = v.one_of("variant", variant, mjcf.VARIANTS)
        path = Path(path) if path is not None else mjcf.model_path(variant, geometry=self.geometry)
        geometry_ = self.geometry

        def complete(model: mujoco.MjModel, delta: np.ndarray) -> np.ndarray:
            config = mjcf.closed_chain_configuration(geometry_, delta)
            return mjcf.qpos_from_configuration(model, config)

        super().__init__(
            path, mjcf.ACTIVE_JOINTS, mjcf.MOTORS, mjcf.PLATFORM_BODY, mjcf.PLATFORM_SITE,
            loops=mjcf.LOOPS, uncertainty=uncertainty if uncertainty is not None else Uncertainty(),
            keyframe=mjcf.HOME_KEY, complete=complete,
            platform_slides=(mjcf.PLATFORM_SLIDES, mjcf.PLATFORM_CARRIAGES[0]),
        )  # fmt: skip
        m, p = self.model, self.path
        site = mujoco.mjtObj.mjOBJ_SITE
        self._platform_site = self._site
        pairs = [(i, s) for i in mjcf.ARMS for s in mjcf.SIDES]
        self._rod_ends = np.array([_id(m, site, mjcf.rod_end_site(i, s), p) for i, s in pairs])
        self._anchors = np.array([_id(m, site, mjcf.anchor_site(i, s), p) for i, s in pairs])
        slides = [_id(m, mujoco.mjtObj.mjOBJ_JOINT, s, p) for s in mjcf.PLATFORM_SLIDES]
        self._slide_dadr = np.array([m.jnt_dofadr[j] for j in slides])

    @property
    def info(self) -> dict[str, Any]:
        """The variant and the model file."""
        return {"variant": self.variant, "model_path": str(self.path)}

    # The Delta's names for the protocol's state.
    delta = MujocoPlant.q
    delta_dot = MujocoPlant.q_dot

    def set_torque(self, joint_torque) -> None:
        """`set_control` (the Delta's name): the motor torques [N m], shape (3,)."""
        self.set_control(joint_torque)

    def reset(  # type: ignore[override]
        self,
        keyframe: str | None = mjcf.HOME_KEY,
        delta=None,
        delta_dot=None,
        time: float = 0.0,
        *,
        q=None,
        q_dot=None,
    ) -> None:
        """`MujocoPlant.reset` with the Delta's names.

        A keyframe, or angles ``delta`` (closed-form completion) with rates ``delta_dot``.
        """
        super().reset(
            q=q if q is not None else delta, q_dot=q_dot if q_dot is not None else delta_dot,
            time=time, keyframe=keyframe,
        )  # fmt: skip

    @property
    def platform_pos(self) -> np.ndarray:
        """(3,) platform centre in the base frame [m], from the slide joints (current state)."""
        return self.data.qpos[self._slides] + self._slide_origin

    @property
    def platform_vel(self) -> np.ndarray:
        """(3,) platform velocity in the base frame [m/s]."""
        return self.data.qvel[self._slide_dadr].copy()

    @property
    def platform_mass(self) -> float:
        """The payload mo(t) now in the model [kg].

        The platform body also carries the bearing (distributed) or passive-arm (lumped) shares;
        only mo varies.
        """
        return self.uncertainty.platform_mass + self.payload_mass_extra

    def constraint_jacobian(self) -> np.ndarray:
        """(18, nv) loop-closure Jacobian: rod-end minus anchor site position Jacobians."""
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        rows = []
        jac_a, jac_b = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        for end, anchor in zip(self._rod_ends, self._anchors, strict=True):
            mujoco.mj_jacSite(m, d, jac_a, None, int(end))
            mujoco.mj_jacSite(m, d, jac_b, None, int(anchor))
            rows.append(jac_a - jac_b)
        return np.vstack(rows)

    def loop_closure_error(self) -> float:
        """Largest distance between a rod end and its platform anchor, current state [m]."""
        mujoco.mj_kinematics(self.model, self.data)
        xpos = self.data.site_xpos
        gap = xpos[self._rod_ends] - xpos[self._anchors]
        return float(math.sqrt(np.max(np.einsum("ij,ij->i", gap, gap))))

    def site_platform_pos(self) -> np.ndarray:
        """(3,) platform centre site position from the body tree (after `loop_closure_error`)."""
        return self.data.site_xpos[self._platform_site].copy()


__all__ = ["DeltaPlant", "MujocoPlant", "closure_error", "load_model", "robot_plant"]
