"""The true plant: the closed-chain MuJoCo Delta robot with the paper's uncertainty injected."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from delta_arc import _validate as v
from delta_arc._jit import kernel
from delta_arc.dynamics.uncertainty import Uncertainty, apply_uncertainty
from delta_arc.errors import ModelError, UnknownNameError
from delta_arc.robot import mjcf
from delta_arc.robot.geometry import DeltaGeometry


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str, path: Path) -> int:
    idx = mujoco.mj_name2id(model, kind, name)
    if idx < 0:
        raise ModelError(path, f"no {kind.name.removeprefix('mjOBJ_').lower()} named {name!r}")
    return idx


def _apply_invweight_scale(model: mujoco.MjModel) -> float:
    """Scales ``body_invweight0`` by the model's custom numeric (see `mjcf.PhysicsSettings`).

    MuJoCo's regularisation of the loop constraints follows these weights and MJCF cannot set
    them; the factor travels in the model file. Returns the factor (1 when the file has none).
    """
    idx = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, mjcf.INVWEIGHT_SCALE_NUMERIC)
    if idx < 0:
        return 1.0
    scale = float(model.numeric_data[model.numeric_adr[idx]])
    model.body_invweight0[:] *= scale
    return scale


class DeltaPlant:
    """MuJoCo model and data of the Delta robot, read and driven by name.

    The uncertainty is applied at every physics step: the platform mass (and inertia) follow
    mo(t), and the joint load Fe(t) + Mf(delta_dot, t) enters as a generalized force on the active
    joints (``qfrc_applied``); the motor torques go through ``ctrl``.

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
        self.uncertainty = uncertainty if uncertainty is not None else Uncertainty()
        self.variant = v.one_of("variant", variant, mjcf.VARIANTS)
        self.path = (
            Path(path) if path is not None else mjcf.model_path(variant, geometry=self.geometry)
        )
        try:
            self.model = mujoco.MjModel.from_xml_path(str(self.path))
        except (ValueError, OSError) as exc:
            raise ModelError(self.path, f"MuJoCo cannot load it: {exc}".splitlines()[0]) from None
        self.invweight_scale = _apply_invweight_scale(self.model)
        self.data = mujoco.MjData(self.model)
        m, p = self.model, self.path
        joint = mujoco.mjtObj.mjOBJ_JOINT
        active = [_id(m, joint, name, p) for name in mjcf.ACTIVE_JOINTS]
        self._qadr = np.array([m.jnt_qposadr[j] for j in active], dtype=np.int64)
        self._dadr = np.array([m.jnt_dofadr[j] for j in active], dtype=np.int64)
        self._ctrl = np.array(
            [_id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name, p) for name in mjcf.MOTORS]
        )
        slides = [_id(m, joint, name, p) for name in mjcf.PLATFORM_SLIDES]
        self._slide_qadr = np.array([m.jnt_qposadr[j] for j in slides])
        self._slide_dadr = np.array([m.jnt_dofadr[j] for j in slides])
        self._platform = _id(m, mujoco.mjtObj.mjOBJ_BODY, mjcf.PLATFORM_BODY, p)
        site = mujoco.mjtObj.mjOBJ_SITE
        self._platform_site = _id(m, site, mjcf.PLATFORM_SITE, p)
        pairs = [(i, s) for i in mjcf.ARMS for s in mjcf.SIDES]
        self._rod_ends = np.array([_id(m, site, mjcf.rod_end_site(i, s), p) for i, s in pairs])
        self._anchors = np.array([_id(m, site, mjcf.anchor_site(i, s), p) for i, s in pairs])
        for name in mjcf.LOOPS:
            _id(m, mujoco.mjtObj.mjOBJ_EQUALITY, name, p)
        first_carriage = _id(m, mujoco.mjtObj.mjOBJ_BODY, mjcf.PLATFORM_CARRIAGES[0], p)
        self._slide_origin = m.body_pos[first_carriage].copy()
        self._mass0 = float(m.body_mass[self._platform])
        self._inertia0 = m.body_inertia[self._platform].copy()
        self._torque = np.zeros(3)
        self._closure_cache = (math.nan, 0.0)
        self.reset()
        eq = mujoco.mjtConstraint.mjCNSTR_EQUALITY
        self._loop_rows = np.flatnonzero(self.data.efc_type[: self.data.nefc] == eq)

    # --- state -----------------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    @property
    def physics_dt(self) -> float:
        """Physics timestep [s]."""
        return float(self.model.opt.timestep)

    @property
    def delta(self) -> np.ndarray:
        """(3,) active joint angles [rad] (a copy)."""
        return self.data.qpos[self._qadr].copy()

    @property
    def delta_dot(self) -> np.ndarray:
        """(3,) active joint rates [rad/s] (a copy)."""
        return self.data.qvel[self._dadr].copy()

    @property
    def platform_pos(self) -> np.ndarray:
        """(3,) platform centre in the base frame [m], from the slide joints (current state)."""
        return self.data.qpos[self._slide_qadr] + self._slide_origin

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
        extra = float(self.model.body_mass[self._platform]) - self._mass0
        return self.uncertainty.platform_mass + extra

    @property
    def torque(self) -> np.ndarray:
        """(3,) motor torques currently applied [N m] (a copy)."""
        return self._torque.copy()

    def keyframes(self) -> list[str]:
        """Names of the model's keyframes."""
        m = self.model
        return [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_KEY, k) for k in range(m.nkey)]

    def reset(
        self,
        keyframe: str | None = mjcf.HOME_KEY,
        delta: np.ndarray | None = None,
        delta_dot: np.ndarray | None = None,
        time: float = 0.0,
    ) -> None:
        """Resets time, state and torques, to a keyframe or to given active joint angles.

        Args:
            keyframe: Keyframe name (``"home"``); ignored when ``delta`` is given.
            delta: (3,) active joint angles [rad]; the rest of the chain is completed in closed
                form.
            delta_dot: (3,) active joint rates [rad/s]; the passive rates follow from the
                loop-closure constraint Jacobian. Zero when omitted.
            time: Simulated time to start from [s] (the uncertainty signals depend on it).

        Raises:
            UnknownNameError: For a keyframe that does not exist (lists the valid ones).
            UnassemblableConfiguration: For angles with no assembly.
        """
        m, d = self.model, self.data
        if delta is None:
            names = self.keyframes()
            if keyframe not in names:
                raise UnknownNameError("keyframe", str(keyframe), names)
            mujoco.mj_resetDataKeyframe(m, d, names.index(keyframe))
        else:
            config = mjcf.closed_chain_configuration(self.geometry, v.vector("delta", delta))
            mujoco.mj_resetData(m, d)
            d.qpos[:] = mjcf.qpos_from_configuration(m, config)
        if delta_dot is not None:
            d.qvel[:] = self.consistent_velocity(v.vector("delta_dot", delta_dot))
        d.time = v.finite("time", time)
        self._closure_cache = (math.nan, 0.0)
        self._torque[:] = 0.0
        d.ctrl[self._ctrl] = 0.0
        self._apply_uncertainty()
        mujoco.mj_forward(m, d)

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

    def consistent_velocity(self, delta_dot: np.ndarray) -> np.ndarray:
        """(nv,) qvel with the given active rates that satisfies the loop-closure constraint."""
        k = self.constraint_jacobian()
        passive = np.setdiff1d(np.arange(self.model.nv), self._dadr)
        qvel = np.zeros(self.model.nv)
        qvel[self._dadr] = delta_dot
        rhs = -k[:, self._dadr] @ delta_dot
        qvel[passive] = np.linalg.lstsq(k[:, passive], rhs, rcond=None)[0]
        return qvel

    # --- driving ---------------------------------------------------------------------------------

    def set_torque(self, joint_torque: np.ndarray) -> None:
        """Sets the motor torques held until the next call [N m], shape (3,)."""
        tau = v.vector("joint_torque", joint_torque)
        self._torque[:] = tau
        self.data.ctrl[self._ctrl] = tau

    def step(self, nstep: int = 1) -> None:
        """Advances the physics by ``nstep`` steps, applying the uncertainty before each."""
        m, d = self.model, self.data
        for _ in range(nstep):
            self._apply_uncertainty()
            mujoco.mj_step(m, d)

    def _apply_uncertainty(self) -> None:
        m, d = self.model, self.data
        apply_uncertainty(
            d.time, d.qvel, self._dadr, self.uncertainty.params, self._platform, self._mass0,
            self._inertia0, m.body_mass, m.body_inertia, d.qfrc_applied,
        )  # fmt: skip

    def torque_for_acceleration(self, delta_ddot: np.ndarray) -> np.ndarray:
        """Motor torques with which MuJoCo's forward dynamics gives ``delta_ddot`` in this state.

        The forward dynamics (soft equality constraints only, Newton solver) is affine in the
        motor torques, so three extra evaluations give the map. Time and state are unchanged; the
        uncertainty (mass, friction, disturbance) at the current time is included.

        Args:
            delta_ddot: (3,) wanted active joint accelerations [rad/s^2].

        Returns:
            (3,) motor torques [N m].
        """
        m, d = self.model, self.data
        target = v.vector("delta_ddot", delta_ddot)
        self._apply_uncertainty()

        def accel(tau: np.ndarray) -> np.ndarray:
            d.ctrl[self._ctrl] = tau
            mujoco.mj_forward(m, d)
            return d.qacc[self._dadr].copy()

        free = accel(np.zeros(3))
        gain = np.column_stack([accel(e) - free for e in np.eye(3)])
        d.ctrl[self._ctrl] = self._torque
        mujoco.mj_forward(m, d)
        return np.linalg.solve(gain, target - free)

    def joint_load(self) -> np.ndarray:
        """(3,) Fe + Mf acting on the active joints now [N m] (eq. 3's left-hand side terms)."""
        return self.uncertainty.joint_load(self.time, self.data.qvel[self._dadr])

    def compiled_arrays(
        self, *, record_qpos: bool, max_torque: float, max_joint_speed: float,
        max_loop_closure_error: float, torque_limit: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
        """This plant as the compiled loop's arrays ``(ints, floats, loop_rows)``.

        Layouts: `delta_arc.sim.compiled_loop.PLANT_INT_FIELDS` and ``PLANT_FLOAT_FIELDS``;
        ``torque_limit`` is inf for none.
        """
        from delta_arc.sim.compiled_loop import PLANT_FLOAT_FIELDS, PLANT_INT_FIELDS

        ints = {
            **{f"qadr{j}": self._qadr[j] for j in range(3)},
            **{f"dadr{j}": self._dadr[j] for j in range(3)},
            **{f"slide_qadr{j}": self._slide_qadr[j] for j in range(3)},
            **{f"ctrl{j}": self._ctrl[j] for j in range(3)},
            "platform_body": self._platform,
            "record_qpos": int(record_qpos),
        }
        floats = {
            "mass0": self._mass0,
            **{f"inertia0_{a}": self._inertia0[j] for j, a in enumerate("xyz")},
            **{f"slide_origin_{a}": self._slide_origin[j] for j, a in enumerate("xyz")},
            "max_torque": max_torque,
            "max_joint_speed": max_joint_speed,
            "max_loop_closure_error": max_loop_closure_error,
            "torque_limit": torque_limit,
            "physics_dt": self.physics_dt,
        }
        return (
            np.array([ints[n] for n in PLANT_INT_FIELDS], dtype=np.int64),
            np.array([floats[n] for n in PLANT_FLOAT_FIELDS], dtype=float),
            np.asarray(self._loop_rows, dtype=np.int64),
        )

    # --- monitoring ------------------------------------------------------------------------------

    def loop_closure_error(self) -> float:
        """Largest distance between a rod end and its platform anchor, current state [m]."""
        mujoco.mj_kinematics(self.model, self.data)
        xpos = self.data.site_xpos
        gap = xpos[self._rod_ends] - xpos[self._anchors]
        return float(math.sqrt(np.max(np.einsum("ij,ij->i", gap, gap))))

    def last_loop_closure_error(self) -> float:
        """`loop_closure_error` as of the start of the last physics step (no extra kinematics).

        MuJoCo's equality residuals ``efc_pos`` from the last ``mj_step``: one physics step
        stale, and cheap enough to log every control tick [m].
        """
        d = self.data
        if self._closure_cache[0] != d.time:
            worst = float(closure_error(d.efc_pos, self._loop_rows))
            self._closure_cache = (d.time, worst)
        return self._closure_cache[1]

    def site_platform_pos(self) -> np.ndarray:
        """(3,) platform centre site position from the body tree (after `loop_closure_error`)."""
        return self.data.site_xpos[self._platform_site].copy()

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far: name -> count (empty when none)."""
        out = {}
        for k, w in enumerate(self.data.warning):
            if w.number:
                out[mujoco.mjtWarning(k).name] = int(w.number)
        return out

    def is_finite(self) -> bool:
        """Whether qpos and qvel are all finite (a sum is non-finite if any element is)."""
        return math.isfinite(float(self.data.qpos.sum()) + float(self.data.qvel.sum()))


@kernel
def closure_error(efc_pos, loop_rows):  # pragma: no cover - compiled
    """Largest rod-end / anchor gap among the loop-closure equality rows of ``efc_pos`` [m]."""
    worst = 0.0
    for i in range(0, loop_rows.shape[0], 3):
        g0, g1, g2 = efc_pos[loop_rows[i]], efc_pos[loop_rows[i + 1]], efc_pos[loop_rows[i + 2]]
        gap2 = g0 * g0 + g1 * g1 + g2 * g2
        if gap2 > worst or gap2 != gap2:  # a nan becomes and stays the result
            worst = gap2
    return math.sqrt(worst)
