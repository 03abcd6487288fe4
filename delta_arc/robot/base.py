"""The robot protocol: any closed chain written in MJCF, its loops closed by ``<connect>``.

A `Robot` reads what MuJoCo compiled (bodies, joints, masses, the connect constraints) and
offers what a controller and a trajectory need in the actuated joints:

- loop completion (`Robot.complete`): the passive joints from the actuated ones, by Newton on
  the loops' residual (the connects' point gaps), least squares on the passive columns so that a
  planar loop closed by a 3-D connect (a rank-deficient Jacobian) needs nothing special;
- the velocity map ``q_dot = S qa_dot`` (`Robot.velocity_map`), forward kinematics of the
  end-effector site (`Robot.fk`), its Jacobian in the actuated rates (`Robot.fk_jacobian`) and
  numerical inverse kinematics (`Robot.ik`).

`Robot.from_mjcf` checks the model before anything runs: it loads, it has loops, the keyframe's
loops close, the actuated joints exist and their number is the mechanism's mobility. The Delta is
one robot among many (`delta_arc.robot.delta.DeltaRobot`), with its closed forms behind the same
methods.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from delta_arc.errors import (
    ConfigError,
    ModelError,
    ShapeError,
    UnassemblableConfiguration,
    UnknownNameError,
    UnreachablePoint,
)
from delta_arc.robot import loading

#: Largest loop residual accepted after completion [m].
CLOSURE_TOLERANCE = 1e-6
#: Newton stops when every residual is below this [m].
NEWTON_TOLERANCE = 1e-12
NEWTON_ITERATIONS = 50
#: Singular values below this fraction of the largest count as zero (rank of the loop Jacobian).
RANK_TOLERANCE = 1e-9
#: Inverse kinematics: largest end-effector error accepted [m].
IK_TOLERANCE = 1e-9


@dataclass(frozen=True)
class LoopPoint:
    """One side of a connect: a point fixed in a body.

    Attributes:
        body: MuJoCo body id.
        point: (3,) the point in the body's frame [m].
    """

    body: int
    point: tuple[float, ...]


def _names(model, kind, count: int) -> list[str]:
    import mujoco

    return [mujoco.mj_id2name(model, kind, i) or f"#{i}" for i in range(count)]


def loop_points(model, path) -> tuple[tuple[str, ...], tuple[tuple[LoopPoint, LoopPoint], ...]]:
    """Names and point pairs of the model's enabled connect constraints (site or body form)."""
    import mujoco

    names, pairs = [], []
    for e in loading.connect_ids(model):
        if not model.eq_active0[e]:
            continue
        if int(model.eq_objtype[e]) == int(mujoco.mjtObj.mjOBJ_SITE):
            sides = [
                LoopPoint(int(model.site_bodyid[s]), tuple(float(x) for x in model.site_pos[s]))
                for s in (model.eq_obj1id[e], model.eq_obj2id[e])
            ]
        else:
            data = model.eq_data[e]
            sides = [
                LoopPoint(int(model.eq_obj1id[e]), tuple(float(x) for x in data[0:3])),
                LoopPoint(int(model.eq_obj2id[e]), tuple(float(x) for x in data[3:6])),
            ]
        names.append(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_EQUALITY, e) or f"connect #{e}")
        pairs.append((sides[0], sides[1]))
    return tuple(names), tuple(pairs)


class Robot:
    """A closed-chain robot from its compiled MuJoCo model (see the module docstring).

    Build it with `Robot.from_mjcf`. Joint positions are MuJoCo's (``qpos``, hinge angles from
    the joint's ``ref``); the actuated coordinates ``q_act`` are the actuated joints' qpos values.

    Attributes:
        path: The MJCF file.
        model: Its compiled ``mujoco.MjModel`` with the constraint settings applied (treat as
            read-only; `load_model` gives a fresh one to step).
        constraint_settings: ``"tuned"`` or ``"as-written"`` (`delta_arc.robot.loading`).
        actuated_joints: Names of the actuated joints, in the order of ``q_act``.
        end_effector: Name of the end-effector site, or None.
        keyframe: Name of the keyframe the robot starts from (None: the model's qpos0).
        loops: Names of the connect constraints that close the loops.
        qpos_adr: (n,) qpos addresses of the actuated joints.
        dof_adr: (n,) dof addresses of the actuated joints.
        passive_dofs: (nv - n,) the other dofs.
        home_qpos: (nq,) the keyframe's configuration, its loops closed by `complete`.
        home: (n,) the keyframe's actuated positions [rad or m].
        mobility: Degrees of freedom of the closed chain at the keyframe (= n).
    """

    def __init__(
        self,
        path: str | Path,
        actuated: list[str] | tuple[str, ...] | None = None,
        end_effector: str | None = None,
        keyframe: str | None = "home",
        constraint_settings: str = "tuned",
        name: str | None = None,
    ) -> None:
        import mujoco

        self._mj = mujoco
        self.path = Path(path)
        self.constraint_settings = loading.check_settings(constraint_settings)
        self.model = loading.load_model(self.path, constraint_settings)
        m = self.model
        self.name = name or (m.names[: m.names.index(b"\0")].decode() or self.path.stem)
        self.loops, self._loop_points = loop_points(m, self.path)
        if not self.loops:
            raise ModelError(
                self.path,
                "no loop: a closed chain needs <equality><connect> constraints closing its loops",
            )
        self.actuated_joints = self._actuated(actuated)
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self.actuated_joints]
        self.qpos_adr = _readonly(np.array([m.jnt_qposadr[j] for j in jids], np.int64))
        self.dof_adr = _readonly(np.array([m.jnt_dofadr[j] for j in jids], np.int64))
        self.passive_dofs = _readonly(np.setdiff1d(np.arange(m.nv), self.dof_adr))
        self.end_effector = self._end_effector(end_effector)
        self.keyframe = keyframe
        self._data = mujoco.MjData(m)
        self.home_qpos = _readonly(self._close_keyframe(self._keyframe_qpos(keyframe)))
        self.home = _readonly(self.home_qpos[self.qpos_adr].copy())
        self.mobility = self._check_mobility()
        self._home_map = self.velocity_map(self.home_qpos)

    @classmethod
    def from_mjcf(
        cls,
        path: str | Path,
        actuated: list[str] | tuple[str, ...] | None = None,
        end_effector: str | None = None,
        keyframe: str | None = "home",
        constraint_settings: str = "tuned",
    ) -> Robot:
        """A robot from its MJCF file, checked before anything runs.

        Args:
            path: The robot's MJCF (or a scene including it).
            actuated: Names of the actuated joints; by default the joints the ``<actuator>``
                elements drive, in actuator order.
            end_effector: Name of the site whose position `fk` and `ik` use.
            keyframe: The keyframe the robot starts from; None for the model's ``qpos0``.
            constraint_settings: ``"tuned"`` (the project's rule, default) or ``"as-written"``.

        Raises:
            ModelError: The file does not load (MuJoCo's message), has no loop, its loops do
                not close at the keyframe, or its mobility is not the number of actuated joints.
            UnknownNameError: An actuated joint, the end-effector site or the keyframe does not
                exist (the valid names are listed).
            ConfigError: For unknown ``constraint_settings``.
        """
        return cls(path, actuated, end_effector, keyframe, constraint_settings)

    # --- checks at the door ----------------------------------------------------------------------

    def _actuated(self, actuated) -> tuple[str, ...]:
        mj, m = self._mj, self.model
        joints = _names(m, mj.mjtObj.mjOBJ_JOINT, m.njnt)
        if actuated is None:
            driven = [
                int(m.actuator_trnid[a, 0])
                for a in range(m.nu)
                if int(m.actuator_trntype[a]) == int(mj.mjtTrn.mjTRN_JOINT)
            ]
            if not driven:
                raise ModelError(
                    self.path,
                    "no actuator drives a joint: add <actuator><motor joint=...> elements or "
                    "name the actuated joints",
                )
            actuated = [joints[j] for j in driven]
        actuated = tuple(actuated)
        for name in actuated:
            if name not in joints:
                raise UnknownNameError("actuated joint", name, joints)
            jid = joints.index(name)
            if int(m.jnt_type[jid]) not in (
                int(mj.mjtJoint.mjJNT_HINGE),
                int(mj.mjtJoint.mjJNT_SLIDE),
            ):
                raise ConfigError("actuated", name, "hinge or slide joints (one dof each)")
        if len(set(actuated)) != len(actuated):
            raise ConfigError("actuated", list(actuated), "distinct joint names")
        return actuated

    def _end_effector(self, end_effector: str | None) -> str | None:
        if end_effector is None:
            return None
        mj, m = self._mj, self.model
        if mj.mj_name2id(m, mj.mjtObj.mjOBJ_SITE, end_effector) < 0:
            raise UnknownNameError("end-effector site", end_effector, self._site_names())
        self._ee_site = mj.mj_name2id(m, mj.mjtObj.mjOBJ_SITE, end_effector)
        return end_effector

    def _site_names(self) -> list[str]:
        return _names(self.model, self._mj.mjtObj.mjOBJ_SITE, self.model.nsite)

    def _keyframe_qpos(self, keyframe: str | None) -> np.ndarray:
        mj, m = self._mj, self.model
        if keyframe is None:
            return m.qpos0.copy()
        key = mj.mj_name2id(m, mj.mjtObj.mjOBJ_KEY, keyframe)
        if key < 0:
            raise UnknownNameError("keyframe", keyframe, _names(m, mj.mjtObj.mjOBJ_KEY, m.nkey))
        return m.key_qpos[key].copy()

    def _close_keyframe(self, qpos: np.ndarray) -> np.ndarray:
        where = f"keyframe {self.keyframe!r}" if self.keyframe else "qpos0"
        try:
            closed = self._newton(qpos[self.qpos_adr], qpos)
        except UnassemblableConfiguration as exc:
            raise ModelError(
                self.path,
                f"the loops cannot be closed at {where}: {exc.reason}; move the keyframe's "
                "passive joints near an assembled configuration",
            ) from None
        return closed

    def _check_mobility(self) -> int:
        jac = self.closure_jacobian(self.home_qpos)
        nv, n = self.model.nv, self.n_actuated
        mobility = nv - _rank(jac)
        if mobility != n:
            raise ModelError(
                self.path,
                f"the closed chain has mobility {mobility} at keyframe {self.keyframe!r} but "
                f"{n} actuated joint(s) ({', '.join(self.actuated_joints)}): actuate "
                f"{mobility} joints, or check the loops and joints",
            )
        if _rank(jac[:, self.passive_dofs]) != nv - n:
            raise ModelError(
                self.path,
                f"the actuated joints ({', '.join(self.actuated_joints)}) do not determine the "
                "passive ones at the keyframe: actuate other joints",
            )
        return mobility

    # --- sizes -----------------------------------------------------------------------------------

    @property
    def n_actuated(self) -> int:
        """Number of actuated joints n."""
        return len(self.actuated_joints)

    def load_model(self):
        """A fresh ``mujoco.MjModel`` of this robot's file, with its constraint settings."""
        return loading.load_model(self.path, self.constraint_settings)

    # --- loops -----------------------------------------------------------------------------------

    def _kinematics(self, qpos: np.ndarray):
        d = self._data
        d.qpos[:] = qpos
        self._mj.mj_kinematics(self.model, d)
        self._mj.mj_comPos(self.model, d)  # mj_jac reads the dofs' world axes from here
        return d

    def _world_point(self, d, side: LoopPoint) -> np.ndarray:
        return d.xpos[side.body] + d.xmat[side.body].reshape(3, 3) @ np.asarray(side.point)

    def closure_residual(self, qpos: np.ndarray) -> np.ndarray:
        """(3 L,) gap of each loop, first point minus second, world frame [m]."""
        d = self._kinematics(np.asarray(qpos, dtype=float))
        return self._residual(d)

    def _residual(self, d) -> np.ndarray:
        return np.concatenate(
            [self._world_point(d, a) - self._world_point(d, b) for a, b in self._loop_points]
        )

    def closure_jacobian(self, qpos: np.ndarray) -> np.ndarray:
        """(3 L, nv) Jacobian of `closure_residual` in the velocities (MuJoCo's qvel)."""
        d = self._kinematics(np.asarray(qpos, dtype=float))
        return self._jacobian(d)

    def _jacobian(self, d) -> np.ndarray:
        m, mj = self.model, self._mj
        rows = np.zeros((3 * len(self._loop_points), m.nv))
        jacp = np.zeros((3, m.nv))
        for k, pair in enumerate(self._loop_points):
            for side, sign in zip(pair, (1.0, -1.0), strict=True):
                mj.mj_jac(m, d, jacp, None, self._world_point(d, side), side.body)
                rows[3 * k : 3 * k + 3] += sign * jacp
        return rows

    def _newton(self, q_act: np.ndarray, qpos: np.ndarray) -> np.ndarray:
        """Closes the loops from ``qpos`` with the actuated joints held at ``q_act``."""
        m, mj = self.model, self._mj
        qpos = np.array(qpos, dtype=float)
        qpos[self.qpos_adr] = q_act
        passive = self.passive_dofs
        step = np.zeros(m.nv)
        gap = math.inf
        for _ in range(NEWTON_ITERATIONS):
            d = self._kinematics(qpos)
            residual = self._residual(d)
            gap = float(np.abs(residual).max())
            if gap < NEWTON_TOLERANCE:
                return qpos
            jac = self._jacobian(d)[:, passive]
            step[:] = 0.0
            step[passive] = -np.linalg.lstsq(jac, residual, rcond=None)[0]
            mj.mj_integratePos(m, qpos, step, 1.0)
            qpos[self.qpos_adr] = q_act
            if not np.all(np.isfinite(qpos)):
                break
        if gap <= CLOSURE_TOLERANCE and np.all(np.isfinite(qpos)):
            return qpos
        raise UnassemblableConfiguration(
            q_act, f"the loops do not close (residual {gap:.2e} m after completion)"
        )

    def complete(self, q_act, qpos_guess: np.ndarray | None = None) -> np.ndarray:
        """The configuration (nq,) of the closed chain at the actuated positions ``q_act``.

        Args:
            q_act: (n,) actuated joint positions [rad or m].
            qpos_guess: A nearby configuration to start from; by default the keyframe, moved to
                first order along the velocity map (so the assembly branch is the keyframe's).

        Raises:
            UnassemblableConfiguration: If the loops do not close there.
        """
        q_act = self._actuated_vector("q_act", q_act)
        if qpos_guess is None:
            qpos_guess = self.home_qpos.copy()
            self._mj.mj_integratePos(
                self.model, qpos_guess, self._home_map @ (q_act - self.home), 1.0
            )
        return self._newton(q_act, np.asarray(qpos_guess, dtype=float))

    def velocity_map(self, qpos: np.ndarray) -> np.ndarray:
        """(nv, n) S with ``qvel = S qa_dot`` at a loop-consistent configuration.

        The actuated rows are the identity; the passive ones ``-pinv(K_p) K_a`` (K the loop
        Jacobian; least squares handles its dependent rows).
        """
        jac = self.closure_jacobian(qpos)
        s = np.zeros((self.model.nv, self.n_actuated))
        s[self.dof_adr, np.arange(self.n_actuated)] = 1.0
        s[self.passive_dofs] = -np.linalg.lstsq(
            jac[:, self.passive_dofs], jac[:, self.dof_adr], rcond=None
        )[0]
        return s

    # --- task space ------------------------------------------------------------------------------

    def _require_end_effector(self) -> int:
        if self.end_effector is None:
            raise ConfigError(
                "end_effector",
                None,
                f"a site name (one of: {', '.join(self._site_names())})",
                "task-space kinematics need the robot's end-effector site",
            )
        return self._ee_site

    def fk(self, q_act) -> np.ndarray:
        """(3,) end-effector site position in the world frame at ``q_act`` [m]."""
        site = self._require_end_effector()
        d = self._kinematics(self.complete(q_act))
        return d.site_xpos[site].copy()

    def fk_jacobian(self, q_act) -> np.ndarray:
        """(3, n) d fk / d q_act (end-effector velocity per actuated rate)."""
        site = self._require_end_effector()
        qpos = self.complete(q_act)
        s = self.velocity_map(qpos)
        d = self._kinematics(qpos)
        jacp = np.zeros((3, self.model.nv))
        self._mj.mj_jacSite(self.model, d, jacp, None, site)
        return jacp @ s

    def ik(self, point, q_guess=None) -> np.ndarray:
        """(n,) actuated positions that put the end effector at ``point`` (world frame, [m]).

        Damped least squares from ``q_guess`` (the keyframe by default).

        Raises:
            UnreachablePoint: If no configuration reaches the point within `IK_TOLERANCE`.
        """
        target = np.asarray(point, dtype=float)
        if target.shape != (3,):
            raise ShapeError("point", target.shape, (3,))
        q = self.home.copy() if q_guess is None else self._actuated_vector("q_guess", q_guess)
        error = math.inf
        for _ in range(100):
            try:
                gap = target - self.fk(q)
            except UnassemblableConfiguration:
                break
            error = float(np.linalg.norm(gap))
            if error < IK_TOLERANCE:
                return q
            jac = self.fk_jacobian(q)
            damping = 1e-6 * np.eye(jac.shape[0])
            q = q + jac.T @ np.linalg.solve(jac @ jac.T + damping, gap)
        raise UnreachablePoint(
            target,
            f"no assembly of {self.name} puts {self.end_effector!r} there "
            f"(closest found {error:.2e} m away)",
        )

    def _actuated_vector(self, name: str, x) -> np.ndarray:
        arr = np.asarray(x, dtype=float)
        if arr.shape != (self.n_actuated,):
            raise ShapeError(name, arr.shape, (self.n_actuated,))
        return arr


def _rank(jac: np.ndarray) -> int:
    if jac.size == 0:
        return 0
    sv = np.linalg.svd(jac, compute_uv=False)
    return int(np.sum(sv > RANK_TOLERANCE * max(sv[0], 1.0)))


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr
