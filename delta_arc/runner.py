"""The fixed-rate control loop: the runner owns the clock, the controller is called per tick.

Every control period the runner reads the plant, asks the controller for a torque and holds it
(zero-order hold) over ``n_substeps = control_dt / physics_dt`` physics steps, a whole number or
the scenario is refused. The MuJoCo plant applies the uncertainty at every physics step. Three ways
of driving MuJoCo are implemented and measured by scripts/bench_sim.py:

- ``compiled``: one compiled kernel per tick (`kernels.tick`) observes, computes the torque, logs
  and applies the uncertainty; Python only calls it and ``mj_step``. It covers the MuJoCo plants
  with any of the three controllers and nominal models, and is what ``auto`` (the default)
  picks for them. With the lumped model it runs the Python loop's kernels: same log, bit for
  bit; a Pinocchio model runs as its compiled twin (`kernels.pin_terms`, equal to Pinocchio to
  rounding), so the logs agree to rounding.
- ``python``: the runner's own loop over ``mj_step`` calling the controller objects, and
  Pinocchio itself for a Pinocchio model; ``auto`` picks it where ``compiled`` does not apply.
- ``callback``: ``mujoco.set_mjcb_control`` fires on every step and runs the controller on ticks.

A run that diverges (non-finite state, joint speed or loop-closure error past its limit, the state
leaving the workspace) stops with `SimulationDiverged` naming the time and the reason; the log up
to then is kept. Ctrl-C stops a run the same way. Same scenario, same log, bit for bit.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time as _time
from dataclasses import dataclass
from typing import Any

import numpy as np

from delta_arc import kernels, mjcf
from delta_arc.control import ARC, ARCParameters, Controller, NominalControl, Observation, PDGravity
from delta_arc.errors import (
    ConfigError,
    ConfigurationOutsideWorkspace,
    ModelError,
    SimulationDiverged,
)
from delta_arc.geometry import DeltaGeometry
from delta_arc.nominal import LumpedNominal, NominalModel, PinocchioNominal
from delta_arc.ode import OdePlant
from delta_arc.plant import DeltaPlant
from delta_arc.runlog import RunLog
from delta_arc.scenario import Scenario
from delta_arc.trajectory import FixedPoint, Helix, JointReference, PickAndPlace, Trajectory
from delta_arc.uncertainty import Uncertainty

# --- building a scenario's parts -----------------------------------------------------------------


def build_uncertainty(scenario: Scenario) -> Uncertainty:
    """The plant's uncertainty from the ``[uncertainty]`` section."""
    return scenario.uncertainty.build()


def build_trajectory(scenario: Scenario) -> Trajectory:
    """The desired path from the ``[trajectory]`` section."""
    t = scenario.trajectory
    if t.kind == "helix":
        return Helix(t.radius, t.omega, t.depth, t.descent)
    if t.kind == "pick_and_place":
        return PickAndPlace(t.pick, t.place, t.lift, t.leg_time, t.dwell)
    return FixedPoint(t.point)


def build_nominal(scenario: Scenario, geometry: DeltaGeometry | None = None) -> NominalModel:
    """The controller's nominal model (payload = the nominal platform mass)."""
    name = scenario.controller.nominal_model
    mass = scenario.uncertainty.platform_mass
    if name == "lumped":
        return LumpedNominal(geometry, platform_mass=mass)
    return PinocchioNominal(name.removeprefix("pinocchio-"), platform_mass=mass, geometry=geometry)


def resolve_gamma(scenario: Scenario) -> tuple[float, dict[str, Any]]:
    """Gamma for the controller: the given number, or gamma_opt of the design for beta.

    Returns:
        ``(gamma, info)``; info records where gamma came from.
    """
    c = scenario.controller
    if not isinstance(c.gamma, str):
        return float(c.gamma), {"gamma_source": "given"}
    from delta_arc import design

    result = design.design(design.Weights.of(c.beta), mode=c.design_mode)
    return float(result.gamma_opt), {
        "gamma_source": f"design({c.design_mode}) for beta={list(c.beta)}",
        "J_min": float(result.j_min),
    }


def build_controller(
    scenario: Scenario, model: NominalModel, uncertainty: Uncertainty, gamma: float
) -> Controller:
    """The controller named by ``controller.kind``."""
    c = scenario.controller
    limit = c.torque_limit or None
    if c.kind == "pd":
        return PDGravity(model, c.kp, c.kd, torque_limit=limit)
    # ControllerSettings carries every ARCParameters field under the same name.
    shared = {f.name: getattr(c, f.name) for f in dataclasses.fields(ARCParameters)}
    params = ARCParameters(**{**shared, "gamma": gamma})
    cls = ARC if c.kind == "arc" else NominalControl
    return cls(model, params, uncertainty, torque_limit=limit)


def build_plant(scenario: Scenario, uncertainty: Uncertainty, geometry: DeltaGeometry):
    """The plant named by ``run.plant``, its physics timestep set from the scenario."""
    run = scenario.run
    if run.plant == "ode":
        return OdePlant(uncertainty, geometry, rtol=run.ode_rtol, model=run.ode_model)
    variant = "lumped" if run.plant == "mujoco-lumped" else "distributed"
    plant = DeltaPlant(variant, uncertainty=uncertainty, geometry=geometry)
    plant.model.opt.timestep = run.physics_dt
    return plant


# --- results -------------------------------------------------------------------------------------


@dataclass
class RunResult:
    """What a run produced.

    Attributes:
        log: The per-tick log (partial if the run stopped early).
        summary: Metrics and run parameters (see `summarize`).
        divergence: The divergence that stopped the run, if any.
        interrupted: Whether Ctrl-C stopped the run.
    """

    log: RunLog
    summary: dict[str, Any]
    divergence: SimulationDiverged | None = None
    interrupted: bool = False


def summarize(log: RunLog, settle_time: float = 1.0) -> dict[str, Any]:
    """Tracking, adaptation and effort metrics of a log (errors after ``settle_time``).

    Returns:
        A dict of floats (nan where a metric has no samples).
    """
    t = log["t"]
    n = len(t)
    dt = float(log.meta.get("control_dt_s", t[1] - t[0] if n > 1 else math.nan))
    late = t >= settle_time - 1e-12
    r = log.r
    cart = np.linalg.norm(log["platform_pos"] - log["platform_pos_d"], axis=1)
    rho = log["rho_hat"]
    tau = log["tau"]

    def stat(fn, x):
        return float(fn(x)) if x.size else math.nan

    rho_valid = np.where(np.isfinite(rho), rho, -np.inf)
    k_rho = int(np.argmax(rho_valid)) if n and np.isfinite(rho).any() else None
    return {
        "rms_joint_error_rad_after_1s": stat(lambda x: np.sqrt(np.mean(x**2)), r[late]),
        "max_joint_error_rad_after_1s": stat(np.max, np.abs(r[late])),
        "max_cartesian_error_m_after_1s": stat(np.max, cart[late]),
        "max_joint_error_rad": stat(np.max, np.abs(r)),
        "final_joint_error_rad": float(np.max(np.abs(r[-1]))) if n else math.nan,
        "max_rho_hat": float(rho[k_rho]) if k_rho is not None else math.nan,
        "t_max_rho_hat_s": float(t[k_rho]) if k_rho is not None else math.nan,
        "final_rho_hat": float(rho[-1]) if n else math.nan,
        "max_abs_torque_nm": stat(np.max, np.abs(tau)),
        "torque_l2_integral": float(np.sum(tau**2) * dt) if n else math.nan,
        "max_loop_closure_error_m": stat(np.max, log["loop_closure_error"]),
    }


# --- the loop ------------------------------------------------------------------------------------


#: The documented keys of a run's summary.json (more may be present).
SUMMARY_KEYS = (
    "controller",
    "plant",
    "nominal_model",
    "loop",
    "gamma",
    "control_rate_hz",
    "physics_dt_s",
    "final_time_s",
    "rms_joint_error_rad_after_1s",
    "max_joint_error_rad_after_1s",
    "max_cartesian_error_m_after_1s",
    "max_rho_hat",
    "t_max_rho_hat_s",
    "max_abs_torque_nm",
    "torque_l2_integral",
    "max_loop_closure_error_m",
    "wall_time_s",
    "realtime_factor",
    "diverged",
    "diverged_at_s",
    "divergence_reason",
)


class _Divergence(Exception):
    def __init__(self, time: float, reason: str) -> None:
        self.time, self.reason = time, reason


def run(scenario: Scenario, *, progress: bool = False, record_qpos: bool = True) -> RunResult:
    """Simulates a scenario with single-threaded BLAS (see `_run`)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        return _run(scenario, progress=progress, record_qpos=record_qpos)


def _run(scenario: Scenario, *, progress: bool = False, record_qpos: bool = True) -> RunResult:
    """Simulates a scenario; never raises for divergence or Ctrl-C (see `RunResult`).

    Args:
        scenario: What to run.
        progress: Show a progress bar on stderr.
        record_qpos: Log the MuJoCo qpos every tick (needed for 3-D views and video).

    Raises:
        ConfigError: For a control rate that is not a whole number of physics steps.
        UnreachablePath: If the desired path leaves the workspace (checked before running).
    """
    geometry = DeltaGeometry()
    rs = scenario.run
    plant_is_ode = rs.plant == "ode"
    substeps = 1 if plant_is_ode else rs.substeps()
    dt = rs.control_dt
    ticks = int(math.floor(rs.duration / dt + 1e-9))
    reference = build_trajectory(scenario).joints(np.arange(ticks) * dt, geometry)
    uncertainty = build_uncertainty(scenario)
    model = build_nominal(scenario, geometry)
    gamma, gamma_info = resolve_gamma(scenario)
    controller = build_controller(scenario, model, uncertainty, gamma)
    plant = build_plant(scenario, uncertainty, geometry)
    qpos_model = plant.model if not plant_is_ode else None
    nq = qpos_model.nq if qpos_model is not None else _robot_nq()
    meta = {
        "scenario": scenario.to_dict(),
        "controller": controller.name,
        "nominal_model": model.name,
        "plant": rs.plant,
        "variant": "lumped" if rs.plant != "mujoco" else "distributed",
        "gamma": gamma,
        **gamma_info,
        "control_rate_hz": rs.control_rate_hz,
        "control_dt_s": dt,
        "physics_dt_s": None if plant_is_ode else rs.physics_dt,
        "n_substeps": substeps,
    }
    loop = resolve_loop(rs.loop, plant, model, controller)
    meta["loop"] = loop
    log = RunLog.allocate(ticks, nq, meta)
    controller.reset()
    plant.reset(
        delta=np.array(scenario.initial.delta), delta_dot=np.array(scenario.initial.delta_dot)
    )
    compiled = (
        _CompiledLoop(plant, controller, model, reference, log, dt, substeps, rs, record_qpos)
        if loop == "compiled"
        else None
    )  # built (and its kernels compiled or loaded from cache) before the clock starts
    if compiled is None:
        _warm_up(plant, controller, reference, dt)
    bar = _progress(ticks, progress)
    divergence: SimulationDiverged | None = None
    interrupted = False
    wall0 = _time.perf_counter()
    try:
        if compiled is not None:
            compiled.run(bar)
        elif loop == "callback":
            _loop_callback(plant, controller, reference, log, dt, substeps, rs, record_qpos, bar)
        else:
            _loop_python(plant, controller, reference, log, dt, substeps, rs, record_qpos, bar)
    except _Divergence as exc:
        divergence = SimulationDiverged(exc.time, exc.reason)
    except KeyboardInterrupt:
        interrupted = True
    wall = _time.perf_counter() - wall0
    if bar is not None:
        bar.close()
    if plant_is_ode and record_qpos and log.size:
        log.arrays["qpos"][: log.size] = closed_chain_qpos(geometry, log["delta"])
    final_time = log.size * dt if divergence is None else divergence.time
    summary = {
        "scenario": scenario.name,
        "controller": controller.name,
        "plant": rs.plant,
        "nominal_model": model.name,
        "gamma": gamma,
        "control_rate_hz": rs.control_rate_hz,
        "physics_dt_s": None if plant_is_ode else rs.physics_dt,
        "loop": loop,
        "final_time_s": final_time,
        **summarize(log),
        "wall_time_s": wall,
        "realtime_factor": final_time / wall if wall > 0 else math.nan,
        "diverged": divergence is not None,
        "diverged_at_s": divergence.time if divergence else None,
        "divergence_reason": divergence.reason if divergence else None,
        "interrupted": interrupted,
        "mujoco_warnings": plant.warnings() if not plant_is_ode else {},
    }
    log.meta["summary"] = summary
    return RunResult(log, summary, divergence, interrupted)


def _warm_up(plant, controller, ref: JointReference, dt: float) -> None:
    """Compiles (or loads from cache) the kernels the Python loop calls, before the clock starts.

    One controller step on the first observation, then a reset; the plant's load and loop-closure
    error too.
    """
    if not len(ref.t):
        return  # a run shorter than one tick calls nothing
    obs = Observation(
        0.0, plant.delta, plant.delta_dot, ref.delta[0], ref.delta_dot[0], ref.delta_ddot[0]
    )
    # Outside the workspace: the run itself reports it, at its time.
    with contextlib.suppress(ConfigurationOutsideWorkspace):
        controller.step(obs, dt)
    controller.reset()
    plant.uncertainty.joint_load_floats(0.0, obs.delta_dot)
    plant.last_loop_closure_error()


def _progress(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="tick", desc="simulate", mininterval=0.5, leave=False)


def _write_row(
    log, k, obs: Observation, plant, ref: JointReference, tau, rho, gamma_bound, record_qpos
):
    a = log.arrays
    t = obs.t
    a["t"][k] = t
    a["delta"][k] = obs.delta  # the state the controller saw, read from the plant once
    a["delta_dot"][k] = obs.delta_dot
    a["delta_d"][k] = ref.delta[k]
    a["delta_d_dot"][k] = ref.delta_dot[k]
    a["delta_d_ddot"][k] = ref.delta_ddot[k]
    a["tau"][k] = tau
    a["rho_hat"][k] = rho
    a["gamma_bound"][k] = gamma_bound
    a["platform_pos"][k] = plant.platform_pos
    a["platform_pos_d"][k] = ref.p[k]
    a["loop_closure_error"][k] = plant.last_loop_closure_error()
    unc = plant.uncertainty
    a["platform_mass"][k] = unc.platform_mass_at(t)
    a["normal_force"][k] = unc.normal_force_at(t)
    a["disturbance"][k] = unc.disturbance_at(t)
    if record_qpos and isinstance(plant, DeltaPlant):
        a["qpos"][k] = plant.data.qpos
    log.size = k + 1


def _control_tick(plant, controller, ref, log, k, dt, rs, record_qpos, bar) -> None:
    """One control tick: observe, compute and log the torque, check it, hold it."""
    t = float(ref.t[k])
    obs = Observation(
        t, plant.delta, plant.delta_dot, ref.delta[k], ref.delta_dot[k], ref.delta_ddot[k]
    )
    rho = controller.rho_hat  # the estimate this tick's torque uses
    try:
        tau = controller.step(obs, dt)
    except ConfigurationOutsideWorkspace as exc:
        raise _Divergence(t, f"left the workspace: {exc.reason}") from None
    _write_row(log, k, obs, plant, ref, tau, rho, controller.gamma_bound, record_qpos)
    _check_torque(tau, t, rs)
    plant.set_torque(tau)
    if bar is not None and k % 200 == 0:
        bar.update(min(200, len(ref.t) - bar.n))


def _check_torque(tau: np.ndarray, t: float, rs) -> None:
    peak = float(np.max(np.abs(tau)))  # nan if any is nan, as in kernels.tick
    if not peak <= rs.max_torque:
        raise _Divergence(t, _torque_reason(peak, rs))


def _torque_reason(peak: float, rs) -> str:
    return f"torque {peak:.3g} N m > run.max_torque={rs.max_torque:g}"


def _speed_reason(speed: float, rs) -> str:
    return f"joint speed {speed:.3g} rad/s > run.max_joint_speed={rs.max_joint_speed:g}"


def _closure_reason(closure: float, rs) -> str:
    return (
        f"loop-closure error {closure:.3g} m > "
        f"run.max_loop_closure_error={rs.max_loop_closure_error:g}"
    )


def _check(plant, t: float, rs) -> None:
    if not plant.is_finite():
        raise _Divergence(t, "non-finite state")
    speed = max(abs(x) for x in plant.delta_dot.tolist())
    if speed > rs.max_joint_speed:
        raise _Divergence(t, _speed_reason(speed, rs))
    closure = plant.last_loop_closure_error()
    if closure > rs.max_loop_closure_error:
        raise _Divergence(t, _closure_reason(closure, rs))


def _loop_python(plant, controller, ref, log, dt, substeps, rs, record_qpos, bar) -> None:
    ode = isinstance(plant, OdePlant)
    for k in range(len(ref.t)):
        _control_tick(plant, controller, ref, log, k, dt, rs, record_qpos, bar)
        t_next = (k + 1) * dt
        try:
            if ode:
                plant.advance(dt)
            else:
                plant.step(substeps)
        except ConfigurationOutsideWorkspace as exc:  # the ode plant's model left its domain
            raise _Divergence(t_next, f"left the workspace: {exc.reason}") from None
        _check(plant, t_next, rs)


def _loop_callback(plant, controller, ref, log, dt, substeps, rs, record_qpos, bar) -> None:
    import mujoco

    step_count = [0]
    errors: list[BaseException] = []
    ticks = len(ref.t)

    def callback(m, d) -> None:
        try:
            step = step_count[0]
            step_count[0] = step + 1
            if step % substeps == 0:
                k = step // substeps
                if k > 0:
                    _check(plant, k * dt, rs)
                if k < ticks:
                    _control_tick(plant, controller, ref, log, k, dt, rs, record_qpos, bar)
            plant._apply_uncertainty()
        except BaseException as exc:  # MuJoCo swallows exceptions raised inside its callbacks
            errors.append(exc)
            d.qpos[:] = math.nan  # makes mj_step bail out quickly

    mujoco.set_mjcb_control(callback)
    try:
        m, d = plant.model, plant.data
        for _ in range(ticks):
            mujoco.mj_step(m, d, substeps)
            if errors:
                raise errors[0]
        _check(plant, ticks * dt, rs)
    finally:
        mujoco.set_mjcb_control(None)


def resolve_loop(requested: str, plant, model: NominalModel, controller: Controller) -> str:
    """The loop a run uses: ``"compiled"``, ``"python"`` or ``"callback"`` (``"python"`` for ode).

    Raises:
        ConfigError: For ``"compiled"`` where it does not apply (says why).
    """
    if isinstance(plant, OdePlant):
        return "python"
    why_not = _compiled_unsupported(model, controller)
    if requested == "auto":
        return "python" if why_not else "compiled"
    if requested == "compiled" and why_not:
        raise ConfigError("run.loop", requested, "'auto' or 'python' for this scenario", why_not)
    return requested


def _compiled_unsupported(model: NominalModel, controller: Controller) -> str | None:
    if type(model) not in (LumpedNominal, PinocchioNominal):
        return f"the compiled loop has no kernel for the nominal model {model.name!r}"
    if isinstance(model, PinocchioNominal):
        try:
            model.compiled_arrays()
        except ModelError as exc:
            return f"the compiled twin cannot take this model: {exc}"
    if type(controller) not in (ARC, NominalControl, PDGravity):
        return f"the compiled loop has no kernel for controller {type(controller).__name__}"
    return None


class _CompiledLoop:
    """The ``compiled`` loop: `kernels.tick` per control period, then the physics steps.

    Python calls the tick kernel (which first checks the state the last period left), ``mj_step``
    and, between the physics steps of a period, `kernels.apply_uncertainty`; `kernels.check`
    once more after the last period. The kernel writes a row buffer that is
    copied into the log at the end (also after a divergence or Ctrl-C); the channels that depend on
    time only (reference, uncertainty signals) are filled there as in `_write_row`.
    """

    def __init__(
        self, plant: DeltaPlant, controller, model: NominalModel, ref, log, dt, substeps, rs,
        record_qpos,
    ) -> None:  # fmt: skip
        import numba

        self.plant, self.controller, self.model = plant, controller, model
        self.ref, self.log, self.dt, self.substeps, self.rs = ref, log, dt, substeps, rs
        self.record_qpos = record_qpos
        m, d = plant.model, plant.data
        p = plant
        indices = {
            **{f"qadr{j}": p._qadr[j] for j in range(3)},
            **{f"dadr{j}": p._dadr[j] for j in range(3)},
            **{f"slide_qadr{j}": p._slide_qadr[j] for j in range(3)},
            **{f"ctrl{j}": p._ctrl[j] for j in range(3)},
            "platform_body": p._platform,
            "record_qpos": int(record_qpos),
        }
        self.idx = np.array([indices[n] for n in kernels.INDEX_FIELDS], dtype=np.int64)
        values = {
            "mass0": p._mass0,
            **{f"inertia0_{a}": p._inertia0[j] for j, a in enumerate("xyz")},
            **{f"slide_origin_{a}": p._slide_origin[j] for j, a in enumerate("xyz")},
            "max_torque": rs.max_torque,
            "max_joint_speed": rs.max_joint_speed,
            "max_loop_closure_error": rs.max_loop_closure_error,
        }
        self.plant_f = np.array([values[n] for n in kernels.PLANT_FIELDS], dtype=float)
        self.loop_rows = np.asarray(p._loop_rows, dtype=np.int64)
        self.ref10 = np.ascontiguousarray(
            np.column_stack([ref.t, ref.delta, ref.delta_dot, ref.delta_ddot])
        )
        assert self.ref10.shape[1] == kernels.REF_WIDTH
        self.rows = np.zeros((len(ref.t), kernels.ROW_QPOS + m.nq))
        self.out = np.zeros(1)
        c = controller
        limit = c.torque_limit
        if isinstance(c, PDGravity):
            self.prm = kernels.controller_params(kernels.KIND_PD, None, limit, c.kp, c.kd)
            self.u_nominal = Uncertainty().nominal().params  # unused by PD
        else:
            self.prm = kernels.controller_params(c._kind, c.params, limit)
            self.u_nominal = c.nominal.params
        self.state = np.array([c.rho_hat, c.gamma_bound], dtype=float)
        self.geo = model.geometry.scalar().params
        if isinstance(model, LumpedNominal):
            self.nominal = kernels.NOMINAL_LUMPED
            self.lump = model.params()
            self.pin_i, self.pin_f = np.zeros(1, np.int64), np.zeros(1)
        else:  # resolve_loop picks this loop only for the two
            assert isinstance(model, PinocchioNominal)
            self.nominal = kernels.NOMINAL_PINOCCHIO
            self.lump = np.zeros(4)
            self.pin_i, self.pin_f = model.compiled_arrays()
        self.size = 0
        tick_args = self._tick_args(0)
        check_args = (d.qpos, d.qvel, d.efc_pos, self.loop_rows, self.idx, self.plant_f, self.out)
        apply_args = (
            d.time, d.qvel, self.idx[3:6], plant.uncertainty.params, int(self.idx[12]),
            self.plant_f[0], self.plant_f[1:4], m.body_mass, m.body_inertia, d.qfrc_applied,
        )  # fmt: skip
        precompile = (
            (kernels.tick, tick_args), (kernels.check, check_args),
            (kernels.apply_uncertainty, apply_args),
        )  # fmt: skip
        for fn, args in precompile:
            fn.compile(tuple(numba.typeof(a) for a in args))

    def _tick_args(self, k: int) -> tuple:
        m, d = self.plant.model, self.plant.data
        return (
            k, d.time, d.qpos, d.qvel, d.efc_pos, self.loop_rows, d.ctrl, d.qfrc_applied,
            m.body_mass, m.body_inertia, self.idx, self.plant_f, self.ref10, self.geo,
            self.nominal, self.lump, self.pin_i, self.pin_f, self.prm,
            self.plant.uncertainty.params, self.u_nominal, self.state, self.dt, self.rows,
            self.out,
        )  # fmt: skip

    def run(self, bar) -> None:
        """Runs every tick; raises `_Divergence` (the log is kept either way)."""
        try:
            self._run(bar)
        finally:
            self._finish()

    def _run(self, bar) -> None:
        import mujoco

        plant, m, d = self.plant, self.plant.model, self.plant.data
        idx, plant_f, loop_rows, out = self.idx, self.plant_f, self.loop_rows, self.out
        qpos, qvel, ctrl, qfrc = d.qpos, d.qvel, d.ctrl, d.qfrc_applied
        body_mass, body_inertia = m.body_mass, m.body_inertia
        ref10, geo, prm = self.ref10, self.geo, self.prm
        nominal, lump, pin_i, pin_f = self.nominal, self.lump, self.pin_i, self.pin_f
        u_plant, u_nominal = plant.uncertainty.params, self.u_nominal
        state, rows = self.state, self.rows
        dadr, platform, mass0, inertia0 = idx[3:6], int(idx[12]), plant_f[0], plant_f[1:4]
        tick, check = kernels.tick, kernels.check
        apply, step = kernels.apply_uncertainty, mujoco.mj_step
        dt, extra_steps = self.dt, self.substeps - 1
        ticks = len(ref10)
        for k in range(ticks):
            status = tick(
                k, d.time, qpos, qvel, d.efc_pos, loop_rows, ctrl, qfrc, body_mass, body_inertia,
                idx, plant_f, ref10, geo, nominal, lump, pin_i, pin_f, prm, u_plant, u_nominal,
                state, dt, rows, out,
            )  # fmt: skip
            if status:
                self._raise_tick(status, k)
            self.size = k + 1
            step(m, d)
            for _ in range(extra_steps):
                apply(d.time, qvel, dadr, u_plant, platform, mass0, inertia0, body_mass,
                      body_inertia, qfrc)  # fmt: skip
                step(m, d)
            if bar is not None and k % 200 == 0:
                bar.update(min(200, ticks - bar.n))
        status = check(qpos, qvel, d.efc_pos, loop_rows, idx, plant_f, out)  # the last period
        if status:
            self._raise_tick(status, ticks)

    def _raise_tick(self, status: int, k: int) -> None:
        if status in kernels.CHECK_STATUSES:  # the state the last period left, at k dt
            self._raise_check(status, k * self.dt)
        t = float(self.ref.t[k])
        if status == kernels.STATUS_TORQUE:
            self.size = k + 1  # the row is written, as in the python loop
            raise _Divergence(t, _torque_reason(float(self.out[0]), self.rs))
        if status == kernels.STATUS_SINGULAR:
            reason = "the loop-closure Jacobian is singular"  # as PinocchioNominal.reduction
        else:
            reason = self.model.geometry.scalar().error(status, self.plant.delta).reason
        raise _Divergence(t, f"left the workspace: {reason}")

    def _raise_check(self, status: int, t: float) -> None:
        value = float(self.out[0])
        if status == kernels.STATUS_NONFINITE:
            raise _Divergence(t, "non-finite state")
        if status == kernels.STATUS_SPEED:
            raise _Divergence(t, _speed_reason(value, self.rs))
        raise _Divergence(t, _closure_reason(value, self.rs))

    def _finish(self) -> None:
        """Copies the rows written into the log; fills the time-only channels; syncs the objects."""
        n, a, ref, rows = self.size, self.log.arrays, self.ref, self.rows
        for name, (lo, hi) in kernels.ROW_FIELDS.items():
            a[name][:n] = rows[:n, lo] if hi == lo + 1 else rows[:n, lo:hi]
        if self.record_qpos:
            a["qpos"][:n] = rows[:n, kernels.ROW_QPOS :]
        a["t"][:n] = ref.t[:n]
        a["delta_d"][:n], a["delta_d_dot"][:n] = ref.delta[:n], ref.delta_dot[:n]
        a["delta_d_ddot"][:n], a["platform_pos_d"][:n] = ref.delta_ddot[:n], ref.p[:n]
        unc = self.plant.uncertainty
        times = ref.t[:n].tolist()
        a["platform_mass"][:n] = [unc.platform_mass_at(t) for t in times]
        a["normal_force"][:n] = [unc.normal_force_at(t) for t in times]
        if n:
            a["disturbance"][:n] = [unc.disturbance_at(t) for t in times]
        self.log.size = n
        if isinstance(self.controller, ARC) and self.controller._kind == kernels.KIND_ARC:
            self.controller.rho_hat, self.controller.gamma_bound = map(float, self.state)
        self.plant._torque[:] = self.plant.data.ctrl[self.plant._ctrl]


# --- qpos for the ode plant ----------------------------------------------------------------------


def _robot_nq() -> int:
    import mujoco

    return mujoco.MjModel.from_xml_path(str(mjcf.model_path("lumped", scene=False))).nq


def closed_chain_qpos(geometry: DeltaGeometry, delta: np.ndarray) -> np.ndarray:
    """(T, nq) MuJoCo qpos of the closed chain for (T, 3) active angles (closed form)."""
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(mjcf.model_path("lumped", scene=False)))
    config = mjcf.closed_chain_configuration(geometry, delta)
    qpos = np.tile(model.qpos0, (len(delta), 1))
    for name, values in config.joint_values().items():
        qpos[:, model.joint(name).qposadr[0]] = values
    ball = model.joint(mjcf.PLATFORM_BALL).qposadr[0]
    qpos[:, ball : ball + 4] = (1.0, 0.0, 0.0, 0.0)
    return qpos
