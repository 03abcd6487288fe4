"""A Pinocchio model built from MuJoCo's compiled model, for any robot: MuJoCo is the truth.

Pinocchio's own MJCF parser reads only the first body tree under ``<worldbody>``, ignores geom
masses and turns several joints of one body into a composite joint (whose Coriolis matrix and
Jacobian time variation are wrong in pin 4.1). Here every quantity comes from the compiled
``MjModel`` instead: body frames, joint anchors and axes, masses, centres of mass and principal
inertias (whatever the MJCF gave: ``<inertial>``, geom masses or densities), armature, gravity.

Each MuJoCo joint becomes one Pinocchio joint, in MuJoCo's joint order, so q and v share
MuJoCo's layout (`PinocchioConfigurationMap`): a hinge turns about the z axis of a frame at its
anchor whose z is the joint's axis (``JointModelRZ``), a slide moves along it
(``JointModelPZ``), a ball turns about its anchor (``JointModelSpherical``). Where a body carries
several joints, the ones before the last move massless frames, as MuJoCo composes them. MuJoCo's
hinge and slide positions count from the joint's ``ref`` (``qpos0``), Pinocchio's from zero; the
ball's quaternion is w, x, y, z in MuJoCo and x, y, z, w in Pinocchio. A free joint becomes
three world-aligned slides and a ball (``JointModelPX/PY/PZ``, ``JointModelSpherical``), which
has MuJoCo's free-joint velocities: linear in the world frame, angular in the body's. Velocities
are the same throughout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from delta_arc.errors import ModelError


def _rotation_z_to(axis: np.ndarray) -> np.ndarray:
    """A rotation matrix whose third column is the unit vector ``axis``."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _quat_matrix(wxyz: np.ndarray) -> np.ndarray:
    import mujoco

    out = np.zeros(9)
    mujoco.mju_quat2Mat(out, np.asarray(wxyz, dtype=float))
    return out.reshape(3, 3)


@dataclass(frozen=True)
class PinocchioConfigurationMap:
    """MuJoCo qpos <-> Pinocchio q for a model built by `build_from_mujoco` (same layout).

    Attributes:
        offset_q: (k,) qpos addresses of hinges and slides.
        offset: (k,) their ``qpos0`` (the joints' ``ref``), subtracted for Pinocchio.
        ball_q: (b,) qpos addresses of ball joints' quaternions.
    """

    offset_q: np.ndarray
    offset: np.ndarray
    ball_q: np.ndarray

    def mujoco_to_pinocchio(self, qpos: np.ndarray) -> np.ndarray:
        """Pinocchio q (nq,) from a MuJoCo qpos."""
        q = np.array(qpos, dtype=float)
        q[self.offset_q] -= self.offset
        for b in self.ball_q:
            q[b : b + 4] = qpos[[b + 1, b + 2, b + 3, b]]
        return q

    def pinocchio_to_mujoco(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo qpos (nq,) from a Pinocchio q."""
        qpos = np.array(q, dtype=float)
        qpos[self.offset_q] += self.offset
        for b in self.ball_q:
            qpos[b : b + 4] = q[[b + 3, b, b + 1, b + 2]]
        return qpos


def _check_layout(model, joint: int, m, j: int, name: str, path) -> None:
    if int(m.jnt_qposadr[j]) != model.idx_qs[joint] or int(m.jnt_dofadr[j]) != model.idx_vs[joint]:
        raise ModelError(path, f"joint {name!r}: MuJoCo and Pinocchio layouts differ")


def build_from_mujoco(mj_model, loop_points=(), path="<model>"):
    """The Pinocchio model of a compiled MuJoCo model, and frames at the loops' points.

    Args:
        mj_model: ``mujoco.MjModel`` (hinge, slide, ball and free joints).
        loop_points: Pairs of `delta_arc.robot.base.LoopPoint`; each point becomes an
            operational frame named ``loop<k>_<side>`` (side 1 or 2).
        path: The file, for error messages.

    Returns:
        ``(model, frames, configuration_map, bodies)`` with ``frames`` the frame ids, two per
        loop (first, second), and ``bodies`` MuJoCo body name -> (Pinocchio joint, placement of
        the body's inertial frame in it, the body's ``pin.Inertia`` in that frame).

    Raises:
        ModelError: If the layouts of q and v would differ from MuJoCo's.
    """
    import mujoco
    import pinocchio as pin

    m = mj_model
    model = pin.Model()
    model.gravity.linear = np.array(m.opt.gravity, dtype=float)
    # Per MuJoCo body: the Pinocchio joint it moves with, and its frame in that joint's frame.
    attach = {0: (0, pin.SE3.Identity())}
    hinge, slide, ball, free = (int(t) for t in (mujoco.mjtJoint.mjJNT_HINGE,
                                                  mujoco.mjtJoint.mjJNT_SLIDE,
                                                  mujoco.mjtJoint.mjJNT_BALL,
                                                  mujoco.mjtJoint.mjJNT_FREE))  # fmt: skip
    offset_q, offset, ball_q = [], [], []
    bodies = {}
    for b in range(1, m.nbody):
        joint, frame = attach[int(m.body_parentid[b])]
        frame = frame * pin.SE3(_quat_matrix(m.body_quat[b]), np.array(m.body_pos[b]))
        for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
            kind = int(m.jnt_type[j])
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint_{j}"
            if kind == free:
                # World-aligned slides, then a ball at the body's origin: MuJoCo's free joint,
                # with its velocities (linear in the world frame, angular in the body's). The
                # body is top-level and MuJoCo places it by qpos alone (not body_pos).
                joint = 0
                for k, jmodel in enumerate((pin.JointModelPX(), pin.JointModelPY(),
                                            pin.JointModelPZ())):  # fmt: skip
                    joint = model.addJoint(joint, jmodel, pin.SE3.Identity(), f"{name}_{'xyz'[k]}")
                    if k == 0:
                        _check_layout(model, joint, m, j, name, path)
                joint = model.addJoint(joint, pin.JointModelSpherical(), pin.SE3.Identity(), name)
                ball_q.append(int(m.jnt_qposadr[j]) + 3)
                frame = pin.SE3.Identity()
                continue
            if kind == ball:
                jmodel, align = pin.JointModelSpherical(), np.eye(3)
                ball_q.append(int(m.jnt_qposadr[j]))
            elif kind in (hinge, slide):
                jmodel = pin.JointModelRZ() if kind == hinge else pin.JointModelPZ()
                align = _rotation_z_to(np.array(m.jnt_axis[j], dtype=float))
                offset_q.append(int(m.jnt_qposadr[j]))
                offset.append(float(m.qpos0[m.jnt_qposadr[j]]))
            else:
                raise ModelError(path, f"joint {name!r} is a free joint: no reduced model for it")
            anchor = pin.SE3(align, np.array(m.jnt_pos[j], dtype=float))
            joint = model.addJoint(joint, jmodel, frame * anchor, name)
            if (
                int(m.jnt_qposadr[j]) != model.idx_qs[joint]
                or int(m.jnt_dofadr[j]) != (model.idx_vs[joint])
            ):
                raise ModelError(path, f"joint {name!r}: MuJoCo and Pinocchio layouts differ")
            frame = anchor.inverse()
        attach[b] = (joint, frame)
        inertial = frame * pin.SE3(_quat_matrix(m.body_iquat[b]), np.array(m.body_ipos[b]))
        body = pin.Inertia(
            float(m.body_mass[b]), np.zeros(3), np.diag(np.array(m.body_inertia[b], dtype=float))
        )
        model.appendBodyToJoint(joint, body, inertial)
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"body_{b}"
        bodies[name] = (joint, inertial, body)
        model.addFrame(pin.Frame(name, joint, frame, pin.FrameType.BODY))
    model.armature = np.array(m.dof_armature, dtype=float)
    frames = []
    for k, pair in enumerate(loop_points):
        for side, point in enumerate(pair, start=1):
            joint, frame = attach[point.body]
            placement = frame * pin.SE3(np.eye(3), np.array(point.point, dtype=float))
            frames.append(
                model.addFrame(
                    pin.Frame(f"loop{k}_{side}", joint, placement, pin.FrameType.OP_FRAME)
                )
            )
    cmap = PinocchioConfigurationMap(
        np.array(offset_q, np.int64), np.array(offset, dtype=float), np.array(ball_q, np.int64)
    )
    return model, frames, cmap, bodies
