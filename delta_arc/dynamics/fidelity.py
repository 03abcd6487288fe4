"""Dynamics fidelity of the soft-constraint MuJoCo plant against the rigid closed chain.

Loop-closure error alone does not show how far MuJoCo's soft equality constraints bend the
dynamics. This module measures it directly: at many consistent states reached by driving the arms
(a joint PD on phase-shifted sinusoids plus torque steps, uncertainty off) it applies random motor
torques and compares the active-joint accelerations of ``mj_forward`` with two rigid references:

- ``kkt``: the hard-constraint closed chain from MuJoCo's own quantities at the same state,
  ``[M J^T; J 0] [qacc; -lambda] = [f; -J_dot qdot]`` with M from ``mj_fullM``,
  ``f = qfrc_actuator + qfrc_passive + qfrc_applied - qfrc_bias`` and J the rod-end minus anchor
  site Jacobians (``J_dot qdot`` by a central difference along qdot with ``mj_integratePos``);
- ``reduced``: the Pinocchio reduction of the same MJCF (`PinocchioNominal`),
  ``M(delta) delta_ddot = tau - C delta_dot - G`` at the plant's (delta, delta_dot).

The two references are independent (different engines, different closure of the chain); their
agreement (``kkt_vs_reduced``) bounds how well either defines "the rigid answer".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from delta_arc import _validate as v
from delta_arc.dynamics.nominal import PinocchioNominal
from delta_arc.dynamics.plants.mujoco import DeltaPlant
from delta_arc.dynamics.uncertainty import Uncertainty
from delta_arc.errors import ModelError, UnassemblableConfiguration
from delta_arc.robot import mjcf
from delta_arc.robot.geometry import HOME_DELTA

#: Drive that reaches the sampled states (as in scripts/tune_plant.py).
DRIVE_KP, DRIVE_KD = 60.0, 2.0  # [N m/rad], [N m s/rad]
DRIVE_AMPLITUDE, DRIVE_FREQUENCY = 0.3, 1.0  # [rad], [Hz]
DRIVE_STEP_TORQUE = 0.5  # [N m], square wave at 2 Hz on top of the PD
#: Random motor torques applied at each sampled state: uniform in +-TORQUE_RANGE [N m].
TORQUE_RANGE = 2.0
#: Settling time before the first sample [s] (the drive starts off its sinusoid).
SETTLE_TIME = 0.3
#: Step of the central difference that gives J_dot qdot [s].
JDOT_STEP = 1e-6


def no_uncertainty() -> Uncertainty:
    """Uncertainty with every load off: no payload change, no friction, no disturbance."""
    return Uncertainty.off(friction_on=False, disturbance_on=False)


def loop_jacobian(plant: DeltaPlant, qpos: np.ndarray | None = None) -> np.ndarray:
    """(18, nv) rod-end minus anchor site Jacobians at the plant's qpos, or at ``qpos``.

    With ``qpos`` the plant's data is left at that configuration's kinematics; callers restore it.
    """
    if qpos is not None:
        plant.data.qpos[:] = qpos
    return plant.constraint_jacobian()


def hard_constraint_acceleration(plant: DeltaPlant) -> np.ndarray:
    """(nv,) qacc of the hard-constraint closed chain at the plant's current state and controls.

    Solves ``[M J^T; J 0] [qacc; -lambda] = [f; -J_dot qdot]`` with MuJoCo's own mass matrix,
    forces and connect Jacobians. The plant's state is unchanged; ``mj_forward`` is rerun at the
    end, so ``plant.data`` holds MuJoCo's own (soft) solution afterwards.

    Args:
        plant: The plant in the state to evaluate (torques already set).

    Returns:
        The rigid generalized accelerations [rad/s^2 or m/s^2].
    """
    m, d = plant.model, plant.data
    mujoco.mj_forward(m, d)
    nv = m.nv
    mass = np.zeros((nv, nv))
    mujoco.mj_fullM(m, d, mass)
    force = d.qfrc_actuator + d.qfrc_passive + d.qfrc_applied - d.qfrc_bias
    qpos0, qvel = d.qpos.copy(), d.qvel.copy()
    jac = loop_jacobian(plant)
    # J_dot qdot = d/dt (J) qdot: central difference of J along the flow q(t +- h).
    shifted = []
    for sign in (1.0, -1.0):
        q = qpos0.copy()
        mujoco.mj_integratePos(m, q, qvel, sign * JDOT_STEP)
        shifted.append(loop_jacobian(plant, q) @ qvel)
    jdot_qdot = (shifted[0] - shifted[1]) / (2.0 * JDOT_STEP)
    d.qpos[:] = qpos0
    nc = jac.shape[0]
    kkt = np.zeros((nv + nc, nv + nc))
    kkt[:nv, :nv] = mass
    kkt[:nv, nv:] = jac.T
    kkt[nv:, :nv] = jac
    rhs = np.concatenate([force, -jdot_qdot])
    qacc = np.linalg.solve(kkt, rhs)[:nv]
    mujoco.mj_forward(m, d)
    return qacc


def _loop_jacobians(robot, model, data) -> tuple[np.ndarray, np.ndarray]:
    """(3 L, nv) loop Jacobian K and (3 L,) K_dot qvel at ``data``'s state (after mj_forward).

    The points' Jacobians and their time derivatives from MuJoCo (``mj_jac``, ``mj_jacDot``),
    first minus second point of each connect.
    """
    nv = model.nv
    rows = np.zeros((3 * len(robot.loops), nv))
    bias = np.zeros(3 * len(robot.loops))
    jacp, jdot = np.zeros((3, nv)), np.zeros((3, nv))
    for k, pair in enumerate(robot._loop_points):
        for side, sign in zip(pair, (1.0, -1.0), strict=True):
            body = side.body
            point = data.xpos[body] + data.xmat[body].reshape(3, 3) @ np.asarray(side.point)
            mujoco.mj_jac(model, data, jacp, None, point, body)
            mujoco.mj_jacDot(model, data, jdot, None, point, body)
            rows[3 * k : 3 * k + 3] += sign * jacp
            bias[3 * k : 3 * k + 3] += sign * (jdot @ data.qvel)
    return rows, bias


def rigid_reduction(robot, qpos: np.ndarray, qa_dot: np.ndarray, model=None, data=None):
    """The rigid chain's reduced M, C qa_dot and G from MuJoCo's own quantities.

    At a loop-consistent ``qpos`` with ``qvel = S qa_dot``: ``S = [I; -K_p^+ K_a]`` from the
    connect Jacobians, ``M = S^T M_q S`` (``mj_fullM``, armature included),
    ``G = S^T qfrc_bias(q, 0)`` and the velocity term
    ``S^T (M_q s + qfrc_bias(q, qvel)) - G`` with ``s = [0; -K_p^+ K_dot qvel]``.

    Args:
        robot: The `delta_arc.robot.Robot`.
        qpos: (nq,) a configuration with closed loops (`Robot.complete`).
        qa_dot: (n,) actuated rates.
        model: The ``MjModel`` to evaluate (the robot's own by default).
        data: Scratch ``MjData`` of ``model``.

    Returns:
        ``(M (n, n), C qa_dot (n,), G (n,))``.
    """
    model = robot.model if model is None else model
    data = mujoco.MjData(model) if data is None else data
    act, pas = robot.dof_adr, robot.passive_dofs
    data.qpos[:] = qpos
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    gravity = data.qfrc_bias.copy()
    jac, _ = _loop_jacobians(robot, model, data)
    pinv = np.linalg.pinv(jac[:, pas])
    s = np.zeros((model.nv, robot.n_actuated))
    s[act, np.arange(robot.n_actuated)] = 1.0
    s[pas] = -pinv @ jac[:, act]
    data.qvel[:] = s @ np.asarray(qa_dot, dtype=float)
    mujoco.mj_forward(model, data)
    _, kdot_qdot = _loop_jacobians(robot, model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    drift = np.zeros(model.nv)
    drift[pas] = -pinv @ kdot_qdot
    m_red, g_red = s.T @ mass @ s, s.T @ gravity
    return m_red, s.T @ (mass @ drift + data.qfrc_bias) - g_red, g_red


def rigid_acceleration(robot, model, data) -> np.ndarray:
    """(nv,) qacc of the hard-constraint closed chain at ``data``'s state and forces.

    ``[M K^T; K 0] [qacc; -lambda] = [f; -K_dot qvel]`` with MuJoCo's mass matrix, forces
    (``qfrc_actuator + qfrc_passive + qfrc_applied - qfrc_bias``) and connect Jacobians; the
    dependent rows of a planar loop are dropped (least squares). ``mj_forward`` is run first,
    so ``data`` holds MuJoCo's own (soft) solution afterwards.
    """
    mujoco.mj_forward(model, data)
    nv = model.nv
    mass = np.zeros((nv, nv))
    mujoco.mj_fullM(model, data, mass)
    force = data.qfrc_actuator + data.qfrc_passive + data.qfrc_applied - data.qfrc_bias
    jac, kdot_qdot = _loop_jacobians(robot, model, data)
    # Null-space form: qacc = S a + s0 with K S = 0, K s0 = -K_dot qvel; then S^T (M qacc - f) = 0.
    u, sv, vt = np.linalg.svd(jac)
    rank = int(np.sum(sv > 1e-9 * max(sv[0], 1.0)))
    basis = vt[rank:].T
    s0 = -np.linalg.pinv(jac) @ kdot_qdot
    a = np.linalg.solve(basis.T @ mass @ basis, basis.T @ (force - mass @ s0))
    return basis @ a + s0


@dataclass(frozen=True)
class FidelityResult:
    """Relative active-joint acceleration errors over the sampled states (2-norm ratios).

    Attributes:
        variant: Mass variant measured.
        samples: Number of states (each with its own random torques).
        mujoco_vs_kkt: (samples,) |a_mujoco - a_kkt| / |a_kkt|.
        mujoco_vs_reduced: (samples,) |a_mujoco - a_reduced| / |a_reduced|.
        kkt_vs_reduced: (samples,) |a_kkt - a_reduced| / |a_reduced|.
        max_closure: Largest loop-closure error over the drive [m].
    """

    variant: str
    samples: int
    mujoco_vs_kkt: np.ndarray
    mujoco_vs_reduced: np.ndarray
    kkt_vs_reduced: np.ndarray
    max_closure: float

    @property
    def worst(self) -> float:
        """Worst relative error of MuJoCo against the hard-constraint (KKT) reference."""
        return float(np.max(self.mujoco_vs_kkt))

    @property
    def median(self) -> float:
        """Median relative error of MuJoCo against the hard-constraint (KKT) reference."""
        return float(np.median(self.mujoco_vs_kkt))

    def summary(self) -> dict[str, float]:
        """Worst and median of each comparison, and the loop-closure error."""
        out: dict[str, float] = {"samples": float(self.samples)}
        for name in ("mujoco_vs_kkt", "mujoco_vs_reduced", "kkt_vs_reduced"):
            errors = getattr(self, name)
            out[f"{name}_worst"] = float(np.max(errors))
            out[f"{name}_median"] = float(np.median(errors))
        out["max_closure_m"] = self.max_closure
        return out


def _relative(a: np.ndarray, ref: np.ndarray) -> float:
    return float(np.linalg.norm(a - ref) / np.linalg.norm(ref))


def measure(
    variant: str = "distributed",
    samples: int = 100,
    seed: int = 0,
    path: str | Path | None = None,
    interval: float = 0.01,
) -> FidelityResult:
    """Samples driven states of a MuJoCo variant and compares its accelerations with the rigid ones.

    Args:
        variant: ``"distributed"`` (``models/scene.xml``) or ``"lumped"``
            (``models/scene_lumped.xml``).
        samples: Number of states; one every ``interval`` seconds of the drive after
            `SETTLE_TIME`.
        seed: Seed of the drive's phases and of the random torques.
        path: A robot MJCF to measure instead of the committed model of ``variant`` (e.g. one
            written with other physics settings); its masses must be those of ``variant``.
        interval: Simulated time between samples [s].

    Returns:
        The per-sample errors.
    """
    v.one_of("variant", variant, mjcf.VARIANTS)
    v.positive("samples", samples)
    v.positive("interval", interval)
    plant = DeltaPlant(variant, uncertainty=no_uncertainty(), path=path)
    robot = Path(path) if path is not None else mjcf.model_path(variant, scene=False)
    nominal = PinocchioNominal(variant, path=robot)
    m, d = plant.model, plant.data
    rng = np.random.default_rng(seed)
    phases = rng.uniform(0.0, 2 * math.pi, 3)
    omega = 2 * math.pi * DRIVE_FREQUENCY * rng.uniform(0.7, 1.3, 3)
    plant.reset()
    dt = plant.physics_dt
    settle = int(round(SETTLE_TIME / dt))
    every = max(1, int(round(interval / dt)))
    total = settle + every * int(samples)
    rel_kkt, rel_red, rel_refs = [], [], []
    closure = 0.0
    for k in range(1, total + 1):
        t = d.time
        target = HOME_DELTA + DRIVE_AMPLITUDE * np.sin(omega * t + phases)
        target_rate = DRIVE_AMPLITUDE * omega * np.cos(omega * t + phases)
        steps = DRIVE_STEP_TORQUE * np.sign(np.sin(2 * math.pi * 2.0 * t + phases))
        tau = DRIVE_KP * (target - plant.delta) + DRIVE_KD * (target_rate - plant.delta_dot)
        plant.set_torque(tau + steps)
        mujoco.mj_step(m, d)
        if k % 10 == 0:
            closure = max(closure, plant.loop_closure_error())
        if k <= settle or (k - settle) % every:
            continue
        held = plant.torque
        torque = rng.uniform(-TORQUE_RANGE, TORQUE_RANGE, 3)
        plant.set_torque(torque)
        rigid = hard_constraint_acceleration(plant)[plant._dadr]
        soft = d.qacc[plant._dadr].copy()
        delta, rate = plant.delta, plant.delta_dot
        terms = nominal.terms(delta, rate)
        reduced = np.linalg.solve(terms.mass_matrix, torque - terms.coriolis @ rate - terms.gravity)
        rel_kkt.append(_relative(soft, rigid))
        rel_red.append(_relative(soft, reduced))
        rel_refs.append(_relative(rigid, reduced))
        plant.set_torque(held)
        mujoco.mj_forward(m, d)
    return FidelityResult(
        variant=variant,
        samples=len(rel_kkt),
        mujoco_vs_kkt=np.array(rel_kkt),
        mujoco_vs_reduced=np.array(rel_red),
        kkt_vs_reduced=np.array(rel_refs),
        max_closure=closure,
    )


#: MuJoCo plant of each variant and the ode plant's model that is its rigid counterpart.
RIGID_COUNTERPARTS = {
    "distributed": ("mujoco", "pinocchio-distributed"),
    "lumped": ("mujoco-lumped", "pinocchio-lumped"),
}


def plant_agreement(
    variant: str = "distributed",
    duration: float = 1.2,
    early: float = 0.05,
    late: float = 1.0,
    overrides: dict | None = None,
) -> dict[str, float]:
    """The paper scenario on a MuJoCo variant and on its rigid counterpart, compared.

    The rigid counterpart is the ``ode`` plant integrating the Pinocchio reduction of the same
    MJCF (`RIGID_COUNTERPARTS`); controller, uncertainty and zero-order hold are the same.

    Args:
        variant: ``"distributed"`` or ``"lumped"``.
        duration: Simulated time [s].
        early: End of the start-up window compared [s].
        late: Start of the late window compared (to ``duration``) [s].
        overrides: Further scenario overrides (``"section.key": value``).

    Returns:
        For ``early`` and ``late`` windows: ``{window}_torque`` (max |tau_mujoco - tau_ode|,
        [N m]), ``{window}_torque_rel`` (that over max |tau_ode|), ``{window}_joint`` (max
        |delta_mujoco - delta_ode| [rad], the difference of the joint errors, as both track the
        same reference) and ``{window}_error`` (max |delta_ode - delta_d| for scale [rad]).
    """
    from delta_arc.sim import runner
    from delta_arc.sim import scenario as sc

    v.one_of("variant", variant, mjcf.VARIANTS)
    plant, model = RIGID_COUNTERPARTS[variant]
    base = sc.load("paper").with_overrides({**(overrides or {}), "run.duration": duration})
    soft = runner.run(base.with_overrides({"run.plant": plant}), record_qpos=False).log
    rigid = runner.run(
        base.with_overrides({"run.plant": "ode", "run.ode_model": model}), record_qpos=False
    ).log
    t = rigid["t"]
    out: dict[str, float] = {}
    for window, mask in (("early", t <= early), ("late", t >= late)):
        tau_gap = np.abs(soft["tau"][mask] - rigid["tau"][mask]).max()
        out[f"{window}_torque"] = float(tau_gap)
        out[f"{window}_torque_rel"] = float(tau_gap / np.abs(rigid["tau"][mask]).max())
        out[f"{window}_joint"] = float(np.abs(soft["delta"][mask] - rigid["delta"][mask]).max())
        out[f"{window}_error"] = float(np.abs(rigid["delta"][mask] - rigid["delta_d"][mask]).max())
    return out


def main() -> None:
    """Prints the acceleration fidelity and the plant agreement of both variants."""
    for variant in mjcf.VARIANTS:
        s = measure(variant, samples=200).summary()
        print(
            f"{variant}: MuJoCo vs hard-constraint KKT worst {s['mujoco_vs_kkt_worst']:.2e}"
            f" median {s['mujoco_vs_kkt_median']:.2e}; vs Pinocchio reduction worst"
            f" {s['mujoco_vs_reduced_worst']:.2e} median {s['mujoco_vs_reduced_median']:.2e};"
            f" KKT vs reduction worst {s['kkt_vs_reduced_worst']:.2e}"
            f" median {s['kkt_vs_reduced_median']:.2e}; max loop closure"
            f" {s['max_closure_m']:.2e} m ({int(s['samples'])} states)",
            flush=True,
        )
    for variant in mjcf.VARIANTS:
        plant, model = RIGID_COUNTERPARTS[variant]
        a = plant_agreement(variant)
        print(
            f"{plant} vs ode({model}), paper scenario: first 50 ms max |dtau|"
            f" {a['early_torque']:.2e} N m ({a['early_torque_rel']:.1e} rel), max |ddelta|"
            f" {a['early_joint']:.2e} rad; t >= 1 s max |dtau| {a['late_torque']:.2e} N m"
            f" ({a['late_torque_rel']:.1e} rel), max |ddelta| {a['late_joint']:.2e} rad"
            f" (max |r| there {a['late_error']:.3f} rad)",
            flush=True,
        )


if __name__ == "__main__":
    main()


# --- any robot: the soft loops against the rigid chain --------------------------------------------

#: Spread of the sampled actuated positions about the keyframe: hinges [rad], slides [m].
SAMPLE_SPREAD = {"hinge": 0.3, "slide": 0.02}
#: Spread of the sampled actuated rates: hinges [rad/s], slides [m/s].
SAMPLE_RATE = {"hinge": 1.0, "slide": 0.05}


@dataclass(frozen=True)
class ModelCheck:
    """What `check_model` measured on a robot's MJCF.

    Attributes:
        path: The file.
        mobility: Degrees of freedom of the closed chain at the keyframe (= actuated joints).
        actuated_joints: The actuated joints.
        loops: The connects closing the loops.
        keyframe_gap_m: Largest loop gap of the keyframe as written [m].
        loop_closure_error_m: Largest loop gap after completion at the keyframe [m].
        samples: Number of loop-consistent states sampled.
        as_written: Relative active-joint acceleration errors (samples,) with the file's
            connect settings, against the rigid chain.
        tuned: The same with the project's tuning rule (`delta_arc.robot.loading`).
    """

    path: str
    mobility: int
    actuated_joints: tuple[str, ...]
    loops: tuple[str, ...]
    keyframe_gap_m: float
    loop_closure_error_m: float
    samples: int
    as_written: np.ndarray
    tuned: np.ndarray

    def to_dict(self) -> dict:
        """The JSON form (`delta-arc check-model --json`)."""

        def errors(a: np.ndarray) -> dict[str, float]:
            return {
                "acceleration_error_worst": float(np.max(a)),
                "acceleration_error_median": float(np.median(a)),
            }

        return {
            "path": self.path,
            "loop_closure_error_m": self.loop_closure_error_m,
            "keyframe_gap_m": self.keyframe_gap_m,
            "mobility": self.mobility,
            "actuated_joints": list(self.actuated_joints),
            "loops": list(self.loops),
            "samples": self.samples,
            "as_written": errors(self.as_written),
            "tuned": errors(self.tuned),
        }


def _loop_gap(residual: np.ndarray) -> float:
    return float(np.linalg.norm(residual.reshape(-1, 3), axis=1).max())


def loop_consistent_states(robot, samples: int, seed: int = 0):
    """``samples`` loop-consistent states ``(qpos, qvel)`` about the keyframe, and the draws.

    Actuated positions uniform within `SAMPLE_SPREAD` of the keyframe (a draw the loops cannot
    close at is drawn again), rates within `SAMPLE_RATE`, the passive ones by the velocity map.
    """
    m = robot.model
    kinds = [
        "slide" if int(m.jnt_type[m.dof_jntid[d]]) == int(mujoco.mjtJoint.mjJNT_SLIDE) else "hinge"
        for d in robot.dof_adr
    ]
    spread = np.array([SAMPLE_SPREAD[k] for k in kinds])
    rate = np.array([SAMPLE_RATE[k] for k in kinds])
    rng = np.random.default_rng(seed)
    states: list[tuple[np.ndarray, np.ndarray]] = []
    for _ in range(20 * samples):
        if len(states) == samples:
            break
        q_act = robot.home + rng.uniform(-1.0, 1.0, robot.n_actuated) * spread
        qa_dot = rng.uniform(-1.0, 1.0, robot.n_actuated) * rate
        try:
            qpos = robot.complete(q_act)
        except UnassemblableConfiguration:
            continue
        states.append((qpos, robot.velocity_map(qpos) @ qa_dot))
    if len(states) < samples:
        raise ModelError(robot.path, f"only {len(states)} of {samples} sampled states assemble")
    return states


def acceleration_errors(robot, model, states, seed: int = 0) -> np.ndarray:
    """(samples,) |a_soft - a_rigid| / |a_rigid| of the actuated joints at each state.

    Random generalized forces on the actuated joints (uniform, up to twice the keyframe's
    gravity load, at least 0.1 N m or N) drive each state; the soft accelerations are
    MuJoCo's (``mj_forward`` of ``model``), the rigid ones `rigid_acceleration`'s.
    """
    data = mujoco.MjData(model)
    data.qpos[:] = robot.home_qpos
    mujoco.mj_forward(model, data)
    hold = np.abs(rigid_reduction(robot, robot.home_qpos, np.zeros(robot.n_actuated))[2])
    scale = 2.0 * max(float(hold.max()), 0.1)
    rng = np.random.default_rng(seed)
    act = robot.dof_adr
    out = []
    for qpos, qvel in states:
        data.qpos[:], data.qvel[:] = qpos, qvel
        data.ctrl[:] = 0.0
        data.qfrc_applied[:] = 0.0
        data.qfrc_applied[act] = rng.uniform(-scale, scale, robot.n_actuated)
        rigid = rigid_acceleration(robot, model, data)[act]
        soft = data.qacc[act]
        out.append(_relative(soft, rigid))
    return np.array(out)


def check_model(
    path: str | Path,
    actuated: list[str] | None = None,
    end_effector: str | None = None,
    keyframe: str | None = "home",
    samples: int = 50,
    seed: int = 0,
) -> ModelCheck:
    """Loop closure, mobility and the soft loops' acceleration error of any robot's MJCF.

    Args:
        path: The MJCF.
        actuated: The actuated joints (by default those the actuators drive).
        end_effector: The end-effector site (checked to exist).
        keyframe: The keyframe the loops are closed at.
        samples: Loop-consistent states sampled (at least 50 for the figures).
        seed: Seed of the states and forces.

    Raises:
        ModelError, UnknownNameError: As `Robot.from_mjcf` does (one line each).
    """
    from delta_arc.robot import Robot, loading

    v.positive("samples", samples)
    robot = Robot.from_mjcf(path, actuated, end_effector, keyframe, "tuned")
    written = robot._keyframe_qpos(keyframe)
    states = loop_consistent_states(robot, int(samples), seed)
    errors = {}
    for settings in loading.CONSTRAINT_SETTINGS:
        model = loading.load_model(path, settings)
        errors[settings] = acceleration_errors(robot, model, states, seed)
    return ModelCheck(
        path=str(path),
        mobility=robot.mobility,
        actuated_joints=robot.actuated_joints,
        loops=robot.loops,
        keyframe_gap_m=_loop_gap(robot.closure_residual(written)),
        loop_closure_error_m=_loop_gap(robot.closure_residual(robot.home_qpos)),
        samples=len(states),
        as_written=errors["as-written"],
        tuned=errors["tuned"],
    )


def format_check(check: ModelCheck) -> str:
    """The human-readable report of `check_model`."""
    d = check.to_dict()
    lines = [
        f"{check.path}: {len(check.loops)} loop(s) ({', '.join(check.loops)}), mobility "
        f"{check.mobility}, actuated {', '.join(check.actuated_joints)}",
        f"loop closure at the keyframe: {d['keyframe_gap_m']:.2e} m as written, "
        f"{d['loop_closure_error_m']:.2e} m after completion",
        f"active-joint acceleration error vs the rigid chain ({check.samples} states):",
    ]
    for name in ("as_written", "tuned"):
        e = d[name]
        lines.append(
            f"  {name.replace('_', ' '):>10}: worst {e['acceleration_error_worst']:.2e}, "
            f"median {e['acceleration_error_median']:.2e}"
        )
    return "\n".join(lines)
