"""Nominal dynamics in the actuated coordinates: M(delta), C(delta, delta_dot), G(delta) of eq. 3.

Two models behind one interface:

- `PinocchioNominal` derives them from the same MJCF the plant simulates. For given delta it
  completes the closed chain in closed form, builds the map ``q_dot = S delta_dot`` from the
  loop-closure constraint Jacobian K (rod-end minus anchor site Jacobians, K S = 0) and reduces:
  ``M = S^T M_q S``, ``C = S^T (M_q S_dot + C_q S)``, ``G = S^T g_q``, with
  ``S_dot = -[0; K_p^-1 K_dot S]`` (K_p: the passive columns). Every rigid-body quantity comes from
  Pinocchio (crba, computeCoriolisMatrix, computeGeneralizedGravity, frame Jacobians and their
  time variation). The reduced C keeps the skew-symmetry of M_dot - 2 C.
- `LumpedNominal` is the paper's Appendix-A model (vectorised numpy for batches, plain floats for
  one configuration).

The mapping between MuJoCo qpos and Pinocchio q lives here (`ConfigurationMap`): the joint order
is the same in both engines (one joint per body), only the ball joint's quaternion differs
(MuJoCo w, x, y, z; Pinocchio x, y, z, w); no hinge uses ``ref``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from abc import ABC, abstractmethod
from collections.abc import Iterable
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.linalg import lapack as _lapack

from delta_arc import kernels, mjcf
from delta_arc.errors import ConfigurationOutsideWorkspace, ModelError
from delta_arc.geometry import GRAVITY, DeltaGeometry, vec3


class DynamicsTerms(NamedTuple):
    """M, C, G at one configuration.

    Attributes:
        mass_matrix: (3, 3) M [kg m^2].
        coriolis: (3, 3) C [kg m^2 / s], with C delta_dot the Coriolis/centrifugal torque.
        gravity: (3,) G [N m].
    """

    mass_matrix: np.ndarray
    coriolis: np.ndarray
    gravity: np.ndarray


class NominalModel(ABC):
    """A nominal model of eq. 3 in the active joint angles.

    Attributes:
        geometry: The robot's dimensions and masses.
        platform_mass: The platform (payload) mass mo the model assumes [kg].
    """

    geometry: DeltaGeometry
    platform_mass: float

    @property
    @abstractmethod
    def name(self) -> str:
        """Short identifier, e.g. ``"pinocchio-lumped"``."""

    @abstractmethod
    def terms(self, delta, delta_dot) -> DynamicsTerms:
        """M, C and G at one configuration.

        Args:
            delta: (3,) active joint angles [rad].
            delta_dot: (3,) active joint rates [rad/s].

        Returns:
            The three terms.

        Raises:
            ShapeError: For inputs not of shape (3,).
            ConfigurationOutsideWorkspace: For angles outside the joint range, too close to a
                singularity, or with no assembly.
        """

    def mass_matrix(self, delta) -> np.ndarray:
        """(3, 3) M(delta) [kg m^2]."""
        return self.terms(delta, np.zeros(3)).mass_matrix

    def coriolis(self, delta, delta_dot) -> np.ndarray:
        """(3, 3) C(delta, delta_dot) [kg m^2 / s]."""
        return self.terms(delta, delta_dot).coriolis

    def gravity(self, delta) -> np.ndarray:
        """(3,) G(delta) [N m]."""
        return self.terms(delta, np.zeros(3)).gravity

    def bias(self, delta, delta_dot) -> np.ndarray:
        """(3,) h = C delta_dot + G [N m]."""
        t = self.terms(delta, delta_dot)
        return t.coriolis @ np.asarray(delta_dot, dtype=float) + t.gravity

    def inverse_dynamics(self, delta, delta_dot, delta_ddot) -> np.ndarray:
        """(3,) tau = M delta_ddot + C delta_dot + G [N m] (no friction or disturbance)."""
        t = self.terms(delta, delta_dot)
        rate = np.asarray(delta_dot, dtype=float)
        return t.mass_matrix @ vec3("delta_ddot", delta_ddot) + t.coriolis @ rate + t.gravity

    def inertia_bound(self, configurations: Iterable) -> float:
        """kappa0 = max |M(delta)|_2 over the given configurations [kg m^2] (Assumption 2)."""
        norms = [np.linalg.norm(self.mass_matrix(d), 2) for d in configurations]
        if not norms:
            raise ValueError("inertia_bound needs at least one configuration")
        return float(max(norms))


def kappa0_estimates(
    model: NominalModel | None = None, samples: int = 20000, seed: int = 0
) -> dict[str, float]:
    """The bound kappa0 >= |M|_2 (Assumption 2) over the paper's path and the workspace.

    Args:
        model: Nominal model (the paper's lumped one by default).
        samples: Random points drawn in the box [-0.2, 0.2]^2 x [-0.5, -0.25] m; the reachable
            ones are kept.
        seed: Seed of the draw.

    Returns:
        ``{"path": ..., "workspace": ...}`` [kg m^2]; the paper takes 0.1.
    """
    from delta_arc.trajectory import Helix

    model = model or LumpedNominal()
    g = model.geometry
    path = Helix().joints(np.linspace(0.0, 10.0, 1001), g).delta
    rng = np.random.default_rng(seed)
    box = np.column_stack(
        [
            rng.uniform(-0.2, 0.2, samples),
            rng.uniform(-0.2, 0.2, samples),
            rng.uniform(-0.5, -0.25, samples),
        ]
    )
    reachable = g.inverse_kinematics(box[g.is_reachable(box)])
    if isinstance(model, LumpedNominal):  # batched: the whole workspace in one call
        mass = model.terms_batch(reachable, np.zeros_like(reachable)).mass_matrix
        workspace = float(np.linalg.norm(mass, 2, axis=(-2, -1)).max())
    else:
        workspace = model.inertia_bound(reachable)
    return {"path": model.inertia_bound(path), "workspace": workspace}


# --- the paper's lumped model --------------------------------------------------------------------


class LumpedNominal(NominalModel):
    """The paper's Appendix-A model.

    ``M = (ma/3 + mp/2) la^2 I + (mo + 3/2 mp) J^T J``, ``C = (mo + 3/2 mp) J^T J_dot``,
    ``G_i = -(ma/2 + mp/2) g la cos(delta_i) + [J^T (mo + 3/2 mp) (0, 0, g)]_i``: the gradient of
    the potential energy of that mass distribution (signs lost in the extracted text restored).

    Args:
        geometry: Dimensions and masses; the paper's when omitted.
        platform_mass: Payload mo [kg]; ``geometry.mo`` when omitted.
        gravity: g [m/s^2].
    """

    def __init__(
        self,
        geometry: DeltaGeometry | None = None,
        platform_mass: float | None = None,
        gravity: float = GRAVITY,
    ) -> None:
        self.geometry = geometry or DeltaGeometry()
        g = self.geometry
        self.platform_mass = float(g.mo if platform_mass is None else platform_mass)
        self.gravity_accel = float(gravity)
        self._arm_inertia = (g.ma / 3 + g.mp / 2) * g.la**2
        self._arm_gravity = (g.ma / 2 + g.mp / 2) * self.gravity_accel * g.la
        self._kernel = g.scalar()

    @property
    def name(self) -> str:
        """``"lumped"``."""
        return "lumped"

    def _moving_mass(self, platform_mass: float | None) -> float:
        mo = self.platform_mass if platform_mass is None else platform_mass
        return mo + 1.5 * self.geometry.mp

    def terms(self, delta, delta_dot, platform_mass: float | None = None) -> DynamicsTerms:
        """M, C, G at one configuration (see `NominalModel.terms`).

        Args:
            delta: (3,) active joint angles [rad].
            delta_dot: (3,) active joint rates [rad/s].
            platform_mass: Payload to use instead of the model's (the ``ode`` plant's mo(t)).
        """
        d, dd = vec3("delta", delta), vec3("delta_dot", delta_dot)
        mass, cor, grav = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
        lump = self.params(platform_mass)
        status = kernels.lumped_terms(d, dd, self._kernel.params, lump, mass, cor, grav)
        if status:
            raise self._kernel.error(status, d)
        return DynamicsTerms(mass, cor, grav)

    def params(self, platform_mass: float | None = None) -> np.ndarray:
        """The kernel's ``lump`` array: arm inertia, arm gravity, moving mass, g."""
        m = self._moving_mass(platform_mass)
        return np.array([self._arm_inertia, self._arm_gravity, m, self.gravity_accel])

    def terms_batch(self, delta, delta_dot, platform_mass=None) -> DynamicsTerms:
        """M, C, G for a batch of configurations (numpy, shapes (..., 3, 3) and (..., 3)).

        Args:
            delta: (..., 3) active joint angles [rad].
            delta_dot: (..., 3) active joint rates [rad/s].
            platform_mass: Payload, scalar or (...) [kg]; the model's when omitted.
        """
        g = self.geometry
        d = np.asarray(delta, dtype=float)
        jac, jac_dot = g.jacobian_and_rate(d, np.asarray(delta_dot, dtype=float))
        mo = self.platform_mass if platform_mass is None else np.asarray(platform_mass, float)
        m = np.asarray(mo + 1.5 * g.mp)[..., None, None]
        jt = np.swapaxes(jac, -1, -2)
        mass = self._arm_inertia * np.eye(3) + m * (jt @ jac)
        cor = m * (jt @ jac_dot)
        grav = -self._arm_gravity * np.cos(d) + m[..., 0] * self.gravity_accel * jac[..., 2, :]
        return DynamicsTerms(mass, cor, grav)


# --- Pinocchio -----------------------------------------------------------------------------------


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
    """Nominal model derived with Pinocchio from the robot MJCF, reduced to the active joints.

    Args:
        variant: Mass variant of the committed model (``"lumped"`` by default: the paper's
            distribution; ``"distributed"`` gives the plant's own masses).
        platform_mass: Payload mo the model assumes [kg]; ``geometry.mo`` when omitted.
        geometry: The geometry the model was generated from.
        path: An explicit robot MJCF instead of the committed one.

    Raises:
        ModelError: If the file does not load or lacks the expected joints, sites or loops.
    """

    def __init__(
        self,
        variant: str = "lumped",
        platform_mass: float | None = None,
        geometry: DeltaGeometry | None = None,
        path: str | Path | None = None,
    ) -> None:
        import pinocchio as pin

        self._pin = pin
        self.geometry = geometry or DeltaGeometry()
        self.variant = variant
        self.path = Path(path) if path is not None else mjcf.model_path(variant, scene=False)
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
        mass = base.mass + (float(platform_mass) - self.geometry.mo)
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

    def constraint_jacobian(self, q: np.ndarray, rate: np.ndarray | None = None) -> np.ndarray:
        """Loop-closure Jacobian K (18, nv), or its time variation along ``rate`` if given.

        Rows: rod-end minus anchor linear Jacobians (world-aligned) of each loop, so K q_dot is
        the rate at which each rod end drifts from its anchor.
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

    def reduction(self, delta, delta_dot, q: np.ndarray | None = None):
        """q, S (nv, 3) and S_dot (nv, 3) at a configuration.

        Args:
            delta: (3,) active joint angles [rad].
            delta_dot: (3,) active joint rates [rad/s].
            q: The completed configuration, if already known.

        Returns:
            ``(q, S, S_dot)`` with q_dot = S delta_dot and q_ddot = S delta_ddot + S_dot delta_dot.
        """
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

        See `kernels.export_pinocchio`; rebuilt after `set_platform_mass`.
        """
        if self._compiled is None:
            self._compiled = kernels.export_pinocchio(self)
        return self._compiled

    def terms_compiled(self, delta, delta_dot) -> DynamicsTerms:
        """`terms` from the compiled twin of the reduction (`kernels.pin_terms`), not Pinocchio.

        Equal to `terms` to rounding (tested); the compiled loop evaluates this.
        """
        d, dd = vec3("delta", delta), vec3("delta_dot", delta_dot)
        mass, cor, grav = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
        ints, floats = self.compiled_arrays()
        geo = self.geometry.scalar().params
        status = kernels.pin_terms(d, dd, geo, ints, floats, mass, cor, grav)
        if status == kernels.STATUS_SINGULAR:
            raise ConfigurationOutsideWorkspace(d, "the loop-closure Jacobian is singular")
        if status:
            raise self.geometry.scalar().error(status, d)
        return DynamicsTerms(mass, cor, grav)

    def terms(self, delta, delta_dot) -> DynamicsTerms:
        """M, C, G at one configuration (see `NominalModel.terms`)."""
        pin, model, data = self._pin, self.model, self.data
        d, dd = vec3("delta", delta), vec3("delta_dot", delta_dot)
        kernel = self.geometry.scalar()
        p, rows = kernel.forward(d)
        kernel.check(d, rows)
        q, s, s_dot = self.reduction(d, dd, self.configuration(d, p, rows))
        v = s @ dd
        mass_q = pin.crba(model, data, q)
        coriolis_q = pin.computeCoriolisMatrix(model, data, q, v)
        gravity_q = pin.computeGeneralizedGravity(model, data, q)
        st = s.T
        mass_s = mass_q @ s
        return DynamicsTerms(st @ mass_s, st @ (mass_q @ s_dot + coriolis_q @ s), st @ gravity_q)
