"""The nominal model derived with Pinocchio from a robot's MJCF, reduced to the actuated joints.

For given actuated positions it completes the closed chain, builds the map
``q_dot = S qa_dot`` from the loop-closure constraint Jacobian K (first minus second point
Jacobians of each connect, K S = 0) and reduces: ``M = S^T M_q S``, ``C = S^T (M_q S_dot + C_q S)``,
``G = S^T g_q``, with ``S_dot = -[0; K_p^+ K_dot S]`` (K_p: the passive columns; the
pseudo-inverse, as a planar loop closed by a 3-D connect gives dependent rows). Every
rigid-body quantity comes from Pinocchio (crba, computeCoriolisMatrix, computeGeneralizedGravity,
frame Jacobians and their time variation). The reduced C keeps the skew-symmetry of
M_dot - 2 C. Its compiled form is the twin in `delta_arc.dynamics.nominal.pinocchio_twin`.

`PinocchioNominal(robot)` takes any `delta_arc.robot.Robot`: its Pinocchio model is built from
MuJoCo's compiled model (`pinocchio_model.build_from_mujoco`) and the chain is completed by
Newton (`Robot.complete`). The Delta (``PinocchioNominal("lumped")``, or a
`delta_arc.robot.delta.DeltaRobot`) keeps its fast path, `DeltaPinocchioNominal`: the model from
Pinocchio's MJCF parser (its file is written for it and checked against MuJoCo's masses in the
tests), the chain completed in closed form.

For the Delta, the mapping between MuJoCo qpos and Pinocchio q lives here (`ConfigurationMap`):
the joint order is the same in both engines (one joint per body), only the ball joint's
quaternion differs (MuJoCo w, x, y, z; Pinocchio x, y, z, w); no hinge uses ``ref``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from delta_arc import _validate as v
from delta_arc.dynamics.nominal import pinocchio_twin as twin
from delta_arc.dynamics.nominal.base import CompiledNominal, DynamicsTerms, NominalModel
from delta_arc.dynamics.nominal.pinocchio_model import build_from_mujoco
from delta_arc.errors import (
    ConfigError,
    ConfigurationOutsideWorkspace,
    ModelError,
    ShapeError,
    UnassemblableConfiguration,
    UnknownNameError,
)
from delta_arc.robot import mjcf
from delta_arc.robot.base import Robot
from delta_arc.robot.delta import DeltaRobot
from delta_arc.robot.geometry import DeltaGeometry, vec3


class ConfigurationMap:
    """Index bookkeeping between MuJoCo qpos / qvel and Pinocchio q / v, by joint name.

    Both engines order the joints identically (one joint per body); the ball joint's quaternion is
    w, x, y, z in MuJoCo and x, y, z, w in Pinocchio. Velocities share one layout.

    Args:
        pin_model: The Pinocchio model.
    """

    def __init__(self, pin_model) -> None:
        import pinocchio as pin

        names = list(pin_model.names)
        self.nq, self.nv = pin_model.nq, pin_model.nv
        self.joint_q = {}
        self.joint_v = {}
        for name in _expected_joints():
            if name not in names:
                raise ModelError("<pinocchio model>", f"no joint named {name!r}")
            jid = names.index(name)
            self.joint_q[name] = int(pin_model.idx_qs[jid])
            self.joint_v[name] = int(pin_model.idx_vs[jid])
        ball = names.index(mjcf.PLATFORM_BALL)
        if pin_model.nqs[ball] != 4 or not isinstance(
            pin_model.joints[ball].extract(), pin.JointModelSpherical
        ):
            raise ModelError("<pinocchio model>", f"{mjcf.PLATFORM_BALL} is not a ball joint")
        self.ball_q = self.joint_q[mjcf.PLATFORM_BALL]

    def mujoco_to_pinocchio(self, qpos: np.ndarray) -> np.ndarray:
        """Pinocchio q from a MuJoCo qpos of the same model (quaternion reordered)."""
        q = np.array(qpos, dtype=float)
        b = self.ball_q
        q[b : b + 4] = qpos[[b + 1, b + 2, b + 3, b]]
        return q

    def pinocchio_to_mujoco(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo qpos from a Pinocchio q (quaternion reordered)."""
        qpos = np.array(q, dtype=float)
        b = self.ball_q
        qpos[b : b + 4] = q[[b + 3, b, b + 1, b + 2]]
        return qpos


def _expected_joints() -> list[str]:
    names = []
    for i in mjcf.ARMS:
        names.append(mjcf.active_joint(i))
        for side in mjcf.SIDES:
            names.extend(mjcf.rod_joints(i, side))
    return [*names, *mjcf.PLATFORM_SLIDES, mjcf.PLATFORM_BALL]


def _mjcf_gravity(path: Path) -> np.ndarray:
    option = ET.parse(path).getroot().find("option")
    text = option.get("gravity") if option is not None else None
    return np.array([float(x) for x in text.split()]) if text else np.array([0.0, 0.0, -9.81])


class PinocchioNominal(NominalModel):
    """Nominal model derived with Pinocchio from a robot's MJCF, reduced to its actuated joints.

    ``PinocchioNominal(robot)`` for any `Robot`; the Delta's forms
    (``PinocchioNominal("lumped", geometry=...)``, ``PinocchioNominal(DeltaRobot(...))``) give
    its fast path, `DeltaPinocchioNominal`.

    Args:
        robot: The robot (a `Robot`), or the Delta's mass variant (see `DeltaPinocchioNominal`).
        platform_mass: The Delta's forms only.
        geometry: The Delta's forms only.
        path: The Delta's forms only.
        payload_body: A body that carries a payload (`set_payload`).
        payload_mass: The payload [kg].

    Raises:
        ModelError: If the robot's model has a joint the reduction cannot take.
    """

    geometry: DeltaGeometry | None  # type: ignore[assignment]

    def __new__(cls, robot: Robot | str = "lumped", *args, **kwargs):  # noqa: D102
        # The Delta's forms (a variant name or a DeltaRobot) build its fast path.
        if cls is PinocchioNominal and isinstance(robot, (str, DeltaRobot)):
            cls = DeltaPinocchioNominal
        return super().__new__(cls)

    def __init__(
        self,
        robot: Robot | str = "lumped",
        platform_mass: float | None = None,
        geometry: DeltaGeometry | None = None,
        path: str | Path | None = None,
        payload_body: str | None = None,
        payload_mass: float = 0.0,
    ) -> None:
        import pinocchio as pin

        if not isinstance(robot, Robot):
            raise ModelError(robot, "PinocchioNominal takes a Robot (delta_arc.Robot.from_mjcf)")
        for name, given in (("platform_mass", platform_mass), ("geometry", geometry),
                            ("path", path)):  # fmt: skip
            if given is not None:
                raise ConfigError(name, given, "None: it belongs to the Delta's forms only")
        self._pin = pin
        self.robot = robot
        self.path = robot.path
        self.geometry = None
        self.platform_mass = 0.0
        self.model, frames, self.map, self._bodies = build_from_mujoco(
            robot.model, robot._loop_points, robot.path
        )
        self._inertias0 = [y.copy() for y in self.model.inertias]
        self.payload_body: str | None = None
        self.data = self.model.createData()
        self._frame_list = list(frames)
        self._nrows = 3 * (len(frames) // 2)
        self._active_v = np.asarray(robot.dof_adr)
        self._passive_v = np.asarray(robot.passive_dofs)
        self._compiled: tuple[np.ndarray, np.ndarray] | None = None
        if payload_body is not None:
            self.set_payload(payload_body, payload_mass)

    @property
    def name(self) -> str:
        """``"pinocchio-<robot name>"``."""
        return f"pinocchio-{self.robot.name}"

    def set_payload(self, body: str, mass: float) -> None:
        """Puts a payload of ``mass`` [kg] on ``body`` (replacing any earlier payload).

        The payload shares the body's centre of mass and its inertia scales with the mass, as
        the Delta's platform mass does (`DeltaPinocchioNominal.set_platform_mass`).

        Raises:
            UnknownNameError: For a body the robot does not have.
            ConfigError: For a negative mass.
        """
        pin = self._pin
        if body not in self._bodies:
            raise UnknownNameError("payload body", body, sorted(self._bodies))
        if not mass >= 0.0:
            raise ConfigError("payload_mass", mass, ">= 0 [kg]")
        for k, y in enumerate(self._inertias0):
            self.model.inertias[k] = y.copy()
        joint, placement, own = self._bodies[body]
        ratio = mass / own.mass if own.mass > 0.0 else 0.0
        extra = pin.Inertia(float(mass), own.lever, own.inertia * ratio)
        self.model.inertias[joint] = self.model.inertias[joint] + placement.act(extra)
        self.payload_body, self.platform_mass = body, float(mass)
        self._compiled = None  # the exported model carries the inertias

    @property
    def n_actuated(self) -> int:
        """Number of actuated joints n (the size of M, C, G)."""
        return len(self._active_v)

    def _vector(self, name: str, x) -> np.ndarray:
        arr = np.asarray(x, dtype=float)
        if arr.shape != (self.n_actuated,):
            raise ShapeError(name, arr.shape, (self.n_actuated,))
        return arr

    def configuration(self, q_act) -> np.ndarray:
        """Pinocchio q (nq,) of the closed chain at the actuated positions (`Robot.complete`)."""
        return self.map.mujoco_to_pinocchio(self.robot.complete(q_act))

    def constraint_jacobian(self, q: np.ndarray, rate: np.ndarray | None = None) -> np.ndarray:
        """Loop-closure Jacobian K (3 L, nv), or its time variation along ``rate`` if given.

        Rows: first minus second point linear Jacobians (world-aligned) of each loop, so
        K q_dot is the rate at which each loop's points drift apart.
        """
        pin, model, data = self._pin, self.model, self.data
        if rate is None:
            pin.computeJointJacobians(model, data, q)
            get = pin.getFrameJacobian
        else:
            pin.computeJointJacobiansTimeVariation(model, data, q, rate)
            get = pin.getFrameJacobianTimeVariation
        pin.updateFramePlacements(model, data)
        lwa = pin.LOCAL_WORLD_ALIGNED
        jac = np.array([get(model, data, f, lwa) for f in self._frame_list])
        return (jac[0::2, :3] - jac[1::2, :3]).reshape(self._nrows, model.nv)

    def reduction(self, q_act, qa_dot, q: np.ndarray | None = None):
        """q, S (nv, n) and S_dot (nv, n) at a configuration (least squares on K_p).

        Returns:
            ``(q, S, S_dot)`` with q_dot = S qa_dot and q_ddot = S qa_ddot + S_dot qa_dot.
        """
        if q is None:
            q = self.configuration(q_act)
        act, pas = self._active_v, self._passive_v
        k = self.constraint_jacobian(q)
        pinv = np.linalg.pinv(k[:, pas])
        s = np.zeros((self.model.nv, len(act)))
        s[act, np.arange(len(act))] = 1.0
        s[pas] = -pinv @ k[:, act]
        k_dot = self.constraint_jacobian(q, s @ np.asarray(qa_dot, dtype=float))
        s_dot = np.zeros_like(s)
        s_dot[pas] = -pinv @ (k_dot @ s)
        return q, s, s_dot

    def _reduced(self, q, s, s_dot, rate) -> DynamicsTerms:
        pin, model, data = self._pin, self.model, self.data
        v = s @ rate
        mass_q = pin.crba(model, data, q)
        coriolis_q = pin.computeCoriolisMatrix(model, data, q, v)
        gravity_q = pin.computeGeneralizedGravity(model, data, q)
        st = s.T
        mass_s = mass_q @ s
        return DynamicsTerms(st @ mass_s, st @ (mass_q @ s_dot + coriolis_q @ s), st @ gravity_q)

    def terms(self, delta, delta_dot) -> DynamicsTerms:
        """M (n, n), C (n, n), G (n,) at actuated positions and rates (Pinocchio).

        Raises:
            ShapeError: For inputs not of shape (n,).
            UnassemblableConfiguration: Where the loops do not close.
        """
        qa, rate = self._vector("q_act", delta), self._vector("qa_dot", delta_dot)
        q, s, s_dot = self.reduction(qa, rate)
        return self._reduced(q, s, s_dot, rate)

    def compiled_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """This model as the ``(ints, floats)`` arrays of its compiled twin."""
        if self._compiled is None:
            self._compiled = twin.export_robot(self)
        return self._compiled

    def compiled(self) -> CompiledNominal:
        """The compiled twin (`pinocchio_twin.robot_terms`) on this model's arrays."""
        return self._form(twin.robot_terms, lambda floats: floats)

    def _form(self, kernel: Any, fparams: Callable[[np.ndarray], np.ndarray]) -> CompiledNominal:
        """``kernel`` on this model's arrays, built once per export (and geometry).

        `terms` runs through it at every call (the ode plant a dozen times a control period):
        the form is what the arrays give, so it is kept until they (or the geometry) are
        replaced.
        """
        ints, floats = self.compiled_arrays()
        key = (ints, floats, getattr(self, "geometry", None))
        cached = self.__dict__.get("_compiled_form")
        if cached is None or any(a is not b for a, b in zip(cached[0], key, strict=True)):
            cached = (key, CompiledNominal(kernel, fparams(floats), ints))
            self._compiled_form = cached
        return cached[1]

    def status_error(self, status: int, delta) -> ConfigurationOutsideWorkspace:
        """The twin's codes: loops that do not close, a singular loop-closure Jacobian."""
        if status == twin.STATUS_NOT_CLOSED:
            return UnassemblableConfiguration(delta, "the loops do not close")
        if status == twin.STATUS_SINGULAR:
            return ConfigurationOutsideWorkspace(delta, "the loop-closure Jacobian is singular")
        return ConfigurationOutsideWorkspace(delta, f"status {status} of the compiled model")

    def terms_compiled(self, delta, delta_dot) -> DynamicsTerms:
        """`terms` from the compiled twin, not Pinocchio (equal to rounding, tested)."""
        d, dd = self._vector("q_act", delta), self._vector("qa_dot", delta_dot)
        status, terms = self.compiled().evaluate(d, dd)
        if status:
            raise self.status_error(status, d)
        return terms


class DeltaPinocchioNominal(PinocchioNominal):
    """The Delta's Pinocchio nominal model: its MJCF parsed by Pinocchio, closed-form completion.

    Args:
        variant: The Delta's `DeltaRobot`, or the mass variant of the committed model
            (``"lumped"`` by default: the paper's distribution; ``"distributed"`` gives the
            plant's own masses).
        platform_mass: Payload mo the model assumes [kg]; ``geometry.mo`` when omitted.
        geometry: The geometry the model was generated from.
        path: An explicit robot MJCF instead of the committed one.

    Raises:
        ModelError: If the file does not load or lacks the expected joints, sites or loops.
    """

    geometry: DeltaGeometry

    def __init__(
        self,
        variant: str | DeltaRobot = "lumped",
        platform_mass: float | None = None,
        geometry: DeltaGeometry | None = None,
        path: str | Path | None = None,
    ) -> None:
        import pinocchio as pin

        robot: DeltaRobot | None = None
        if isinstance(variant, DeltaRobot):
            robot = variant
            variant = robot.variant
            geometry, path = robot.geometry, robot.path
        self.robot = robot  # type: ignore[assignment]  # None: a variant name needs no Robot
        self._pin = pin
        self.geometry = geometry or DeltaGeometry()
        self.variant = variant
        self.path = (
            Path(path)
            if path is not None
            else mjcf.model_path(variant, scene=False, geometry=self.geometry)
        )
        if not self.path.is_file():
            raise ModelError(self.path, "no such file")
        try:
            model, points, _ = pin.buildModelAndConstraintsFromMJCF(str(self.path))
        except Exception as exc:  # the parser raises plain RuntimeError/ValueError
            raise ModelError(self.path, f"Pinocchio cannot load it: {exc}") from None
        if len(points) != len(mjcf.LOOPS):
            raise ModelError(
                self.path, f"expected {len(mjcf.LOOPS)} loop-closure connects, found {len(points)}"
            )
        try:
            self.map = ConfigurationMap(model)
        except ModelError as exc:
            raise ModelError(self.path, exc.problem) from None
        model.gravity.linear = _mjcf_gravity(self.path)
        self.model = model
        self.data = model.createData()
        self._frames = []
        for i in mjcf.ARMS:
            for side in mjcf.SIDES:
                pair = []
                for site in (mjcf.rod_end_site(i, side), mjcf.anchor_site(i, side)):
                    if not model.existFrame(site):
                        raise ModelError(self.path, f"no site named {site!r}")
                    pair.append(model.getFrameId(site))
                self._frames.append(tuple(pair))
        platform = model.getJointId(mjcf.PLATFORM_BALL)
        self._platform_joint = platform
        self._platform_inertia0 = model.inertias[platform].copy()
        self._compiled: tuple[np.ndarray, np.ndarray] | None = None
        self.platform_mass = self.geometry.mo
        self.set_platform_mass(self.geometry.mo if platform_mass is None else platform_mass)
        self._build_indices()

    @property
    def name(self) -> str:
        """``"pinocchio-<variant>"``."""
        return f"pinocchio-{self.variant}"

    def set_platform_mass(self, platform_mass: float) -> None:
        """Changes the payload mo the model assumes [kg] (inertia scaled with the body mass)."""
        pin = self._pin
        base = self._platform_inertia0
        platform_mass = v.positive("platform_mass", platform_mass)
        mass = base.mass + (platform_mass - self.geometry.mo)
        if mass <= 0.0:
            raise ModelError(self.path, f"platform mass {platform_mass} leaves a non-positive body")
        self.model.inertias[self._platform_joint] = pin.Inertia(
            mass, base.lever, base.inertia * (mass / base.mass)
        )
        self.platform_mass = float(platform_mass)
        self._compiled = None  # the exported model carries the inertias

    def _build_indices(self) -> None:
        m = self.map
        self._active_v = np.array([m.joint_v[n] for n in mjcf.ACTIVE_JOINTS])
        self._passive_v = np.setdiff1d(np.arange(m.nv), self._active_v)
        self._q_template = [0.0] * m.nq
        self._q_template[m.ball_q + 3] = 1.0  # identity quaternion, x y z w
        self._iq_active = [m.joint_q[n] for n in mjcf.ACTIVE_JOINTS]
        self._iq_rods = [
            [tuple(m.joint_q[n] for n in mjcf.rod_joints(i, side)) for side in mjcf.SIDES]
            for i in mjcf.ARMS
        ]
        self._iq_slides = [m.joint_q[n] for n in mjcf.PLATFORM_SLIDES]
        g = self.geometry
        self._p0 = g.forward_kinematics(np.zeros(3)).tolist()
        self._a0 = mjcf.rod_zero_pitch(g)
        self._cos_alpha = g.scalar()._cos_alpha
        self._sin_alpha = g.scalar()._sin_alpha
        self._nrows = 3 * len(self._frames)
        self._frame_list = [f for pair in self._frames for f in pair]
        self._s_template = np.zeros((m.nv, 3))
        self._s_template[self._active_v, np.arange(3)] = 1.0

    # --- configuration completion ----------------------------------------------------------------

    def configuration(self, delta, p=None, rows=None) -> np.ndarray:
        """Pinocchio q (nq,) of the closed chain at active angles delta (closed form).

        Args:
            delta: (3,) active joint angles [rad].
            p: Platform position, if already known (from the scalar kinematics kernel).
            rows: Forearm rows s_i = p - c_i, if already known.
        """
        if p is None or rows is None:
            p, rows = self.geometry.scalar().forward(delta)
        q = list(self._q_template)
        inv_lp = 1.0 / self.geometry.lp
        for k, d in enumerate(delta.tolist() if isinstance(delta, np.ndarray) else delta):
            d = float(d)
            q[self._iq_active[k]] = d
            ux, uy, uz = (x * inv_lp for x in rows[k])
            # Into the arm frame (Rz(alpha)^T), then the upper arm's frame (Ry(delta)^T).
            ca, sa = self._cos_alpha[k], self._sin_alpha[k]
            ax, ay = ca * ux + sa * uy, -sa * ux + ca * uy
            c, s = math.cos(d), math.sin(d)
            bx, bz = c * ax - s * uz, s * ax + c * uz
            roll = math.asin(max(-1.0, min(1.0, ay)))
            pitch = math.atan2(-bx, -bz) - self._a0
            for iq_pitch, iq_roll in self._iq_rods[k]:
                q[iq_pitch] = pitch
                q[iq_roll] = roll
        for k in range(3):
            q[self._iq_slides[k]] = p[k] - self._p0[k]
        return np.array(q)

    # --- reduction -------------------------------------------------------------------------------

    def reduction(self, delta, delta_dot, q: np.ndarray | None = None):
        """q, S (nv, 3) and S_dot (nv, 3) at a configuration.

        Args:
            delta: (3,) active joint angles [rad].
            delta_dot: (3,) active joint rates [rad/s].
            q: The completed configuration, if already known.

        Returns:
            ``(q, S, S_dot)`` with q_dot = S delta_dot and q_ddot = S delta_ddot + S_dot delta_dot.
        """
        from scipy.linalg import lapack as _lapack  # scipy loads on first use, not at import

        if q is None:
            q = self.configuration(delta)
        act, pas = self._active_v, self._passive_v
        k = self.constraint_jacobian(q)
        # K S = 0 with the active block of S the identity: S_p = -K_p^-1 K_a. LAPACK directly:
        # numpy's inv/solve cost ~10 us of call overhead on an 18 x 18 system.
        lu, piv, info = _lapack.dgetrf(k[:, pas])
        if info != 0:
            raise ConfigurationOutsideWorkspace(delta, "the loop-closure Jacobian is singular")
        s = self._s_template.copy()
        s[pas] = -_lapack.dgetrs(lu, piv, k[:, act])[0]
        # d/dt (K S) = 0: S_dot_p = -K_p^-1 K_dot S (the active block of S is constant).
        k_dot = self.constraint_jacobian(q, s @ np.asarray(delta_dot, dtype=float))
        s_dot = np.zeros_like(s)
        s_dot[pas] = -_lapack.dgetrs(lu, piv, k_dot @ s)[0]
        return q, s, s_dot

    def compiled_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """This model as the ``(ints, floats)`` arrays of its compiled twin.

        See `pinocchio_twin.export_pinocchio`; rebuilt after `set_platform_mass`.
        """
        if self._compiled is None:
            self._compiled = twin.export_pinocchio(self)
        return self._compiled

    def compiled(self) -> CompiledNominal:
        """The compiled twin (`pinocchio_twin.pin_model_terms`) on this model's arrays.

        Raises:
            ModelError: If the twin cannot take this model (joint types, sizes).
        """
        return self._form(
            twin.pin_model_terms,
            lambda floats: np.concatenate([self.geometry.scalar().params, floats]),
        )

    def status_error(self, status: int, delta) -> ConfigurationOutsideWorkspace:
        """Kinematics codes, or the twin's singular loop-closure Jacobian."""
        if status == twin.STATUS_SINGULAR:
            return ConfigurationOutsideWorkspace(delta, "the loop-closure Jacobian is singular")
        return NominalModel.status_error(self, status, delta)

    def terms_compiled(self, delta, delta_dot) -> DynamicsTerms:
        """`terms` from the compiled twin of the reduction, not Pinocchio.

        Equal to `terms` to rounding (tested); the compiled loop evaluates this.
        """
        return NominalModel.terms(self, delta, delta_dot)

    def terms(self, delta, delta_dot) -> DynamicsTerms:
        """M, C, G at one configuration (see `NominalModel.terms`)."""
        d, dd = vec3("delta", delta), vec3("delta_dot", delta_dot)
        kernel = self.geometry.scalar()
        p, rows = kernel.forward(d)
        kernel.check(d, rows)
        q, s, s_dot = self.reduction(d, dd, self.configuration(d, p, rows))
        return self._reduced(q, s, s_dot, dd)
