"""The compiled twin of `PinocchioNominal`'s reduction: the same M, C, G in one kernel.

`PinocchioNominal` calls Pinocchio for every rigid-body quantity; each call costs microseconds
of Python overhead, ~70 us per (M, C, G). Here the same reduction runs as one compiled kernel
(`pin_terms`) on arrays exported from the Pinocchio model (`export_pinocchio`): the kinematic
tree (joint types, parents, placements), the body inertias, the loop-closure sites and gravity.
It evaluates what Pinocchio does, in its conventions (spatial vectors linear then angular,
expressed in the world frame):

- world joint placements and motion subspaces J (``computeJointJacobians``) and their time
  variation ``dJ_c = v_c x J_c`` (``computeJointJacobiansTimeVariation``);
- the loop-closure Jacobian K (rod-end minus anchor point Jacobians) and K_dot, then
  ``S = [I; -K_p^-1 K_a]`` and ``S_dot = [0; -K_p^-1 K_dot S]``;
- with ``A_b = J_b S`` per body b and its spatial inertia I_b: ``M = sum A_b^T I_b A_b``
  (crba), ``G = sum A_b^T I_b a_g`` (computeGeneralizedGravity) and
  ``C = sum A_b^T (I_b A_dot_b + B_b A_b)`` with Pinocchio's Coriolis factorisation
  ``B_b = I_b.variation(v_b / 2) + forceCross(I_b v_b / 2)`` (computeCoriolisMatrix), which is
  ``S^T (M_q S_dot + C_q S)``.

It equals `PinocchioNominal.terms` to rounding (tests/dynamics/test_pinocchio_twin.py);
Pinocchio stays the reference, and the compiled loop runs this twin for the Pinocchio nominal
models. The model travels as two flat arrays (``ints``, ``floats``) whose layout
`export_pinocchio` records in the first entries of ``ints`` (`PIN_INT_FIELDS`,
`PIN_FLOAT_FIELDS`).
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

from delta_arc._borrow import borrowed_view, keep_alive
from delta_arc._jit import kernel
from delta_arc.errors import ModelError
from delta_arc.robot.kinematics import (
    GEOMETRY_FIELDS,
    STATUS_OK,
    STATUS_UNASSEMBLABLE,
    forward,
    workspace_status,
)

#: Joint type codes.
RX, RY, RZ, PX, PY, PZ, SPHERICAL = range(7)
_JOINT_CODES = {
    "JointModelRX": RX, "JointModelRY": RY, "JointModelRZ": RZ,
    "JointModelPX": PX, "JointModelPY": PY, "JointModelPZ": PZ,
    "JointModelSpherical": SPHERICAL,
}  # fmt: skip

#: Integer arrays, in order, after the header (`PIN_HEADER`). The last four are the Delta's
#: closed-form completion; a generic robot leaves them empty.
PIN_INT_FIELDS = (
    "jtype", "parent", "idx_q", "idx_v", "nvj", "support", "frame_joint", "active_v",
    "passive_v", "rows", "iq_active", "iq_rods", "iq_slides", "iq_ball",
)  # fmt: skip
#: Float arrays, in order. ``p0`` and ``config`` are the Delta's closed form; ``q_home``,
#: ``s_home``, ``qa_home`` and ``qa_offset`` the generic completion's start (see `complete`).
PIN_FLOAT_FIELDS = (
    "rot", "trans", "mass", "lever", "inertia", "frame_rot", "frame_trans", "gravity",
    "armature", "p0", "config", "q_home", "s_home", "qa_home", "qa_offset",
)  # fmt: skip
#: Header entries of the integer array, then one offset per field.
PIN_HEADER = ("njoints", "nv", "nq", "nframes", "n_act", "support_width", "has_armature")
_HEADER = len(PIN_HEADER)
_NI = len(PIN_INT_FIELDS)
(_JTYPE, _PARENT, _IDX_Q, _IDX_V, _NVJ, _SUPPORT, _FRAME_JOINT, _ACTIVE_V, _PASSIVE_V, _ROWS,
 _IQ_ACTIVE, _IQ_RODS, _IQ_SLIDES, _IQ_BALL) = range(_NI)  # fmt: skip
(_ROT, _TRANS, _MASS, _LEVER, _INERTIA, _FRAME_ROT, _FRAME_TRANS, _GRAVITY, _ARMATURE, _P0,
 _CONFIG, _Q_HOME, _S_HOME, _QA_HOME, _QA_OFFSET) = range(len(PIN_FLOAT_FIELDS))  # fmt: skip
#: `pin_terms` status for a singular loop-closure Jacobian (the other codes: robot.kinematics).
STATUS_SINGULAR = 50
#: `robot_terms` status where Newton does not close the loops (residual above the tolerance).
STATUS_NOT_CLOSED = 51
#: Newton on the loops (`complete`): iterations, and the residuals that stop it [m].
NEWTON_ITERATIONS = 50
NEWTON_TOLERANCE = 1e-12
CLOSURE_TOLERANCE = 1e-6


def _tree_arrays(model, path) -> tuple[dict, dict]:
    """Joint types, parents, layouts, supports, placements and inertias of a Pinocchio model."""
    nj = model.njoints
    ints: dict[str, np.ndarray] = {}
    floats: dict[str, np.ndarray] = {}
    jtype = np.zeros(nj, np.int64)
    supports: list[list[int]] = [[]]
    for i in range(1, nj):
        name = model.joints[i].shortname()
        if name not in _JOINT_CODES:
            raise ModelError(path, f"joint {model.names[i]!r} is a {name}: no kernel")
        jtype[i] = _JOINT_CODES[name]
        cols: list[int] = []
        j = i
        while j > 0:
            lo = model.joints[j].idx_v
            cols.extend(range(lo, lo + model.joints[j].nv))
            j = model.parents[j]
        supports.append(sorted(cols))
        own = list(range(model.joints[i].idx_v, model.joints[i].idx_v + model.joints[i].nv))
        if supports[i] != supports[model.parents[i]] + own:  # `_reduce_at` sums along the tree
            raise ModelError(path, f"joint {model.names[i]!r} comes before one of its ancestors")
    width = max(1, max(len(c) for c in supports))
    support = np.full((nj, width), -1, np.int64)
    for i, cols in enumerate(supports):
        support[i, : len(cols)] = cols
    ints["jtype"] = jtype
    ints["parent"] = np.array(model.parents, np.int64)
    ints["idx_q"] = np.array([max(j.idx_q, 0) for j in model.joints], np.int64)
    ints["idx_v"] = np.array([max(j.idx_v, 0) for j in model.joints], np.int64)
    ints["nvj"] = np.array([0] + [model.joints[i].nv for i in range(1, nj)], np.int64)
    ints["support"] = support
    floats["rot"] = np.array([m.rotation for m in model.jointPlacements])
    floats["trans"] = np.array([m.translation for m in model.jointPlacements])
    floats["mass"] = np.array([y.mass for y in model.inertias])
    floats["lever"] = np.array([y.lever for y in model.inertias])
    floats["inertia"] = np.array([y.inertia for y in model.inertias])
    floats["gravity"] = np.array(model.gravity.linear)
    floats["armature"] = np.array(model.armature, dtype=float)
    return ints, floats


def _frame_arrays(model, frames, ints: dict, floats: dict) -> None:
    ints["frame_joint"] = np.array([model.frames[f].parentJoint for f in frames], np.int64)
    floats["frame_rot"] = np.array([model.frames[f].placement.rotation for f in frames])
    floats["frame_trans"] = np.array([model.frames[f].placement.translation for f in frames])


def _pack(model, ints: dict, floats: dict, n_act: int, nframes: int):
    for name in PIN_INT_FIELDS:
        ints.setdefault(name, np.zeros(0, np.int64))
    for name in PIN_FLOAT_FIELDS:
        floats.setdefault(name, np.zeros(0))
    header = [
        model.njoints,
        model.nv,
        model.nq,
        nframes,
        n_act,
        ints["support"].shape[1],
        int(np.any(floats["armature"] != 0.0)),
    ]
    int_parts = [np.asarray(ints[k], np.int64).ravel() for k in PIN_INT_FIELDS]
    float_parts = [np.ascontiguousarray(floats[k], dtype=float).ravel() for k in PIN_FLOAT_FIELDS]
    offsets, at = [], _HEADER + len(PIN_INT_FIELDS) + len(PIN_FLOAT_FIELDS)
    for part in int_parts:
        offsets.append(at)
        at += part.size
    at = 0
    for part in float_parts:
        offsets.append(at)
        at += part.size
    packed_ints = np.concatenate([np.array(header + offsets, np.int64), *int_parts])
    return packed_ints, np.concatenate(float_parts)


def export_pinocchio(nominal) -> tuple[np.ndarray, np.ndarray]:
    """The ``(ints, floats)`` arrays of the Delta's `PinocchioNominal` (its platform mass now).

    Raises:
        ModelError: For a joint type the kernel does not implement, or a model that is not the
            Delta's layout (3 active joints, 12 rod joints, a square loop-closure block).
    """
    model, cmap = nominal.model, nominal.map
    nv = model.nv
    ints, floats = _tree_arrays(model, nominal.path)
    frames = nominal._frame_list  # rod end, anchor, rod end, anchor, ...
    _frame_arrays(model, frames, ints, floats)
    ints["active_v"] = np.asarray(nominal._active_v, np.int64)
    ints["passive_v"] = np.asarray(nominal._passive_v, np.int64)
    ints["rows"] = np.arange(3 * (len(frames) // 2), dtype=np.int64)
    ints["iq_active"] = np.array(nominal._iq_active, np.int64)
    ints["iq_rods"] = np.array(nominal._iq_rods, np.int64)  # (arm, side, [pitch, roll])
    ints["iq_slides"] = np.array(nominal._iq_slides, np.int64)
    ints["iq_ball"] = np.array([cmap.ball_q], np.int64)
    floats["p0"] = np.array(nominal._p0)
    floats["config"] = np.array(
        [nominal._a0, 1.0 / nominal.geometry.lp, *nominal._cos_alpha, *nominal._sin_alpha]
    )
    # The closed form's fixed sizes: 3 active joints, 2 rods per arm, a square loop block.
    sizes = (len(ints["active_v"]), ints["iq_rods"].size, len(frames) % 2)
    if sizes != (3, 12, 0) or nv - 3 != 3 * (len(frames) // 2):
        raise ModelError(
            nominal.path,
            f"the compiled twin needs 3 active joints, 12 rod joints and nv - 3 = 3 x loops; "
            f"got {sizes[0]} active, {sizes[1]} rod joints, nv={nv}, {len(frames) // 2} loops",
        )
    return _pack(model, ints, floats, 3, len(frames))


def independent_rows(jac: np.ndarray, count: int) -> np.ndarray:
    """Indices of ``count`` linearly independent rows of ``jac`` (QR with column pivoting).

    A planar loop closed by a 3-D connect has a row that is zero in every configuration of the
    plane; the compiled reduction solves on the independent rows only (a square block).
    """
    from scipy.linalg import qr

    _, _, pivots = qr(jac.T, mode="economic", pivoting=True)
    return np.sort(pivots[:count]).astype(np.int64)


def export_robot(nominal) -> tuple[np.ndarray, np.ndarray]:
    """The ``(ints, floats)`` arrays of a `PinocchioNominal` on any `Robot` (see `robot_terms`).

    Raises:
        ModelError: For a joint type the kernel does not implement, or loops whose independent
            rows at the keyframe do not determine the passive joints.
    """
    model, robot = nominal.model, nominal.robot
    n, nv = robot.n_actuated, model.nv
    ints, floats = _tree_arrays(model, robot.path)
    _frame_arrays(model, nominal._frame_list, ints, floats)
    ints["active_v"] = np.asarray(robot.dof_adr, np.int64)
    ints["passive_v"] = np.asarray(robot.passive_dofs, np.int64)
    q_home = nominal.map.mujoco_to_pinocchio(robot.home_qpos)
    jac = nominal.constraint_jacobian(q_home)
    rows = independent_rows(jac, nv - n)
    block = jac[np.ix_(rows, ints["passive_v"])]
    if np.linalg.matrix_rank(block) != nv - n:
        raise ModelError(robot.path, "the loops' independent rows do not fix the passive joints")
    ints["rows"] = rows
    ints["iq_active"] = np.asarray(robot.qpos_adr, np.int64)
    floats["q_home"] = q_home
    floats["s_home"] = robot.velocity_map(robot.home_qpos)
    floats["qa_home"] = np.asarray(robot.home, dtype=float)
    floats["qa_offset"] = np.asarray(robot.home_qpos[robot.qpos_adr] - q_home[robot.qpos_adr])
    return _pack(model, ints, floats, n, len(nominal._frame_list))


@kernel(inline="always")
def _ints_as(pi, k, shape):  # pragma: no cover - compiled
    """The model's int field ``k`` as an array of ``shape``."""
    return borrowed_view(pi, pi[_HEADER + k], shape)


@kernel(inline="always")
def _floats_as(pi, pf, k, shape):  # pragma: no cover - compiled
    """The model's float field ``k`` as an array of ``shape``."""
    return borrowed_view(pf, pi[_HEADER + _NI + k], shape)


@kernel(inline="always")
def _ints(pi, k, n):  # pragma: no cover - compiled
    return _ints_as(pi, k, (n,))


@kernel(inline="always")
def _floats(pi, pf, k, n):  # pragma: no cover - compiled
    return _floats_as(pi, pf, k, (n,))


@kernel
def configuration(delta, p, rows, pi, pf, q):  # pragma: no cover - compiled
    """Pinocchio q of the closed chain (`PinocchioNominal.configuration`), into ``q``."""
    nq = pi[2]
    iq_active, iq_rods = _ints(pi, _IQ_ACTIVE, 3), _ints(pi, _IQ_RODS, 12)
    iq_slides, iq_ball = _ints(pi, _IQ_SLIDES, 3), _ints(pi, _IQ_BALL, 1)
    p0, config = _floats(pi, pf, _P0, 3), _floats(pi, pf, _CONFIG, 8)
    a0, inv_lp = config[0], config[1]
    for j in range(nq):
        q[j] = 0.0
    q[iq_ball[0] + 3] = 1.0  # identity quaternion, x y z w
    for k in range(3):
        d = delta[k]
        q[iq_active[k]] = d
        ux, uy, uz = rows[k, 0] * inv_lp, rows[k, 1] * inv_lp, rows[k, 2] * inv_lp
        # Into the arm frame (Rz(alpha)^T), then the upper arm's frame (Ry(delta)^T).
        ca, sa = config[2 + k], config[5 + k]
        ax, ay = ca * ux + sa * uy, -sa * ux + ca * uy
        c, s = math.cos(d), math.sin(d)
        bx, bz = c * ax - s * uz, s * ax + c * uz
        roll = math.asin(max(-1.0, min(1.0, ay)))
        pitch = math.atan2(-bx, -bz) - a0
        for side in range(2):
            q[iq_rods[4 * k + 2 * side]] = pitch
            q[iq_rods[4 * k + 2 * side + 1]] = roll
    for k in range(3):
        q[iq_slides[k]] = p[k] - p0[k]


@kernel(inline="always")
def _take(work, at, shape):  # pragma: no cover - compiled
    """``work[at:]`` as an array of ``shape`` (a 1-, 2- or 3-tuple), and the offset after it.

    The twin's scratch is carved out of one allocation per kernel: at these sizes an allocation
    costs several times a view and a reshape.
    """
    size = 1
    for d in shape:
        size *= d
    return borrowed_view(work, at, shape), at + size


@kernel(inline="always")
def _carved(work, at):  # pragma: no cover - compiled
    """Checks that the views taken up to ``at`` lie within ``work`` (they are not checked)."""
    if at > work.shape[0]:
        raise IndexError("the twin's scratch is smaller than the views carved out of it")


@kernel(inline="always")
def _quat_rotation(x, y, z, w, out):  # pragma: no cover - compiled
    n = 1.0 / math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x * n, y * n, z * n, w * n
    out[0, 0], out[0, 1] = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w)
    out[0, 2], out[1, 0] = 2 * (x * z + y * w), 2 * (x * y + z * w)
    out[1, 1], out[1, 2] = 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    out[2, 0], out[2, 1] = 2 * (x * z - y * w), 2 * (y * z + x * w)
    out[2, 2] = 1 - 2 * (x * x + y * y)


#: The largest system `_lu_factor` tracks with bit masks (one int64 per row and column).
_MASK_BITS = 63


@intrinsic
def _lowest_bit(typingctx, x):  # pragma: no cover - compiled
    """The index of the lowest set bit of a nonzero int64 (``cttz``)."""
    if not isinstance(x, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        value = context.cast(builder, args[0], signature.args[0], types.int64)
        return builder.cttz(value, ir.Constant(ir.IntType(1), 1))

    return types.int64(x), codegen


@kernel
def _lu_factor(a, piv):  # pragma: no cover - compiled
    """In-place LU with partial pivoting of a square a (n, n); False if singular.

    ``piv`` (4 n int64) gets the row swaps, then the patterns `_lu_solve` reads: each row's
    possibly nonzero columns, then each column's rows of L below and of U above the diagonal.
    The loop-closure blocks are sparse (each loop's rows touch its own rods and the shared
    joints only), and testing each entry for zero mispredicted branches for most of the time
    the solves took: the masks visit only entries that may be nonzero. The elimination is the
    dense one, operation for operation; what it skips are updates by an exact zero, which leave
    every value as it was (but for the sign of a zero). Systems larger than `_MASK_BITS` take
    the dense loops.
    """
    n = a.shape[0]
    if n > _MASK_BITS:
        return _lu_factor_dense(a, piv)
    for r in range(n):
        m = 0
        for c in range(n):
            if a[r, c] != 0.0:
                m |= 1 << c
        piv[n + r] = m
    for k in range(n):
        bit = 1 << k
        best, row = abs(a[k, k]), k
        for r in range(k + 1, n):
            if piv[n + r] & bit:
                value = abs(a[r, k])
                if value > best:
                    best, row = value, r
        if best == 0.0:
            return False
        piv[k] = row
        if row != k:
            both = piv[n + k] | piv[n + row]
            while both:
                c = _lowest_bit(both)
                both &= both - 1
                a[k, c], a[row, c] = a[row, c], a[k, c]
            piv[n + k], piv[n + row] = piv[n + row], piv[n + k]
        inv = 1.0 / a[k, k]
        upper = piv[n + k] & ~((bit << 1) - 1)  # the pivot row's columns right of k
        for r in range(k + 1, n):
            if piv[n + r] & bit:
                f = a[r, k] * inv
                a[r, k] = f
                if f != 0.0:
                    cols = upper
                    while cols:
                        c = _lowest_bit(cols)
                        cols &= cols - 1
                        a[r, c] -= f * a[k, c]
                    piv[n + r] |= upper
    for k in range(n):
        piv[2 * n + k] = 0
        piv[3 * n + k] = 0
    for r in range(n):
        m = piv[n + r]
        while m:
            c = _lowest_bit(m)
            m &= m - 1
            if c < r:
                piv[2 * n + c] |= 1 << r
            elif c > r:
                piv[3 * n + c] |= 1 << r
    return True


@kernel
def _lu_solve(lu, piv, b):  # pragma: no cover - compiled
    """Solves lu x = b in place for every column of b (n, m), on `_lu_factor`'s ``piv``."""
    n, m = b.shape
    if n > _MASK_BITS:
        _lu_solve_dense(lu, piv, b)
        return
    for k in range(n):
        if piv[k] != k:
            for c in range(m):
                b[k, c], b[piv[k], c] = b[piv[k], c], b[k, c]
    for k in range(n):
        _subtract_row(lu, b, k, piv[2 * n + k])
    for k in range(n - 1, -1, -1):
        inv = 1.0 / lu[k, k]
        for c in range(m):
            b[k, c] *= inv
        _subtract_row(lu, b, k, piv[3 * n + k])


@kernel(inline="always")
def _subtract_row(lu, b, k, rows):  # pragma: no cover - compiled
    """``b[r] -= lu[r, k] b[k]`` for each row r of the bit mask ``rows`` (`_lu_solve`)."""
    while rows:
        r = _lowest_bit(rows)
        rows &= rows - 1
        f = lu[r, k]
        if f != 0.0:
            for c in range(b.shape[1]):
                b[r, c] -= f * b[k, c]


@kernel
def _lu_factor_dense(a, piv):  # pragma: no cover - compiled
    """`_lu_factor` on every entry (the row swaps in piv); False if singular."""
    n = a.shape[0]
    for k in range(n):
        best, row = abs(a[k, k]), k
        for r in range(k + 1, n):
            if abs(a[r, k]) > best:
                best, row = abs(a[r, k]), r
        if best == 0.0:
            return False
        piv[k] = row
        if row != k:
            for c in range(n):
                a[k, c], a[row, c] = a[row, c], a[k, c]
        inv = 1.0 / a[k, k]
        for r in range(k + 1, n):
            f = a[r, k] * inv
            a[r, k] = f
            if f != 0.0:
                for c in range(k + 1, n):
                    a[r, c] -= f * a[k, c]
    return True


@kernel
def _lu_solve_dense(lu, piv, b):  # pragma: no cover - compiled
    """`_lu_solve` on every entry."""
    n, m = b.shape
    for k in range(n):
        if piv[k] != k:
            for c in range(m):
                b[k, c], b[piv[k], c] = b[piv[k], c], b[k, c]
    for k in range(n):
        for r in range(k + 1, n):
            f = lu[r, k]
            if f != 0.0:
                for c in range(m):
                    b[r, c] -= f * b[k, c]
    for k in range(n - 1, -1, -1):
        inv = 1.0 / lu[k, k]
        for c in range(m):
            b[k, c] *= inv
        for r in range(k):
            f = lu[r, k]
            if f != 0.0:
                for c in range(m):
                    b[r, c] -= f * b[k, c]


@kernel
def _kinematics_at(
    q, jtype, parent, idx_q, idx_v, rot, trans, orot, opos, jac, local, prot, ppos
):  # pragma: no cover - compiled
    """World joint placements (orot, opos) and motion subspaces ``jac`` (6, nv) at q.

    On the model's arrays already unpacked, with its scratch (3x3, 3x3, 3).

    Newton (`complete`) evaluates the kinematics several times a call: unpacking the arrays
    (views, reshapes) and allocating the scratch once a call instead of once an evaluation
    saves a third of the five-bar's twin. Element indexing throughout: in numba a sub-array
    view costs reference counting, which dominated this kernel when it used views.
    """
    nj = jtype.shape[0]
    for r in range(jac.shape[0]):
        for c in range(jac.shape[1]):
            jac[r, c] = 0.0
    for r in range(3):
        opos[0, r] = 0.0
        for c in range(3):
            orot[0, r, c] = 1.0 if r == c else 0.0
    for i in range(1, nj):
        t, up = jtype[i], parent[i]
        # liMi = placement * joint motion; oMi = oM_parent * liMi.
        for r in range(3):
            for c in range(3):
                prot[r, c] = (
                    orot[up, r, 0] * rot[i, 0, c]
                    + orot[up, r, 1] * rot[i, 1, c]
                    + orot[up, r, 2] * rot[i, 2, c]
                )
            ppos[r] = (
                orot[up, r, 0] * trans[i, 0]
                + orot[up, r, 1] * trans[i, 1]
                + orot[up, r, 2] * trans[i, 2]
                + opos[up, r]
            )
        if PX <= t <= PZ:
            axis = t - PX
            for r in range(3):
                for c in range(3):
                    orot[i, r, c] = prot[r, c]
                opos[i, r] = ppos[r] + prot[r, axis] * q[idx_q[i]]
                jac[r, idx_v[i]] = prot[r, axis]
            continue
        if t == SPHERICAL:
            a = idx_q[i]
            _quat_rotation(q[a], q[a + 1], q[a + 2], q[a + 3], local)
            for r in range(3):
                opos[i, r] = ppos[r]
                for c in range(3):
                    orot[i, r, c] = (
                        prot[r, 0] * local[0, c]
                        + prot[r, 1] * local[1, c]
                        + prot[r, 2] * local[2, c]
                    )
        else:  # prot Rot_axis(angle): the two columns off the axis turn, the axis stays
            angle = q[idx_q[i]]
            cos, sin = math.cos(angle), math.sin(angle)
            u, w = (t + 1) % 3, (t + 2) % 3
            for r in range(3):
                opos[i, r] = ppos[r]
                pu, pw = prot[r, u], prot[r, w]
                orot[i, r, t] = prot[r, t]
                orot[i, r, u] = pu * cos + pw * sin
                orot[i, r, w] = pw * cos - pu * sin
        px, py, pz = opos[i, 0], opos[i, 1], opos[i, 2]
        for k in range(1 if t <= RZ else 3):
            axis = t if t <= RZ else k
            col = idx_v[i] + k
            wx, wy, wz = orot[i, 0, axis], orot[i, 1, axis], orot[i, 2, axis]
            # Linear part at the world origin: p x w.
            jac[0, col], jac[1, col], jac[2, col] = (
                py * wz - pz * wy,
                pz * wx - px * wz,
                px * wy - py * wx,
            )
            jac[3, col], jac[4, col], jac[5, col] = wx, wy, wz


@kernel(inline="always")
def _inertia_row(m, cx, cy, cz, ic, src, ks, dst, kd):  # pragma: no cover - compiled
    """dst[kd] = Y src[ks] for the world spatial inertia Y (mass m, centre c, inertia ic about c).

    Y = [[m E, -m [c]x], [m [c]x, I_c - m [c]x [c]x]]: lin = m (x_l - c x x_a),
    ang = c x lin + I_c x_a.
    """
    ax, ay, az = src[ks, 3], src[ks, 4], src[ks, 5]
    lx = m * (src[ks, 0] - (cy * az - cz * ay))
    ly = m * (src[ks, 1] - (cz * ax - cx * az))
    lz = m * (src[ks, 2] - (cx * ay - cy * ax))
    dst[kd, 0], dst[kd, 1], dst[kd, 2] = lx, ly, lz
    dst[kd, 3] = cy * lz - cz * ly + ic[0, 0] * ax + ic[0, 1] * ay + ic[0, 2] * az
    dst[kd, 4] = cz * lx - cx * lz + ic[1, 0] * ax + ic[1, 1] * ay + ic[1, 2] * az
    dst[kd, 5] = cx * ly - cy * lx + ic[2, 0] * ax + ic[2, 1] * ay + ic[2, 2] * az


@kernel(inline="always")
def _loop_jacobian(pi, pf, orot, opos, jac, points, kmat):  # pragma: no cover - compiled
    """The loops' points (nf, 3) and K (3 L, nv): rows 3l..3l+2 = J(first) - J(second).

    Linear Jacobians at each point: column c contributes v_c + w_c x x.
    """
    nj, nf, width = pi[0], pi[3], pi[5]
    _loop_jacobian_at(
        _ints_as(pi, _SUPPORT, (nj, width)), _ints(pi, _FRAME_JOINT, nf),
        _floats_as(pi, pf, _FRAME_TRANS, (nf, 3)), orot, opos, jac, points, kmat,
    )  # fmt: skip


@kernel
def _loop_jacobian_at(
    support, frame_joint, ft, orot, opos, jac, points, kmat
):  # pragma: no cover - compiled
    """`_loop_jacobian` on the model's arrays already unpacked (see `_kinematics_at`)."""
    nf, width = frame_joint.shape[0], support.shape[1]
    for r in range(kmat.shape[0]):
        for c in range(kmat.shape[1]):
            kmat[r, c] = 0.0
    for f in range(nf):
        j = frame_joint[f]
        for r in range(3):
            points[f, r] = (
                orot[j, r, 0] * ft[f, 0] + orot[j, r, 1] * ft[f, 1] + orot[j, r, 2] * ft[f, 2]
            ) + opos[j, r]
        x0, x1, x2 = points[f, 0], points[f, 1], points[f, 2]
        sign = 1.0 if f % 2 == 0 else -1.0
        r0 = 3 * (f // 2)
        for n in range(width):
            c = support[j, n]
            if c < 0:
                break
            wx, wy, wz = jac[3, c], jac[4, c], jac[5, c]
            kmat[r0, c] += sign * (jac[0, c] + wy * x2 - wz * x1)
            kmat[r0 + 1, c] += sign * (jac[1, c] + wz * x0 - wx * x2)
            kmat[r0 + 2, c] += sign * (jac[2, c] + wx * x1 - wy * x0)


@kernel
def _reduce_at(rate, pi, pf, orot, opos, jac, points, kmat, mass, cor, grav):  # pragma: no cover
    """M, C, G reduced to the active joints at a closed q; a status code.

    From the kinematics and loop Jacobian already evaluated at q: ``S = [I; -K_p^-1 K_a]`` and
    ``S_dot = [0; -K_p^-1 K_dot S]`` on the independent rows of K (``rows``), then the sums
    over bodies (module docstring). `STATUS_SINGULAR` where K_p is.
    """
    nj, nv, nf, na = pi[0], pi[1], pi[3], pi[4]
    width = pi[5]
    npas = nv - na
    support = _ints_as(pi, _SUPPORT, (nj, width))
    frame_joint = _ints(pi, _FRAME_JOINT, nf)
    active, passive = _ints(pi, _ACTIVE_V, na), _ints(pi, _PASSIVE_V, npas)
    rows = _ints(pi, _ROWS, npas)
    nrows = 3 * (nf // 2)
    work = np.empty(
        npas * npas + 2 * npas * na + 2 * nv * na + nv + 6 * nj + 6 * nv + nrows * na
        + 12 * nj * na + 18 * na + 30
    )  # fmt: skip
    kp, at = _take(work, 0, (npas, npas))
    two, at = _take(work, at, (2, npas, na))
    sp, kdot_sel = two[0], two[1]
    for r in range(npas):
        for c in range(npas):
            kp[r, c] = kmat[rows[r], passive[c]]
        for c in range(na):
            sp[r, c] = -kmat[rows[r], active[c]]
    piv = np.empty(4 * npas, np.int64)  # the swaps and patterns (`_lu_factor`)
    if not _lu_factor(kp, piv):
        return STATUS_SINGULAR
    _lu_solve(kp, piv, sp)
    # S = [I; -K_p^-1 K_a] (rows in velocity order).
    s_and_sdot, at = _take(work, at, (2, nv, na))
    s_and_sdot[:] = 0.0
    smat, sdot = s_and_sdot[0], s_and_sdot[1]
    for c in range(na):
        smat[active[c], c] = 1.0
    for r in range(npas):
        for c in range(na):
            smat[passive[r], c] = sp[r, c]
    qdot, at = _take(work, at, (nv,))
    for c in range(nv):
        acc = 0.0
        for k in range(na):
            acc += smat[c, k] * rate[k]
        qdot[c] = acc
    # Body velocities v_i = J_i qdot, then dJ columns v_i x J_c for the joint's own columns.
    ov, at = _take(work, at, (nj, 6))
    ov[:] = 0.0
    for i in range(1, nj):
        for n in range(width):
            c = support[i, n]
            if c < 0:
                break
            for r in range(6):
                ov[i, r] += jac[r, c] * qdot[c]
    idx_v, nvj = _ints(pi, _IDX_V, nj), _ints(pi, _NVJ, nj)
    djac, at = _take(work, at, (6, nv))
    for i in range(1, nj):
        vx, vy, vz, wx, wy, wz = ov[i, 0], ov[i, 1], ov[i, 2], ov[i, 3], ov[i, 4], ov[i, 5]
        for c in range(idx_v[i], idx_v[i] + nvj[i]):
            lx, ly, lz, ax, ay, az = (
                jac[0, c],
                jac[1, c],
                jac[2, c],
                jac[3, c],
                jac[4, c],
                jac[5, c],
            )
            # Motion cross product (w x m_l + v_l x m_w, w x m_w).
            djac[0, c] = wy * lz - wz * ly + vy * az - vz * ay
            djac[1, c] = wz * lx - wx * lz + vz * ax - vx * az
            djac[2, c] = wx * ly - wy * lx + vx * ay - vy * ax
            djac[3, c] = wy * az - wz * ay
            djac[4, c] = wz * ax - wx * az
            djac[5, c] = wx * ay - wy * ax
    # K_dot S: d/dt (v_c + w_c x x) = dv_c + dw_c x x + w_c x x_dot, x_dot the point's velocity.
    kdot_s, at = _take(work, at, (nrows, na))
    kdot_s[:] = 0.0
    for f in range(nf):
        j = frame_joint[f]
        sign = 1.0 if f % 2 == 0 else -1.0
        r0 = 3 * (f // 2)
        x0, x1, x2 = points[f, 0], points[f, 1], points[f, 2]
        xd0 = xd1 = xd2 = 0.0
        for n in range(width):
            c = support[j, n]
            if c < 0:
                break
            wx, wy, wz = jac[3, c], jac[4, c], jac[5, c]
            xd0 += (jac[0, c] + wy * x2 - wz * x1) * qdot[c]
            xd1 += (jac[1, c] + wz * x0 - wx * x2) * qdot[c]
            xd2 += (jac[2, c] + wx * x1 - wy * x0) * qdot[c]
        for n in range(width):
            c = support[j, n]
            if c < 0:
                break
            wx, wy, wz = jac[3, c], jac[4, c], jac[5, c]
            dx, dy, dz = djac[3, c], djac[4, c], djac[5, c]
            e0 = sign * (djac[0, c] + dy * x2 - dz * x1 + wy * xd2 - wz * xd1)
            e1 = sign * (djac[1, c] + dz * x0 - dx * x2 + wz * xd0 - wx * xd2)
            e2 = sign * (djac[2, c] + dx * x1 - dy * x0 + wx * xd1 - wy * xd0)
            for k in range(na):
                kdot_s[r0, k] += e0 * smat[c, k]
                kdot_s[r0 + 1, k] += e1 * smat[c, k]
                kdot_s[r0 + 2, k] += e2 * smat[c, k]
    for r in range(npas):
        for k in range(na):
            kdot_sel[r, k] = kdot_s[rows[r], k]
    _lu_solve(kp, piv, kdot_sel)
    for r in range(npas):
        for c in range(na):
            sdot[passive[r], c] = -kdot_sel[r, c]
    # Sum over bodies of A^T Y A, A^T (Y A_dot + B A), A^T Y a_g (world frame), A = J_body S.
    body_mass = _floats(pi, pf, _MASS, nj)
    lever = _floats_as(pi, pf, _LEVER, (nj, 3))
    inertia = _floats_as(pi, pf, _INERTIA, (nj, 3, 3))
    gravity = _floats(pi, pf, _GRAVITY, 3)
    mass[:, :] = 0.0
    cor[:, :] = 0.0
    grav[:] = 0.0
    # Per joint i: rows 2 na i + k and (2 i + 1) na + k of ``chain`` are column k of its A and
    # A_dot. A joint's support is its parent's followed by its own columns (`_tree_arrays`):
    # its sums continue its parent's, the same additions in the same order.
    chain, at = _take(work, at, (2 * nj * na, 6))
    # Per body: the rows of Y A, x, terms; v / 2 and h / 2; R I R^T and I_c.
    per_body, at = _take(work, at, (3, na, 6))
    ya, xs, terms = per_body[0], per_body[1], per_body[2]
    hh, at = _take(work, at, (2, 6))  # row 0: v / 2, row 1: h / 2 = Y v / 2
    t33, at = _take(work, at, (2, 3, 3))
    _carved(work, at)
    tmp, ic = t33[0], t33[1]
    parent = _ints(pi, _PARENT, nj)
    for k in range(2 * na):
        for r in range(6):
            chain[k, r] = 0.0
    for i in range(1, nj):
        ia, iad = 2 * na * i, (2 * i + 1) * na  # this joint's rows of A and A_dot
        pa = 2 * na * parent[i]
        for k in range(2 * na):
            for r in range(6):
                chain[ia + k, r] = chain[pa + k, r]
        for c in range(idx_v[i], idx_v[i] + nvj[i]):
            for k in range(na):
                s_ck, sd_ck = smat[c, k], sdot[c, k]
                for r in range(6):
                    chain[ia + k, r] += jac[r, c] * s_ck
                    chain[iad + k, r] += djac[r, c] * s_ck + jac[r, c] * sd_ck
        m = body_mass[i]
        if m == 0.0 and not np.any(inertia[i]):
            continue  # no inertia at all (the carriages, massless joint frames): nothing to add
        cx, cy, cz = (
            (
                orot[i, 0, 0] * lever[i, 0]
                + orot[i, 0, 1] * lever[i, 1]
                + orot[i, 0, 2] * lever[i, 2]
            )
            + opos[i, 0],
            (
                orot[i, 1, 0] * lever[i, 0]
                + orot[i, 1, 1] * lever[i, 1]
                + orot[i, 1, 2] * lever[i, 2]
            )
            + opos[i, 1],
            (
                orot[i, 2, 0] * lever[i, 0]
                + orot[i, 2, 1] * lever[i, 1]
                + orot[i, 2, 2] * lever[i, 2]
            )
            + opos[i, 2],
        )
        for r in range(3):  # R I R^T
            for c in range(3):
                tmp[r, c] = (
                    orot[i, r, 0] * inertia[i, 0, c]
                    + orot[i, r, 1] * inertia[i, 1, c]
                    + orot[i, r, 2] * inertia[i, 2, c]
                )
        for r in range(3):
            for c in range(3):
                ic[r, c] = (
                    tmp[r, 0] * orot[i, c, 0]
                    + tmp[r, 1] * orot[i, c, 1]
                    + tmp[r, 2] * orot[i, c, 2]
                )
        for r in range(6):
            acc = 0.0
            for k in range(na):
                acc += chain[ia + k, r] * rate[k]
            hh[0, r] = 0.5 * acc
        _inertia_row(m, cx, cy, cz, ic, hh, 0, hh, 1)  # h / 2 = Y v / 2
        vx, vy, vz, wx, wy, wz = hh[0, 0], hh[0, 1], hh[0, 2], hh[0, 3], hh[0, 4], hh[0, 5]
        hx, hy, hz, gx, gy, gz = hh[1, 0], hh[1, 1], hh[1, 2], hh[1, 3], hh[1, 4], hh[1, 5]
        for k in range(na):
            _inertia_row(m, cx, cy, cz, ic, chain, ia + k, ya, k)
            lx, ly, lz = chain[ia + k, 0], chain[ia + k, 1], chain[ia + k, 2]
            ax, ay, az = chain[ia + k, 3], chain[ia + k, 4], chain[ia + k, 5]
            # x = a_dot - (v/2) x a (motion cross), then Y x.
            xs[k, 0] = chain[iad + k, 0] - (wy * lz - wz * ly + vy * az - vz * ay)
            xs[k, 1] = chain[iad + k, 1] - (wz * lx - wx * lz + vz * ax - vx * az)
            xs[k, 2] = chain[iad + k, 2] - (wx * ly - wy * lx + vx * ay - vy * ax)
            xs[k, 3] = chain[iad + k, 3] - (wy * az - wz * ay)
            xs[k, 4] = chain[iad + k, 4] - (wz * ax - wx * az)
            xs[k, 5] = chain[iad + k, 5] - (wx * ay - wy * ax)
            _inertia_row(m, cx, cy, cz, ic, xs, k, terms, k)
            # + (v/2) x* (Y a) (force cross: (w x f_l, v x f_l + w x f_a)) + X(h/2) a with
            # X(f) a = (-f_l x a_a, -f_l x a_l - f_a x a_a) (Pinocchio's forceCross).
            fx, fy, fz = ya[k, 0], ya[k, 1], ya[k, 2]
            tx, ty, tz = ya[k, 3], ya[k, 4], ya[k, 5]
            terms[k, 0] += wy * fz - wz * fy - (hy * az - hz * ay)
            terms[k, 1] += wz * fx - wx * fz - (hz * ax - hx * az)
            terms[k, 2] += wx * fy - wy * fx - (hx * ay - hy * ax)
            terms[k, 3] += (
                vy * fz - vz * fy + wy * tz - wz * ty - (hy * lz - hz * ly) - (gy * az - gz * ay)
            )
            terms[k, 4] += (
                vz * fx - vx * fz + wz * tx - wx * tz - (hz * lx - hx * lz) - (gz * ax - gx * az)
            )
            terms[k, 5] += (
                vx * fy - vy * fx + wx * ty - wy * tx - (hx * ly - hy * lx) - (gx * ay - gy * ax)
            )
        for k in range(na):
            for j in range(na):
                mj = 0.0
                cj = 0.0
                for r in range(6):
                    mj += chain[ia + j, r] * ya[k, r]
                    cj += chain[ia + j, r] * terms[k, r]
                mass[j, k] += mj
                cor[j, k] += cj
            # a_g = -gravity (linear): the generalized force that holds the body up.
            grav[k] -= ya[k, 0] * gravity[0] + ya[k, 1] * gravity[1] + ya[k, 2] * gravity[2]
    if pi[6]:  # armature (reflected rotor inertia): + S^T diag(armature) S
        armature = _floats(pi, pf, _ARMATURE, nv)
        for j in range(na):
            for k in range(na):
                acc = 0.0
                for c in range(nv):
                    acc += armature[c] * smat[c, j] * smat[c, k]
                mass[j, k] += acc
    keep_alive(work)  # the views carved out of it end here
    return STATUS_OK


@kernel(inline="always")
def pin_terms(delta, rate, geo, pi, pf, mass, cor, grav):  # pragma: no cover - compiled
    """M, C, G of the Delta's reduced Pinocchio model (closed-form completion); a status code.

    The closed chain from the closed forms (`configuration`), its kinematics and loop
    Jacobian, then the reduction (`_reduce_at`). The `STATUS_*` codes of `jacobians`, or
    `STATUS_SINGULAR` where K_p is. Every array of the call is carved out of one allocation.
    """
    nj, nv, nq, nf = pi[0], pi[1], pi[2], pi[3]
    work = np.empty(33 + nq + 12 * nj + 6 * nv + 3 * nf + 3 * (nf // 2) * nv)
    p, at = _take(work, 0, (3,))
    rows, at = _take(work, at, (3, 3))
    q, at = _take(work, at, (nq,))
    orot, at = _take(work, at, (nj, 3, 3))
    opos, at = _take(work, at, (nj, 3))
    jac, at = _take(work, at, (6, nv))
    points, at = _take(work, at, (nf, 3))
    kmat, at = _take(work, at, (3 * (nf // 2), nv))
    local, at = _take(work, at, (3, 3))
    prot, at = _take(work, at, (3, 3))
    ppos, at = _take(work, at, (3,))
    _carved(work, at)
    status = STATUS_UNASSEMBLABLE
    if forward(delta, geo, p, rows):
        status = workspace_status(delta, rows, geo)
    if status == STATUS_OK:
        configuration(delta, p, rows, pi, pf, q)
        _kinematics_at(
            q, _ints(pi, _JTYPE, nj), _ints(pi, _PARENT, nj), _ints(pi, _IDX_Q, nj),
            _ints(pi, _IDX_V, nj), _floats_as(pi, pf, _ROT, (nj, 3, 3)),
            _floats_as(pi, pf, _TRANS, (nj, 3)), orot, opos, jac, local, prot, ppos,
        )  # fmt: skip
        _loop_jacobian(pi, pf, orot, opos, jac, points, kmat)
        status = _reduce_at(rate, pi, pf, orot, opos, jac, points, kmat, mass, cor, grav)
    keep_alive(work)  # the views carved out of it end here
    return status


@kernel
def _integrate(q, dv, jtype, idx_q, idx_v):  # pragma: no cover - compiled
    """Moves q by dv: joint values add, a ball's quaternion (x y z w) turns by exp(dv), local."""
    for i in range(1, jtype.shape[0]):
        a, b = idx_q[i], idx_v[i]
        if jtype[i] != SPHERICAL:
            q[a] += dv[b]
            continue
        wx, wy, wz = dv[b], dv[b + 1], dv[b + 2]
        angle = math.sqrt(wx * wx + wy * wy + wz * wz)
        if angle > 0.0:
            f = math.sin(0.5 * angle) / angle
            ex, ey, ez, ew = wx * f, wy * f, wz * f, math.cos(0.5 * angle)
        else:
            ex, ey, ez, ew = 0.5 * wx, 0.5 * wy, 0.5 * wz, 1.0
        x, y, z, w = q[a], q[a + 1], q[a + 2], q[a + 3]
        nx = w * ex + x * ew + y * ez - z * ey
        ny = w * ey - x * ez + y * ew + z * ex
        nz = w * ez + x * ey - y * ex + z * ew
        nw = w * ew - x * ex - y * ey - z * ez
        norm = 1.0 / math.sqrt(nx * nx + ny * ny + nz * nz + nw * nw)
        q[a], q[a + 1], q[a + 2], q[a + 3] = nx * norm, ny * norm, nz * norm, nw * norm


@kernel
def complete(delta, pi, pf, q, orot, opos, jac, points, kmat):  # pragma: no cover - compiled
    """Closes the loops at actuated positions ``delta`` (MuJoCo qpos values) into q; a status.

    Newton on the independent rows of the loops' residual, from the keyframe moved to first
    order along its velocity map (``q_home + S_home (delta - qa_home)``), as
    `delta_arc.robot.base.Robot.complete` does: the same assembly branch. On success the
    kinematics and loop Jacobian at q are left in the other arrays (see `_kinematics_at`,
    `_loop_jacobian`).
    """
    nj, nv, nq, nf, na, width = pi[0], pi[1], pi[2], pi[3], pi[4], pi[5]
    npas = nv - na
    passive = _ints(pi, _PASSIVE_V, npas)
    rows, iq_active = _ints(pi, _ROWS, npas), _ints(pi, _IQ_ACTIVE, na)
    q_home = _floats(pi, pf, _Q_HOME, nq)
    s_home = _floats_as(pi, pf, _S_HOME, (nv, na))
    qa_home, qa_offset = _floats(pi, pf, _QA_HOME, na), _floats(pi, pf, _QA_OFFSET, na)
    # The model's arrays unpacked and the scratch allocated once for every evaluation below.
    jtype, parent = _ints(pi, _JTYPE, nj), _ints(pi, _PARENT, nj)
    idx_q, idx_v = _ints(pi, _IDX_Q, nj), _ints(pi, _IDX_V, nj)
    rot = _floats_as(pi, pf, _ROT, (nj, 3, 3))
    trans = _floats_as(pi, pf, _TRANS, (nj, 3))
    support = _ints_as(pi, _SUPPORT, (nj, width))
    frame_joint = _ints(pi, _FRAME_JOINT, nf)
    ft = _floats_as(pi, pf, _FRAME_TRANS, (nf, 3))
    work = np.empty(21 + nv + npas * npas + npas)
    t33, at = _take(work, 0, (2, 3, 3))
    local, prot = t33[0], t33[1]
    ppos, at = _take(work, at, (3,))
    dv, at = _take(work, at, (nv,))
    kp, at = _take(work, at, (npas, npas))
    rhs, at = _take(work, at, (npas, 1))
    _carved(work, at)
    for c in range(nv):
        acc = 0.0
        for k in range(na):
            acc += s_home[c, k] * (delta[k] - qa_home[k])
        dv[c] = acc
    for j in range(nq):
        q[j] = q_home[j]
    _integrate(q, dv, jtype, idx_q, idx_v)
    for k in range(na):
        q[iq_active[k]] = delta[k] - qa_offset[k]
    piv = np.empty(4 * npas, np.int64)  # the swaps and patterns (`_lu_factor`)
    gap = math.inf
    for _ in range(NEWTON_ITERATIONS):
        _kinematics_at(
            q, jtype, parent, idx_q, idx_v, rot, trans, orot, opos, jac, local, prot, ppos
        )
        _loop_jacobian_at(support, frame_joint, ft, orot, opos, jac, points, kmat)
        gap = 0.0
        for r in range(npas):
            loop, axis = rows[r] // 3, rows[r] % 3
            rhs[r, 0] = points[2 * loop + 1, axis] - points[2 * loop, axis]
            gap = max(gap, abs(rhs[r, 0]))
        if not gap >= 0.0:  # NaN
            return STATUS_NOT_CLOSED
        if gap < NEWTON_TOLERANCE:
            return STATUS_OK
        for r in range(npas):
            for c in range(npas):
                kp[r, c] = kmat[rows[r], passive[c]]
        if not _lu_factor(kp, piv):
            return STATUS_SINGULAR
        _lu_solve(kp, piv, rhs)
        for c in range(nv):
            dv[c] = 0.0
        for r in range(npas):
            dv[passive[r]] = rhs[r, 0]
        _integrate(q, dv, jtype, idx_q, idx_v)
    # Out of iterations: the kinematics at the last q, and its gap.
    _kinematics_at(q, jtype, parent, idx_q, idx_v, rot, trans, orot, opos, jac, local, prot, ppos)
    _loop_jacobian_at(support, frame_joint, ft, orot, opos, jac, points, kmat)
    gap = 0.0
    for r in range(npas):
        loop, axis = rows[r] // 3, rows[r] % 3
        gap = max(gap, abs(points[2 * loop + 1, axis] - points[2 * loop, axis]))
    keep_alive(work)  # the views carved out of it end here
    return STATUS_OK if gap <= CLOSURE_TOLERANCE else STATUS_NOT_CLOSED


@kernel
def robot_terms(delta, rate, fparams, iparams, mass, cor, grav):  # pragma: no cover - compiled
    """M, C, G of any robot's reduced Pinocchio model, in the `CompiledNominal` signature.

    ``fparams`` / ``iparams`` are `export_robot`'s floats and ints; a status code
    (`STATUS_NOT_CLOSED`, `STATUS_SINGULAR` or `STATUS_OK`).
    """
    nj, nv, nq, nf = iparams[0], iparams[1], iparams[2], iparams[3]
    work = np.empty(nq + 12 * nj + 6 * nv + 3 * nf + 3 * (nf // 2) * nv)
    q, at = _take(work, 0, (nq,))
    orot, at = _take(work, at, (nj, 3, 3))
    opos, at = _take(work, at, (nj, 3))
    jac, at = _take(work, at, (6, nv))
    points, at = _take(work, at, (nf, 3))
    kmat, at = _take(work, at, (3 * (nf // 2), nv))
    _carved(work, at)
    status = complete(delta, iparams, fparams, q, orot, opos, jac, points, kmat)
    if status == STATUS_OK:
        status = _reduce_at(rate, iparams, fparams, orot, opos, jac, points, kmat, mass, cor, grav)
    keep_alive(work)  # the views carved out of it end here
    return status


_NGEO = len(GEOMETRY_FIELDS)


@kernel
def pin_model_terms(delta, rate, fparams, iparams, mass, cor, grav):  # pragma: no cover
    """`pin_terms` in the `CompiledNominal` signature: ``fparams = [geometry, floats]``."""
    return pin_terms(delta, rate, fparams[:_NGEO], iparams, fparams[_NGEO:], mass, cor, grav)
