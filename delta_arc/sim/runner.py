"""The fixed-rate control loop: the runner owns the clock, the components do the rest.

Every control period the runner observes the plant through the sensing stage
(`delta_arc.sim.sensing`: noise, encoder quantisation, rate estimate, delay), asks the controller
for a torque, saturates it and passes it through the actuation stage (`delta_arc.sim.actuation`:
motor lag, torque noise), and holds the applied torque (zero-order hold) over
``n_substeps = control_dt / physics_dt`` physics steps, a whole number or the scenario is
refused. Both stages are ideal by default (the exact state, the exact torque); their noise is
drawn per block from ``run.seed``. The plant (`delta_arc.dynamics.plants.Plant`: MuJoCo, or the
rigid ``ode`` reference) applies the uncertainty at every physics step; the runner drives every
plant through that protocol alone. Everything is sized by the plant's ``n_actuated``. A run
goes in blocks of ticks: the trajectory is sampled for the block, the block runs, its rows go
to the sinks (the streamed log, the recording, a viewer) and to the running metrics, so memory
does not grow with the duration.

Two loops, chosen by ``run.loop``:

- ``compiled``: each block is one compiled call (`delta_arc.sim.compiled_loop`) composed from the
  components' compiled forms: the controller's ``step``, the nominal model's ``terms`` and the
  plant's kernels (for MuJoCo: its arrays and ``mj_step``). No Python runs between ticks.
  ``auto`` (the default) picks it whenever every component has a compiled form, built-in or the
  user's.
- ``python``: the runner's own loop calling the Python objects: any controller (a user's pure
  Python one), Pinocchio itself, and a plant without a compiled form (the ``ode`` plant). It is
  the reference the compiled loop is tested against (same log, bit for bit, for the kernels both
  execute).

A run that diverges (non-finite state, joint speed or loop-closure error past its limit, a torque
past ``run.max_torque``, the state leaving the workspace) stops with `SimulationDiverged` naming
the time and the reason; the log up to then is kept. Ctrl-C stops a run the same way. Same
scenario, same log, bit for bit.
"""

from __future__ import annotations

import contextlib
import functools
import math
import time as _time
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from delta_arc import _validate as v
from delta_arc import status
from delta_arc.control import BuildContext, Controller, Observation
from delta_arc.control.base import model_size
from delta_arc.dynamics.nominal import LumpedNominal, NominalModel, PinocchioNominal
from delta_arc.dynamics.plants import base as plants
from delta_arc.dynamics.plants.base import Plant
from delta_arc.dynamics.uncertainty import Uncertainty
from delta_arc.errors import (
    ConfigError,
    ConfigurationOutsideWorkspace,
    DeltaArcError,
    ModelError,
    SimulationDiverged,
)
from delta_arc.robot.geometry import DeltaGeometry
from delta_arc.sim import compiled_loop as cl
from delta_arc.sim.actuation import Actuation
from delta_arc.sim.runlog import CHANNELS, LogBuffer, RunLog, channel_shapes
from delta_arc.sim.scenario import Scenario
from delta_arc.sim.sensing import Sensing
from delta_arc.trajectory import (
    TRAJECTORIES,
    JointReference,
    JointWaypoints,
    Trajectory,
    Waypoints,
    task_waypoints_in_joints,
)

#: Ticks per block: ~0.5 s simulated at 4 kHz; tens of milliseconds of wall time compiled.
BLOCK_TICKS = 2000
#: Log channels copied from the block's rows as they are, and those from the reference (channel
#: -> `JointReference` field).
_ROW_CHANNELS = ("delta", "delta_dot", "tau", "delta_meas", "delta_dot_meas", "tau_applied")
_REFERENCE_CHANNELS = {
    "t": "t", "delta_d": "delta", "delta_d_dot": "delta_dot", "delta_d_ddot": "delta_ddot",
    "platform_pos_d": "p",
}  # fmt: skip

# --- building a scenario's parts -----------------------------------------------------------------


def build_uncertainty(scenario: Scenario) -> Uncertainty:
    """The plant's uncertainty from the ``[uncertainty]`` section.

    A robot of ``[robot]`` (not the paper's Delta) runs with none when the section is left at
    the paper's values (a scenario without ``[uncertainty]``).
    """
    from delta_arc.sim.scenario import UncertaintySettings

    robot = scenario.mechanism()
    if robot is not None and scenario.uncertainty == UncertaintySettings():
        return Uncertainty.none(robot.n_actuated)
    return scenario.uncertainty.build()


def build_trajectory(scenario: Scenario) -> Trajectory:
    """The desired path from the ``[trajectory]`` section.

    Raises:
        ConfigError: For a joint-space CSV whose width is not n + 1, or a closed-form path
            (helix, pick and place, fixed point) on a robot other than the Delta.
        UnreachablePath: For a task-space waypoint path the robot's IK cannot follow.
    """
    t = scenario.trajectory
    robot = scenario.mechanism()
    if t.kind == "waypoints":
        if t.space == "joint":
            return JointWaypoints.from_csv(t.file, scenario.n_actuated)
        waypoints = Waypoints.from_csv(t.file)
        return waypoints if robot is None else task_waypoints_in_joints(waypoints, robot)
    if robot is not None:
        raise ConfigError(
            "trajectory.kind", t.kind, '"waypoints" on this robot',
            "the closed-form paths use the Delta's inverse kinematics; give waypoints "
            '(trajectory.space = "task" or "joint")',
        )  # fmt: skip
    cls = TRAJECTORIES[t.kind]
    if t.kind == "helix":
        return cls(t.radius, t.omega, t.depth, t.descent)
    if t.kind == "pick_and_place":
        return cls(t.pick, t.place, t.lift, t.leg_time, t.dwell)
    return cls(t.point)


def build_nominal(scenario: Scenario, geometry: DeltaGeometry | None = None) -> NominalModel:
    """The controller's nominal model (payload = the nominal platform mass).

    ``"pinocchio"`` is Pinocchio on the scenario's robot (for the Delta: its true plant's
    distributed masses); the other names are the Delta's.

    Raises:
        ConfigError: For a Delta-only model on a robot of ``[robot]``.
    """
    name = scenario.controller.nominal_model
    robot = scenario.mechanism()
    if robot is not None:
        if name not in ("pinocchio", "pinocchio-lumped"):  # the default reads as "pinocchio"
            raise ConfigError("controller.nominal_model", name, '"pinocchio" on a robot of [robot]')
        return PinocchioNominal(robot)
    geometry = geometry or scenario.robot()
    mass = scenario.uncertainty.platform_mass
    if name == "lumped":
        return LumpedNominal(geometry, platform_mass=mass)
    variant = "distributed" if name == "pinocchio" else name.removeprefix("pinocchio-")
    return PinocchioNominal(variant, platform_mass=mass, geometry=geometry)


def build_controller(
    scenario: Scenario, model: NominalModel, uncertainty: Uncertainty | None = None
) -> Controller:
    """The controller ``controller.kind`` names, from its parameters in the scenario."""
    c = scenario.controller
    cls: Any = c.controller_class()
    context = BuildContext(
        model=model,
        uncertainty=(uncertainty or build_uncertainty(scenario)).nominal(),
        control_dt=scenario.run.control_dt,
    )
    controller = cls.from_parameters(c.parameters(), context)
    if not isinstance(controller, Controller):
        raise ConfigError("controller.kind", c.kind, "a class whose from_parameters builds it")
    return controller


def _mujoco_plant(variant: str):
    def build(scenario: Scenario, uncertainty: Uncertainty, geometry: DeltaGeometry) -> Plant:
        from delta_arc.dynamics.plants.mujoco import DeltaPlant, robot_plant

        robot = scenario.mechanism()
        plant: Any
        if robot is None:
            plant = DeltaPlant(variant, uncertainty=uncertainty, geometry=geometry)
        elif variant == "distributed":
            plant = robot_plant(robot, uncertainty)
        else:
            raise ConfigError("run.plant", scenario.run.plant, '"mujoco" on a robot of [robot]')
        plant.physics_dt = scenario.run.physics_dt
        return plant

    return build


def _ode_plant(scenario: Scenario, uncertainty: Uncertainty, geometry: DeltaGeometry) -> Plant:
    from delta_arc.dynamics.plants.ode import OdePlant

    if scenario.mechanism() is not None:
        raise ConfigError(
            "run.plant", "ode", '"mujoco" on a robot of [robot] (ode is the Delta\'s)'
        )
    run = scenario.run
    return OdePlant(
        uncertainty, geometry, rtol=run.ode_rtol, model=run.ode_model, period=run.control_dt
    )


#: ``run.plant`` -> how to build it: ``build(scenario, uncertainty, geometry) -> Plant``.
PLANTS: dict[str, Callable[[Scenario, Uncertainty, DeltaGeometry], Plant]] = {
    "mujoco": _mujoco_plant("distributed"),
    "mujoco-lumped": _mujoco_plant("lumped"),
    "ode": _ode_plant,
}


def build_plant(
    scenario: Scenario, uncertainty: Uncertainty, geometry: DeltaGeometry | None = None
) -> Plant:
    """The plant named by ``run.plant`` (`PLANTS`), its physics timestep set from the scenario."""
    return PLANTS[scenario.run.plant](scenario, uncertainty, geometry or scenario.robot())


# --- results -------------------------------------------------------------------------------------


@dataclass
class RunResult:
    """What a run produced.

    Attributes:
        log: The per-tick log at the stored rate (partial if the run stopped early; empty when
            the run was asked not to keep it).
        summary: Metrics and run parameters (see `summarize`).
        divergence: The divergence that stopped the run, if any.
        interrupted: Whether Ctrl-C (or a closed output pipe) stopped the run.
        closed_pipe: Whether a controller printing into a closed pipe stopped it (``| head``):
            kept like Ctrl-C keeps a run, so its log is written before the command says so.
    """

    log: RunLog
    summary: dict[str, Any]
    divergence: SimulationDiverged | None = None
    interrupted: bool = False
    closed_pipe: bool = False


class Sink(Protocol):
    """Where a run's blocks go as it runs (the streamed log, a recording, a live viewer).

    A sink's calls come one at a time and in order. In the compiled loop, a sink with a true
    ``thread_safe`` attribute takes each block on the loop's second thread as soon as the
    block's log is made, while the next block runs; the others take it on the loop's thread
    after the next block ran (`_Ahead`). The Python loop hands each block over as it ends.
    """

    def append(self, block: RunLog) -> None:
        """Takes a block of consecutive ticks (``block.size`` rows, at the stored rate)."""

    def close(self, summary: dict[str, Any]) -> None:
        """Called once at the end, also after a divergence or Ctrl-C."""


#: ``progress(phase, done, total)``: phase "compile" (0 of 1 before compiling, 1 of 1 after)
#: or "simulate" (ticks done of the total: 0 once everything is built and compiled, then after
#: each block).
Progress = Callable[[str, int, int], None]


@dataclass
class Metrics:
    """Tracking, adaptation and effort metrics, accumulated block by block (every tick).

    Args:
        settle_time: Errors "after 1 s" count ticks from this time on [s].
        dt: The control period [s] (for the torque integral).
    """

    settle_time: float = 1.0
    dt: float = math.nan
    _n: int = 0
    _late_n: int = 0
    _late_sq: float = 0.0
    _late_max: float = -math.inf
    _late_cart: float = -math.inf
    _max_r: float = -math.inf
    _final_r: float = math.nan
    _rho_max: float = -math.inf
    _t_rho_max: float = math.nan
    _final_rho: float = math.nan
    _tau_max: float = -math.inf
    _tau_sq: float = 0.0
    _closure: float = -math.inf
    _any_rho: bool = field(default=False)

    def update(self, log: RunLog) -> None:
        """Adds a block (a `RunLog` of consecutive ticks)."""
        n = log.size
        if not n:
            return
        t = log["t"]
        r = np.abs(log.r)
        first = int(np.searchsorted(t, self.settle_time - 1e-12))  # ticks are in time order
        if first < n:
            late = r[first:]
            cart = np.linalg.norm(
                log["platform_pos"][first:] - log["platform_pos_d"][first:], axis=1
            )
            self._late_n += late.size
            self._late_sq += float(np.sum(late**2))
            self._late_max = max(self._late_max, float(np.max(late)))
            self._late_cart = max(self._late_cart, float(np.max(cart)))
        self._max_r = max(self._max_r, float(np.max(r)))
        self._final_r = float(np.max(r[-1]))
        rho = log["rho_hat"]
        finite = np.isfinite(rho)
        if finite.any():
            k = int(np.argmax(np.where(finite, rho, -np.inf)))
            if not self._any_rho or rho[k] > self._rho_max:
                self._rho_max, self._t_rho_max = float(rho[k]), float(t[k])
            self._any_rho = True
        self._final_rho = float(rho[-1])
        tau = log["tau"]
        self._tau_max = max(self._tau_max, float(np.max(np.abs(tau))))
        self._tau_sq += float(np.sum(tau**2))
        self._closure = max(self._closure, float(np.max(log["loop_closure_error"])))
        self._n += n

    def result(self) -> dict[str, Any]:
        """The metrics (nan where a metric has no samples)."""

        def val(x: float) -> float:
            return x if self._n and math.isfinite(x) else math.nan

        late = self._late_n > 0
        return {
            "rms_joint_error_rad_after_1s": math.sqrt(self._late_sq / self._late_n)
            if late
            else math.nan,
            "max_joint_error_rad_after_1s": self._late_max if late else math.nan,
            "max_cartesian_error_m_after_1s": self._late_cart if late else math.nan,
            "max_joint_error_rad": val(self._max_r),
            "final_joint_error_rad": self._final_r if self._n else math.nan,
            "max_rho_hat": self._rho_max if self._any_rho else math.nan,
            "t_max_rho_hat_s": self._t_rho_max if self._any_rho else math.nan,
            "final_rho_hat": self._final_rho if self._n else math.nan,
            "max_abs_torque_nm": val(self._tau_max),
            "torque_l2_integral": self._tau_sq * self.dt if self._n else math.nan,
            "max_loop_closure_error_m": val(self._closure),
        }


def summarize(log: RunLog, settle_time: float = 1.0) -> dict[str, Any]:
    """Tracking, adaptation and effort metrics of a whole log (errors after ``settle_time``).

    Returns:
        A dict of floats (nan where a metric has no samples).
    """
    t = log["t"]
    dt = float(log.meta.get("control_dt_s", t[1] - t[0] if len(t) > 1 else math.nan))
    metrics = Metrics(settle_time, dt)
    metrics.update(log)
    return metrics.result()


#: The documented keys of a run's summary.json (more may be present).
SUMMARY_KEYS = (
    "robot",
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


#: The parts of a run's ``summary["timing"]`` the runner measures, besides ``setup_s`` and
#: ``compile_s`` (before the clock) and ``close_s`` (the sinks' close, after it): their sum is
#: ``wall_time_s`` up to the progress display's share.
TIMING_PARTS = ("reference_s", "stages_s", "block_s", "metrics_s", "log_s", "sinks_s")


class _Ahead:
    """A second thread's work while a block runs: the next block's reference, the last one's log.

    The compiled block releases the GIL (`compiled_loop.block_runner`). Meanwhile, on a second
    core, a worker thread samples the next block's reference (a trajectory's `reference`,
    whatever Python computes it) and turns the last block's rows into its log block (the kept
    log's rows, the running metrics), then hands it to the sinks that are ``thread_safe`` (the
    streamed log, the recording). The engine writes the blocks into two row buffers in turn
    (`_Engine.rows`), so the block running never writes the rows being read. The other sinks
    (a live viewer, a user's) take a block on the loop's own thread, after the next block ran.
    A sink's calls come one at a time and in order either way. ``timing`` counts what the loop
    still waits for: ``reference_s`` for the reference; ``log_s``, ``metrics_s`` and
    ``sinks_s`` for the log block, split at the worker's clock readings.

    The results are the same either way: a trajectory is a function of the times it is given,
    and each log block is made from its own rows, in order. The Python loop holds the GIL, so
    there everything runs in turn, as before. The worker is a daemon: a trajectory that never
    returns cannot keep the process from exiting on Ctrl-C.
    """

    def __init__(self, run: Any, threaded: bool, emit: Callable[..., Any]) -> None:
        self.run, self.emit = run, emit
        self.worker = _Worker() if threaded else None
        self.beside: list[Sink] = []  # the thread-safe sinks, fed on the worker
        self.after: list[Sink] = []  # the others, fed on the loop's thread
        for sink in run.sinks:
            beside = threaded and getattr(sink, "thread_safe", False)
            (self.beside if beside else self.after).append(sink)
        self.sample: _Task | None = None  # the next block's reference, being sampled
        self.handed: _Task | None = None  # the last block's log block, being made
        self.pending: tuple | None = None  # the last block's rows, to hand to the worker
        self.done = 0  # the ticks whose log block every sink has had (and the progress shown)

    def _sample(self, k0: int, n: int) -> JointReference:
        run = self.run
        return run.trajectory.reference((k0 + np.arange(n)) * run.dt, run.kinematics)

    def _make(self, rows: np.ndarray, k0: int, ref: JointReference) -> tuple:
        """The block's log block (`_Run._emit`), given to the thread-safe sinks; its phases."""
        start = _time.perf_counter()
        stored, done, (made, measured) = self.emit(rows, k0, ref)
        logged = _time.perf_counter()
        if stored.size:
            for sink in self.beside:
                sink.append(stored)
        phases = (
            ("log_s", start, made), ("metrics_s", made, measured), ("log_s", measured, logged),
            ("sinks_s", logged, _time.perf_counter()),
        )  # fmt: skip
        return stored, done, phases

    def reference(self, k0: int, n: int) -> JointReference:
        """Block ``k0``'s reference (n ticks; the blocks in order)."""
        start = _time.perf_counter()
        task, self.sample = self.sample, None
        ref = task.result() if task is not None else self._sample(k0, n)
        self.run.timing["reference_s"] += _time.perf_counter() - start
        return ref

    def hand_off(self, k1: int) -> None:
        """Before the block ending at tick ``k1``: hands over the next sample and the last log."""
        if self.worker is None:
            return
        if self.pending is not None:
            self.handed, self.pending = self.worker.submit(self._make, *self.pending), None
        ticks = self.run.ticks
        if k1 < ticks:
            self.sample = self.worker.submit(self._sample, k1, min(BLOCK_TICKS, ticks - k1))

    def took(self, rows: np.ndarray, k0: int, ref: JointReference) -> None:
        """A block ran into ``rows``: its log block now, or the last one's while the next runs."""
        self.collect()
        self.pending = (rows, k0, ref)
        if self.worker is None:
            self.flush()

    def collect(self) -> None:
        """Waits for the log block the worker is making; hands it to the other sinks."""
        task, self.handed = self.handed, None
        if task is not None:
            self._deliver(task.result)

    def flush(self) -> None:
        """Every block's log block made and given to the sinks (`done` counts them)."""
        self.collect()
        if self.pending is not None:
            block, self.pending = self.pending, None
            self._deliver(functools.partial(self._make, *block))

    def _deliver(self, log_block: Callable[[], tuple]) -> None:
        """Waits for ``log_block()`` (the worker's, or made now), timed, then the other sinks."""
        start = _time.perf_counter()
        stored, done, phases = log_block()
        _split_wait(self.run.timing, start, _time.perf_counter(), phases)
        self._to_sinks(stored, done)

    def _to_sinks(self, stored: RunLog, done: int) -> None:
        """The other sinks take the block; the progress display is told the ticks done."""
        run = self.run
        if stored.size and self.after:
            start = _time.perf_counter()
            for sink in self.after:
                sink.append(stored)
            run.timing["sinks_s"] += _time.perf_counter() - start
        advanced, self.done = done > self.done, done
        if run.progress is not None and advanced:
            run.progress("simulate", done, run.ticks)

    def close(self) -> None:
        """Stops the worker once it is done (a run that stopped early drops its last sample).

        A log block still being made (Ctrl-C landed while the loop waited for it) is finished
        and kept, as are its rows in the kept log; only the other sinks miss it.
        """
        if self.worker is None:
            return
        task, self.handed = self.handed, None
        self.worker.close()  # before another run may use the same trajectory
        if task is not None and task.error is None:
            self.done = task.value[1]


def _split_wait(timing: dict, start: float, end: float, phases: tuple) -> None:
    """Adds the loop's wait ``start .. end`` for a log block to the parts of its ``phases``.

    ``phases``: ``(part, from, to)`` clock readings of the work; a wait outside them (the
    worker picking the task up) counts as ``log_s``.
    """
    outside = end - start
    for part, lo, hi in phases:
        share = max(0.0, min(end, hi) - max(start, lo))
        timing[part] += share
        outside -= share
    timing["log_s"] += max(0.0, outside)


class _Worker:
    """A daemon thread running the tasks handed to it, in order."""

    def __init__(self) -> None:
        import queue
        import threading

        self.queue: Any = queue.SimpleQueue()
        self.thread = threading.Thread(target=self._loop, name="delta-arc-ahead", daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        while (task := self.queue.get()) is not None:
            task.run()

    def submit(self, fn: Callable[..., Any], *args: Any) -> _Task:
        task = _Task(fn, args)
        self.queue.put(task)
        return task

    def close(self) -> None:
        """Waits for the tasks handed to it, then stops."""
        self.queue.put(None)
        self.thread.join()


class _Task:
    """``fn(*args)`` run by a `_Worker`; `result` waits for it (and raises what it raised)."""

    def __init__(self, fn: Callable[..., Any], args: tuple) -> None:
        import threading

        self.fn, self.args = fn, args
        self.value: Any = None
        self.error: BaseException | None = None
        self.finished = threading.Event()

    def run(self) -> None:
        try:
            self.value = self.fn(*self.args)
        except BaseException as exc:  # handed to the loop, which raises it at that block
            self.error = exc
        finally:
            self.finished.set()

    def result(self) -> Any:
        self.finished.wait()
        if self.error is not None:
            raise self.error
        return self.value


class _Divergence(Exception):
    def __init__(self, time: float, reason: str) -> None:
        self.time, self.reason = time, reason


# --- the run -------------------------------------------------------------------------------------


def run(
    scenario: Scenario,
    *,
    controller: Controller | None = None,
    trajectory: Trajectory | None = None,
    sinks: Sequence[Sink] = (),
    progress: Progress | None = None,
    record_qpos: bool = True,
    keep_log: bool = True,
    keep_rows: int | None = None,
    plant: Plant | None = None,
) -> RunResult:
    """Simulates a scenario, optionally with the user's own controller, trajectory or plant.

    Args:
        scenario: What to run (plant, rates, uncertainty, initial state; and the controller
            and trajectory unless given here).
        controller: A controller object to use instead of the scenario's ``[controller]``; its
            own nominal model (``controller.model``) is the one evaluated each tick.
        trajectory: A trajectory to use instead of the scenario's ``[trajectory]``.
        sinks: Objects taking the log block by block as the run goes (see `Sink`).
        progress: Called with the run's phase and progress (see `Progress`).
        record_qpos: Log the MuJoCo qpos every stored tick (needed for 3-D views and video).
        keep_log: Keep the whole log in memory for `RunResult.log` (``False`` for long runs
            that stream to sinks: memory then stays flat in the duration).
        keep_rows: Keep at most this many rows in `RunResult.log`: every k-th stored row, k
            the smallest whole number that fits (``log.meta["kept_every"]``); the sinks still
            get every stored row. None keeps them all.
        plant: A plant object (a `delta_arc.Plant`) to drive instead of the one ``run.plant``
            names; the run resets it first.

    Returns:
        The result; never raises for a divergence or Ctrl-C (see `RunResult`).

    Raises:
        ConfigError: For a control rate that is not a whole number of physics steps, or a
            component the requested loop cannot run.
        UnreachablePath: If the desired path leaves the workspace (checked before running).
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        every = kept_every(scenario, keep_rows)
        one = _Run(scenario, controller, trajectory, sinks, progress, record_qpos, plant)
        return one.go(keep_log, every)


def kept_every(scenario: Scenario, keep_rows: int | None) -> int:
    """Stored rows per row kept in memory, for at most ``keep_rows`` kept rows (None: 1).

    Raises:
        ConfigError: For a ``keep_rows`` that is not a whole number >= 1.
    """
    if keep_rows is None:
        return 1
    if isinstance(keep_rows, bool) or not isinstance(keep_rows, int) or keep_rows < 1:
        raise ConfigError("keep_rows", keep_rows, "a whole number of rows >= 1, or None")
    return max(1, -(-scenario.run.logged_rows() // keep_rows))


class _Run:
    """One run: the components, the clock, the blocks."""

    def __init__(
        self, scenario: Scenario, controller: Controller | None, trajectory: Trajectory | None,
        sinks: Sequence[Sink], progress: Progress | None, record_qpos: bool,
        plant: Plant | None = None,
    ) -> None:  # fmt: skip
        if not isinstance(scenario, Scenario):
            raise ConfigError("scenario", scenario, "a Scenario (delta_arc.load_scenario(...))")
        if controller is not None and not isinstance(controller, Controller):
            raise ConfigError("controller", controller, "a delta_arc.Controller")
        if trajectory is not None and not isinstance(trajectory, Trajectory):
            raise ConfigError("trajectory", trajectory, "a delta_arc.Trajectory")
        if plant is not None and not isinstance(plant, Plant):
            raise ConfigError("plant", plant, "a delta_arc.Plant")
        self.created = _time.perf_counter()  # the setup's time starts here
        self.scenario, self.sinks, self.progress = scenario, list(sinks), progress
        self.record_qpos = record_qpos
        rs = self.rs = scenario.run
        self.geometry = scenario.robot()
        self.robot = scenario.mechanism()  # None: the Delta of [geometry]
        #: What the trajectory maps through: the Delta's closed forms or the robot's numerics.
        self.kinematics: Any = self.geometry if self.robot is None else self.robot
        self.dt = rs.control_dt
        self.ticks = int(math.floor(rs.duration / self.dt + 1e-9))
        self.log_every = rs.log_every()
        self.trajectory = trajectory or build_trajectory(scenario)
        self.uncertainty = build_uncertainty(scenario)
        if controller is None:
            model = build_nominal(scenario, self.geometry)
            try:
                controller = build_controller(scenario, model)
            except DeltaArcError:
                raise
            except Exception as exc:  # the user's __init__: one line, not "a bug"
                what = f"{type(exc).__name__}: {exc}".splitlines()[0]
                raise ConfigError(
                    "controller.kind", scenario.controller.kind, "a controller that can be created",
                    f"its __init__ raised {what}",
                ) from None  # fmt: skip
        self.controller = controller
        self.model = controller.model
        #: The child compiling the model's kernel on a first run (`start_model_compile`).
        self.beside = start_model_compile(controller, rs.loop)
        try:
            self._assemble(scenario, plant, record_qpos)
        except BaseException:
            if self.beside is not None:
                from delta_arc._jit import wait_elsewhere

                wait_elsewhere(self.beside, stop=True)
            raise

    def _assemble(self, scenario: Scenario, plant: Plant | None, record_qpos: bool) -> None:
        """The rest of the set-up, once the controller and its model are known."""
        rs, controller = self.rs, self.controller
        self._precheck_path()
        if self.robot is None and self.model is not None and self.model.geometry != self.geometry:
            raise ConfigError(
                "controller.model",
                type(self.model).__name__,
                "a nominal model of the scenario's robot",
                f"it describes {self.model.geometry}, the plant {self.geometry}",
            )
        self.plant: Plant = plant or build_plant(scenario, self.uncertainty, self.geometry)
        self.n = self.plant.n_actuated
        self._check_sizes()
        self.substeps = self.plant.steps_per_period(self.dt)
        self.nq = self.plant.nq
        self.signals = tuple(controller.signals)
        self.layout = cl.row_layout(self.n, len(self.signals))
        filled = {*_ROW_CHANNELS, *self.signals, *plants.log_layout(self.n), *_REFERENCE_CHANNELS}
        if record_qpos:
            filled.add("qpos")
        #: The channels `_block_log` leaves nan.
        self._unfilled = tuple(
            c for c in channel_shapes(self.nq, self.n, self.signals) if c not in filled
        )
        self.limits = plants.limits_array(rs.max_joint_speed, rs.max_loop_closure_error)
        self.sensing = Sensing(scenario.sensing, self.dt, rs.seed, self.n)
        self.actuation = Actuation(scenario.actuation, self.dt, rs.seed, self.n)
        self.limit = self.actuation.limit
        self.loop = resolve_loop(rs.loop, self.plant, controller)
        gamma = controller.info.get("gamma", getattr(controller, "gamma", math.nan))
        info = self.plant.info
        check_controller_info(controller)
        self.meta = {
            "scenario": scenario.to_dict(),
            "controller": controller.name,
            "controller_class": f"{type(controller).__module__}.{type(controller).__qualname__}",
            "nominal_model": self.model.name if self.model is not None else None,
            "plant": rs.plant,
            "robot": self.robot_name,
            "variant": info.get("variant"),
            "model_path": info.get("model_path"),
            **controller.info,
            "gamma": gamma,
            "n_actuated": self.n,
            "signals": list(self.signals),
            "control_rate_hz": rs.control_rate_hz,
            "control_dt_s": self.dt,
            "physics_dt_s": self.plant.physics_dt,
            "n_substeps": self.substeps,
            "log_rate_hz": rs.control_rate_hz / self.log_every,
            "loop": self.loop,
        }

    @property
    def robot_name(self) -> str:
        """The robot's name for the summary (``"delta"``, or the MJCF's model name)."""
        return "delta" if self.robot is None else str(self.robot.name)

    def _check_sizes(self) -> None:
        """Refuses a controller, model or initial state built for another number of joints."""
        n = self.n
        initial = self.scenario.initial.delta
        if initial and len(initial) != n:
            raise ConfigError(
                "initial.delta", list(initial), f"{n} numbers, one per actuated joint"
            )
        if self.model is not None and model_size(self.model) != n:
            raise ConfigError(
                "controller.model", type(self.model).__name__,
                f"a nominal model of {n} actuated joints (the plant's)",
                f"it describes {model_size(self.model)}",
            )  # fmt: skip
        wanted = getattr(self.controller, "n_actuated", None)
        if wanted is not None and wanted != n:
            raise ConfigError(
                "controller", self.controller.name, f"a controller of {n} actuated joints",
                f"it was built for {wanted}",
            )  # fmt: skip

    def _precheck_path(self) -> None:
        """Samples the whole path coarsely before running: refuse it early if it leaves."""
        n = min(self.ticks, 20001)
        t = np.linspace(0.0, (self.ticks - 1) * self.dt, n) if self.ticks else np.zeros(0)
        if n:
            self.trajectory.reference(t, self.kinematics)

    # --- the clock ------------------------------------------------------------------------------

    def go(self, keep_log: bool, keep_every: int = 1) -> RunResult:
        scenario, controller, plant = self.scenario, self.controller, self.plant
        controller.reset()
        self.sensing.reset()
        self.actuation.reset()
        initial = scenario.initial  # empty: the keyframe (the Delta's home angles), at rest
        q0 = np.array(initial.delta) if initial.delta else self._home()
        plant.reset(q=q0, q_dot=np.array(initial.delta_dot) if initial.delta_dot else None)
        engine = _CompiledEngine(self) if self.loop == "compiled" else _PythonEngine(self)
        clock = _time.perf_counter
        timing = self.timing = {"setup_s": clock() - self.created, "compile_s": 0.0}
        timing.update(dict.fromkeys(TIMING_PARTS, 0.0))
        start = clock()
        engine.prepare(self.progress)  # compiled (or loaded from cache) before the clock starts
        timing["compile_s"] = clock() - start
        if self.progress is not None:  # set up: the clock starts (a live viewer starts playing)
            self.progress("simulate", 0, self.ticks)
        metrics = Metrics(1.0, self.dt)
        stride = self.log_every * keep_every  # ticks per kept row
        kept = (
            LogBuffer(-(-self.ticks // stride), self.nq, self.meta, self.n, self.signals)
            if keep_log
            else None
        )
        divergence: SimulationDiverged | None = None
        interrupted = closed_pipe = False
        emit = functools.partial(self._emit, metrics, kept, keep_every)
        ahead = _Ahead(self, engine.releases_gil, emit)
        start = clock()  # the simulate phase: everything per block, the sinks included
        try:
            for k0 in range(0, self.ticks, BLOCK_TICKS):
                n = min(BLOCK_TICKS, self.ticks - k0)
                ref = ahead.reference(k0, n)
                t1 = clock()
                noise = (self.sensing.draw(n), self.actuation.draw(n))
                ahead.hand_off(k0 + n)
                t2 = clock()
                timing["stages_s"] += t2 - t1
                try:
                    engine.block(k0, ref, *noise)
                except (_Divergence, KeyboardInterrupt, BrokenPipeError):
                    timing["block_s"] += clock() - t2
                    ahead.took(engine.rows[: engine.rows_written], k0, ref)
                    ahead.flush()
                    raise
                timing["block_s"] += clock() - t2
                ahead.took(engine.rows[: engine.rows_written], k0, ref)
            ahead.flush()
            t0 = clock()
            engine.final_check(self.ticks)
            timing["block_s"] += clock() - t0
        except _Divergence as exc:
            divergence = SimulationDiverged(exc.time, exc.reason)
        except KeyboardInterrupt:
            interrupted = True
        except BrokenPipeError:  # a controller printing into a closed pipe: kept as on Ctrl-C
            interrupted = closed_pipe = True
        finally:
            ahead.close()
        done = ahead.done
        wall = clock() - start
        engine.finish()
        final_time = done * self.dt if divergence is None else divergence.time
        summary = {
            "scenario": scenario.name,
            "robot": self.robot_name,
            "controller": controller.name,
            "plant": self.rs.plant,
            "nominal_model": self.meta["nominal_model"],
            "gamma": self.meta["gamma"],
            "control_rate_hz": self.rs.control_rate_hz,
            "physics_dt_s": self.meta["physics_dt_s"],
            "loop": self.loop,
            "final_time_s": final_time,
            **metrics.result(),
            "wall_time_s": wall,
            "realtime_factor": final_time / wall if wall > 0 else math.nan,
            "timing": timing,
            "diverged": divergence is not None,
            "diverged_at_s": divergence.time if divergence else None,
            "divergence_reason": divergence.reason if divergence else None,
            "interrupted": interrupted,
            "mujoco_warnings": plant.warnings(),
            "provenance": _provenance(scenario),
        }
        start = clock()
        for sink in self.sinks:  # every sink closes, whatever another one does
            try:
                sink.close(summary)
            except DeltaArcError as exc:
                summary.setdefault("output_errors", []).append(str(exc))
        timing["close_s"] = clock() - start  # after the log's copy of the summary was packed
        log = kept.log() if kept is not None else self._allocate(0)
        if kept is not None and keep_every > 1:
            log.meta["kept_every"] = keep_every
        log.meta["summary"] = summary
        return RunResult(log, summary, divergence, interrupted, closed_pipe)

    def _emit(
        self, metrics: Metrics, kept: LogBuffer | None, keep_every: int, rows: np.ndarray, k0: int,
        ref: JointReference,
    ) -> tuple[RunLog, int, tuple[float, float]]:  # fmt: skip
        """A block's rows as its log block: the metrics, the kept log (`_Ahead`'s work).

        ``kept`` (None: keep nothing) gets every ``keep_every``-th stored row.

        Returns:
            The block at the stored rate (for the sinks), the ticks done after it, and the clock
            when its log was made and when its metrics were.
        """
        n = len(rows)
        # Every row kept (the default): the block is written straight into the kept log's rows.
        in_place = kept is not None and self.log_every == 1 and keep_every == 1
        into = kept.next_rows(n) if kept is not None and in_place and n else None
        block = self._block_log(rows, ref, n, into)
        made = _time.perf_counter()
        metrics.update(block)
        measured = _time.perf_counter()
        stored = block.every(self.log_every, offset=(-k0) % self.log_every)
        if kept is not None and stored.size:
            if in_place:
                kept.commit(n)
            else:
                every = self.log_every * keep_every
                kept.append(stored if keep_every == 1 else block.every(every, (-k0) % every))
        return stored, k0 + n, (made, measured)

    def _home(self) -> np.ndarray:
        """The start without ``[initial]``: the robot's keyframe (the Delta's home angles)."""
        if self.robot is None:
            from delta_arc.robot.geometry import HOME_DELTA

            return np.full(3, HOME_DELTA)
        return np.array(self.robot.home)

    def _allocate(self, capacity: int) -> RunLog:
        return RunLog.allocate(capacity, self.nq, self.meta, self.n, self.signals)

    def _block_log(
        self, rows: np.ndarray, ref: JointReference, n: int, into: RunLog | None = None
    ) -> RunLog:
        """The block's rows as a log: the channels out of the row layout, then the reference.

        ``into``: an empty log of n rows to fill (`LogBuffer.next_rows`) instead of a new one.
        """
        if into is None:
            log = self._allocate(n)
        else:
            log = into
            for name in self._unfilled:  # nan, as in a new log
                log.arrays[name][:] = np.nan
        a = log.arrays
        lay = self.layout
        for name in _ROW_CHANNELS:
            lo, hi = lay[name]
            a[name][:] = rows[:, lo:hi]
        lo = lay["signals"][0]
        for k, name in enumerate(self.signals):
            a[name][:] = rows[:, lo + k]
        plant_lo = lay["plant"][0]
        for name, (lo, hi) in plants.log_layout(self.n).items():
            a[name][:] = (
                rows[:, plant_lo + lo] if hi == lo + 1 else rows[:, plant_lo + lo : plant_lo + hi]
            )
        if self.record_qpos:
            a["qpos"][:] = rows[:, lay["qpos"][0] :]
        for name, source in _REFERENCE_CHANNELS.items():
            a[name][:] = getattr(ref, source)[:n]
        log.size = n
        return log


# --- choosing the loop ---------------------------------------------------------------------------


def start_model_compile(controller: Controller, requested_loop: str) -> Any:
    """On a first run, the child process compiling the nominal model's kernel, started now.

    Started as soon as the model exists, the child compiles the costliest kernel on another core
    while this process sets up the rest (compiling the path's check and the plant's kernels on
    a first run) and then the block's other kernels (`_CompiledEngine.prepare`).

    Returns:
        The child, or None where it cannot help: a Python loop asked for, no model or no
        compiled form, a kernel of the model on disk already (any version: a stale one falls
        back to the start at the block's compile), or `delta_arc._jit.compile_elsewhere`
        declining.
    """
    if requested_loop == "python" or controller.model is None:
        return None
    try:
        if controller.compiled() is None:
            return None
        form = controller.model.compiled()
    except DeltaArcError:
        return None  # said at the loop's choice
    if form is None or form.terms is cl.zero_terms:
        return None
    from delta_arc._jit import compile_elsewhere, has_disk_cache

    if has_disk_cache(form.terms):
        return None
    return compile_elsewhere(form.terms, cl.terms_types(form.fparams, form.iparams))


def resolve_loop(requested: str, plant: Plant, controller: Controller) -> str:
    """The loop a run uses: ``"compiled"`` or ``"python"``.

    Raises:
        ConfigError: For ``"compiled"`` where it does not apply (says why).
    """
    why_not = compiled_unsupported(plant, controller)
    if requested == "auto":
        return "python" if why_not else "compiled"
    if requested == "compiled" and why_not:
        raise ConfigError("run.loop", requested, "'auto' or 'python' for this run", why_not)
    return requested


def compiled_unsupported(plant: Plant, controller: Controller) -> str | None:
    """Why the compiled loop cannot run these components, or ``None`` if it can."""
    if plant.compiled() is None:
        return f"the {type(plant).__name__} plant has no compiled form"
    try:
        form = controller.compiled()
    except ConfigError as exc:
        return f"controller {controller.name!r}: {exc}"
    if form is None:
        return f"controller {controller.name!r} has no compiled form (a Python controller)"
    if controller.model is not None:
        try:
            model_form = controller.model.compiled()
        except ModelError as exc:
            return f"the nominal model's compiled form cannot take this model: {exc}"
        if model_form is None:
            return f"the nominal model {controller.model.name!r} has no compiled form"
    return None


# --- the two engines -----------------------------------------------------------------------------


class _Engine(ABC):
    """Runs blocks of ticks into ``rows`` (the `compiled_loop.row_layout` of the run).

    ``rows`` is the last block's buffer: the compiled engine writes two in turn (`_Ahead`).
    """

    #: Whether `block` releases the GIL while it runs (other threads run meanwhile).
    releases_gil = False

    def __init__(self, run: _Run) -> None:
        self.r = run
        width = cl.row_width(run.n, len(run.signals), run.nq)
        self.rows = np.full((BLOCK_TICKS, width), np.nan)
        self.rows_written = 0

    @abstractmethod
    def prepare(self, progress: Progress | None) -> None:
        """Compiles or warms up what the loop calls, before the clock starts."""

    @abstractmethod
    def block(
        self, k0: int, ref: JointReference, sense_noise: np.ndarray, torque_noise: np.ndarray
    ) -> None:
        """Runs ticks k0 .. k0 + len(ref.t) - 1; raises `_Divergence` (rows kept).

        ``sense_noise`` and ``torque_noise`` are the stages' (ticks, n) draws for the block.
        """

    def final_check(self, ticks: int) -> None:
        """Checks the state the last period left."""
        if ticks:
            self._check(ticks * self.r.dt)

    def _check(self, t: float) -> None:
        r = self.r
        code, value = r.plant.check_divergence(r.limits)
        if code:
            raise _Divergence(t, plants.divergence_reason(code, value, r.limits))

    def finish(self) -> None:  # noqa: B027  (only the compiled loop has objects to sync)
        """Syncs the Python objects after the run."""


#: The run's own metadata keys, which a controller's ``info`` may not set (``gamma`` it may:
#: the run records the controller's gain from it).
RUN_META_KEYS = (
    "scenario", "controller", "controller_class", "nominal_model", "plant", "variant",
    "model_path", "robot", "n_actuated", "signals", "control_rate_hz", "control_dt_s",
    "physics_dt_s", "n_substeps", "log_rate_hz", "loop", "summary", "stream", "kept_every",
)  # fmt: skip


def check_controller_info(controller: Controller) -> None:
    """Refuses a controller ``info`` that would overwrite the run's own metadata.

    Raises:
        ConfigError: Naming the keys (``render`` and ``view`` trust ``variant`` and
            ``model_path``).
    """
    info = controller.info
    if not isinstance(info, dict) or not all(isinstance(k, str) for k in info):
        raise ConfigError(f"controller {controller.name!r} info", info, "a dict with str keys")
    clash = sorted(set(info) & set(RUN_META_KEYS))
    if clash:
        raise ConfigError(
            f"controller {controller.name!r} info",
            clash,
            "keys other than the run's own metadata",
            f"rename them (the run writes {', '.join(clash)} itself)",
        )


def controller_failure(name: str, exc: BaseException) -> str:
    """The divergence reason of a controller whose code raised (or called ``sys.exit``)."""
    if isinstance(exc, SystemExit):
        return f"controller {name!r} called sys.exit({exc.code!r}); the run stopped there"
    what = f"{type(exc).__name__}: {exc}".splitlines()[0]
    if isinstance(exc, ValueError) and "read-only" in str(exc):
        what += "; the observation's arrays are read-only: copy one (np.array(...)) to change it"
    return f"controller {name!r} failed ({what})"


class _PythonEngine(_Engine):
    """The runner's own loop over the Python objects."""

    def prepare(self, progress: Progress | None) -> None:
        r = self.r
        if not r.ticks:
            return
        ref = r.trajectory.reference(np.zeros(1), r.kinematics)
        obs = self._observe(ref, 0, r.plant.q, r.plant.q_dot)
        # Warms up the kernels the objects call. A failure (sys.exit and a closed pipe too)
        # comes again at the first tick, where the run logs it; Ctrl-C goes through.
        with contextlib.suppress(Exception, SystemExit):
            r.controller.step(obs, r.dt)
        r.controller.reset()
        noise = np.zeros(r.n)
        r.sensing.measure(obs.delta, obs.delta_dot, noise)
        r.actuation.apply(noise, noise)
        r.sensing.reset()
        r.actuation.reset()
        r.plant.record(0.0, np.empty(plants.log_width(r.n)))
        r.plant.check_divergence(r.limits)

    def _observe(
        self, ref: JointReference, i: int, delta: np.ndarray, delta_dot: np.ndarray
    ) -> Observation:
        # Read-only views: a controller writing into one is refused (numpy raises), so what it
        # writes cannot change the log, the metrics, the sensing stage or the plant.
        arrays = (delta, delta_dot, ref.delta[i], ref.delta_dot[i], ref.delta_ddot[i])
        return Observation(float(ref.t[i]), *(v.read_only(a.view()) for a in arrays))

    def block(
        self, k0: int, ref: JointReference, sense_noise: np.ndarray, torque_noise: np.ndarray
    ) -> None:
        r, plant, controller = self.r, self.r.plant, self.r.controller
        rows, lay, n_signals = self.rows, r.layout, len(r.signals)
        plant_lo, plant_hi = lay["plant"]
        signals_lo = lay["signals"][0]
        qpos_lo = lay["qpos"][0]
        self.rows_written = 0
        for i in range(len(ref.t)):
            k = k0 + i
            if k > 0:
                self._check(k * r.dt)
            delta, delta_dot = plant.q, plant.q_dot
            measured = r.sensing.measure(delta, delta_dot, sense_noise[i])
            obs = self._observe(ref, i, *measured)
            try:
                tau = controller.step(obs, r.dt)
            except ConfigurationOutsideWorkspace as exc:
                raise _Divergence(obs.t, f"left the workspace: {exc.reason}") from None
            except (KeyboardInterrupt, BrokenPipeError):  # Ctrl-C; a closed pipe it printed to
                raise
            except BaseException as exc:  # the user's code (sys.exit too): stops as a divergence
                raise _Divergence(obs.t, controller_failure(controller.name, exc)) from None
            tau = np.clip(tau, -r.limit, r.limit)
            row = rows[i]
            for name, value in (("delta", delta), ("delta_dot", delta_dot), ("tau", tau)):
                lo, hi = lay[name]
                row[lo:hi] = value
            row[signals_lo : signals_lo + n_signals] = controller.signal_values
            plant.record(obs.t, row[plant_lo:plant_hi])
            for name, value in zip(("delta_meas", "delta_dot_meas"), measured, strict=True):
                lo, hi = lay[name]
                row[lo:hi] = value
            applied = r.actuation.apply(tau, torque_noise[i])
            lo, hi = lay["tau_applied"]
            row[lo:hi] = applied
            if r.record_qpos:
                row[qpos_lo:] = plant.qpos()
            self.rows_written = i + 1
            peak = float(np.max(np.abs(tau)))  # nan if any is nan
            if not peak <= r.rs.max_torque:
                raise _Divergence(obs.t, _torque_reason(peak, r.rs))
            plant.set_control(applied)
            try:
                plant.step(r.substeps)
            except ConfigurationOutsideWorkspace as exc:  # a reduced model left its domain
                raise _Divergence((k + 1) * r.dt, f"left the workspace: {exc.reason}") from None


class _CompiledEngine(_Engine):
    """Blocks of ticks in one compiled call each (`compiled_loop.block_runner`)."""

    releases_gil = True  # the block is composed with nogil

    def __init__(self, run: _Run) -> None:
        super().__init__(run)
        controller = run.controller
        form = controller.compiled()
        if form is None:  # resolve_loop picks this engine only for a compiled controller
            raise ConfigError("run.loop", "compiled", "a controller with a compiled form")
        self.form = form
        model_form = controller.model.compiled() if controller.model is not None else None
        if model_form is None:
            from delta_arc.dynamics.nominal import CompiledNominal

            model_form = CompiledNominal(cl.zero_terms, np.zeros(1), np.zeros(1, np.int64))
        self.model_form = model_form
        plant_form = run.plant.compiled()
        if plant_form is None:  # likewise, only for a plant with a compiled form
            raise ConfigError("run.loop", "compiled", "a plant with a compiled form")
        self.state = self.form.state.copy()
        self.signals = np.full(max(1, len(run.signals)), math.nan)
        self.ref = np.zeros((BLOCK_TICKS, cl.ref_width(run.n)))
        self.out = np.zeros(2)
        self.loop_params = np.array([run.limit, run.rs.max_torque])
        self.zero_noise = np.zeros((BLOCK_TICKS, run.n))
        #: Two row buffers, written in turn: `_Ahead` reads one block's while the next runs.
        self.buffers = (self.rows, np.full_like(self.rows, np.nan))
        self.fn = cl.block_runner(plant_form.kernels)
        self.step: Any = None  # the controller's and the model's NativeKernel, from `prepare`
        self.terms: Any = None

    def _args(
        self, k0: int, n: int, sense_noise: np.ndarray | None = None,
        torque_noise: np.ndarray | None = None,
    ) -> tuple:  # fmt: skip
        r = self.r
        p = r.plant.compiled()  # MuJoCo may have moved its constraint arrays
        assert p is not None  # checked in __init__
        sn = self.zero_noise[:n] if sense_noise is None else sense_noise
        tn = self.zero_noise[:n] if torque_noise is None else torque_noise
        return (
            k0, n, p.arrays, p.ints, p.floats, r.limits, self.ref[:n], self.terms,
            self.model_form.fparams, self.model_form.iparams, self.step, self.form.params,
            self.state, self.signals, len(r.signals), r.sensing.params, r.sensing.state, sn,
            r.actuation.params, r.actuation.state, tn, r.dt, r.substeps, self.loop_params,
            r.record_qpos, self.rows[:n], self.out,
        )  # fmt: skip

    def prepare(self, progress: Progress | None) -> None:
        """Compiles (or loads) the controller's and the model's kernels, then the block over them.

        On a first run the model's kernel compiles in a child process on another core
        (`start_model_compile`) while this process compiles the controller's and the block's;
        the block is compiled for the status a model's ``terms`` returns (an int64), and again
        should the model's kernel return another type.
        """
        import numba

        from delta_arc._jit import warm_marker

        markers = [warm_marker(k) for k in (self.fn, self.form.step, self.model_form.terms)]
        first = not all(m.exists() for m in markers)
        if first and progress is not None:
            progress("compile", 0, 1)
        try:
            self._compile(first)
        except numba.core.errors.NumbaError as exc:
            detail = next((x.strip() for x in str(exc).splitlines() if x.strip()), "")
            raise ConfigError(
                f"controller {self.r.controller.name!r}",
                type(self.r.controller).__name__,
                "a compiled step(obs, mass, coriolis, gravity, params, state, dt, tau, signals) "
                "and nominal terms(delta, delta_dot, fparams, iparams, mass, coriolis, gravity) "
                "that compile together",
                f"numba: {detail[:200]}",
            ) from None
        self.r.plant.check_divergence(self.r.limits)  # its kernel, for the final check
        if first:
            for marker in markers:
                marker.touch()
            if progress is not None:
                progress("compile", 1, 1)

    def _compile(self, first: bool) -> None:
        import numba

        from delta_arc._jit import compile_elsewhere, wait_elsewhere
        from delta_arc._native import NativeKernel, NativeKernelType

        terms = self.model_form.terms
        terms_types = cl.terms_types(self.model_form.fparams, self.model_form.iparams)
        child, self.r.beside = self.r.beside, None  # started with the run, or now
        if child is None and first and terms is not cl.zero_terms:
            child = compile_elsewhere(terms, terms_types)
        try:
            self.step = NativeKernel(
                self.form.step, cl.step_types(self.form.params, self.state, self.signals)
            )
            if child is None:
                self.terms = NativeKernel(terms, terms_types)
                terms_type = self.terms.numba_type
            else:  # meanwhile in the child: what a model's terms return, its status
                terms_type = NativeKernelType(numba.types.int64, terms_types)
            self.fn.compile(self._signature(terms_type))
        except BaseException:
            wait_elsewhere(child, stop=True)  # the block does not compile: say so at once
            raise
        if child is not None:
            wait_elsewhere(child)
            self.terms = NativeKernel(terms, terms_types)  # loaded from the child's cache entry
            if self.terms.numba_type != terms_type:
                self.fn.compile(self._signature(self.terms.numba_type))

    def _signature(self, terms_type: Any) -> tuple:
        import numba

        args = list(self._args(0, 0))
        args[7] = terms_type  # the model's kernel, perhaps still compiling elsewhere
        return tuple(a if isinstance(a, numba.types.Type) else numba.typeof(a) for a in args)

    def block(
        self, k0: int, ref: JointReference, sense_noise: np.ndarray, torque_noise: np.ndarray
    ) -> None:
        n = len(ref.t)
        m = self.r.n
        self.rows = self.buffers[self.buffers[0] is self.rows]  # the other one
        table = self.ref
        table[:n, 0] = ref.t
        table[:n, 1 : 1 + m] = ref.delta
        table[:n, 1 + m : 1 + 2 * m] = ref.delta_dot
        table[:n, 1 + 2 * m : 1 + 3 * m] = ref.delta_ddot
        self.rows_written = 0
        self.out[:] = 0.0
        try:
            code = int(self.fn(*self._args(k0, n, sense_noise, torque_noise)))
        except Exception as exc:  # a user kernel that raises: the run stops as a divergence does
            self.rows_written = int(self.out[1])
            t = (k0 + self.rows_written) * self.r.dt
            raise _Divergence(t, controller_failure(self.r.controller.name, exc)) from None
        finally:  # also when Ctrl-C lands as the call returns
            self.rows_written = int(self.out[1])
        if code:
            self._raise(code, k0)

    def _raise(self, code: int, k0: int) -> None:
        r, value = self.r, float(self.out[0])
        k = k0 + self.rows_written  # the tick that stopped
        if code in status.PLANT:  # the state the last period left, at k dt
            raise _Divergence(k * r.dt, plants.divergence_reason(code, value, r.limits))
        if code == cl.STATUS_TORQUE:
            t = (k - 1) * r.dt  # the row is written, as in the python loop
            raise _Divergence(t, _torque_reason(value, r.rs))
        model = r.controller.model
        reason = model.status_error(code, r.plant.q).reason if model is not None else str(code)
        raise _Divergence(k * r.dt, f"left the workspace: {reason}")

    def finish(self) -> None:
        owner = self.form.owner
        if owner is not None and hasattr(owner, "sync_state"):
            last = self.rows_written
            lo = self.r.layout["signals"][0]
            count = len(self.r.signals)
            signals = self.rows[last - 1, lo : lo + count] if last else self.signals[:count]
            owner.sync_state(self.state, signals)


# --- a run stepped a few ticks at a time --------------------------------------------------------


class Stepper:
    """A run advanced a few ticks at a time, its state kept between calls.

    The components, clock, stages, noise and divergence checks are `run`'s: the reference is
    sampled and the stages' noise drawn in the same blocks of `BLOCK_TICKS` ticks, so a run
    advanced piece by piece writes the rows `run` writes, bit for bit. The Gymnasium environment
    (`delta_arc.gym`) steps its runs with it.

    Args:
        scenario: What to run (as for `run`).
        controller: A controller to use instead of the scenario's.
        trajectory: A trajectory to use instead of the scenario's.
        record_qpos: Write the MuJoCo qpos into each row.
    """

    def __init__(
        self, scenario: Scenario, *, controller: Controller | None = None,
        trajectory: Trajectory | None = None, record_qpos: bool = False,
    ) -> None:  # fmt: skip
        self.run = _Run(scenario, controller, trajectory, (), None, record_qpos)
        self.engine: _Engine | None = None
        self.tick = 0
        self.divergence: SimulationDiverged | None = None
        self._block: tuple[int, JointReference, np.ndarray, np.ndarray] | None = None

    @property
    def ticks(self) -> int:
        """Control ticks of the whole run."""
        return self.run.ticks

    @property
    def done(self) -> bool:
        """Whether the run reached its duration or diverged."""
        return self.divergence is not None or self.tick >= self.run.ticks

    @property
    def controller_state(self) -> np.ndarray:
        """The controller kernel's live state array (what its next tick reads)."""
        if isinstance(self.engine, _CompiledEngine):
            return self.engine.state
        controller: Any = self.run.controller  # a KernelController's own array in Python
        return controller._state

    def reset(self, seed: int | None = None, delta: np.ndarray | None = None) -> None:
        """Back to t = 0: controller, stages and plant reset (and compiled before it returns).

        Args:
            seed: The stages' noise seed instead of ``run.seed``.
            delta: (n,) initial joint positions instead of ``initial.delta`` [rad or m].
        """
        r = self.run
        if seed is not None:
            r.sensing = Sensing(r.scenario.sensing, r.dt, seed, r.n)
            r.actuation = Actuation(r.scenario.actuation, r.dt, seed, r.n)
        initial = r.scenario.initial
        r.controller.reset()
        r.sensing.reset()
        r.actuation.reset()
        if delta is None:
            delta = np.array(initial.delta) if initial.delta else r._home()
        r.plant.reset(
            q=np.array(delta, dtype=float),
            q_dot=np.array(initial.delta_dot) if initial.delta_dot else None,
        )
        self.engine = _CompiledEngine(r) if r.loop == "compiled" else _PythonEngine(r)
        self.engine.prepare(None)
        self.tick, self.divergence, self._block = 0, None, None

    def _block_at(self, k: int) -> tuple[int, JointReference, np.ndarray, np.ndarray]:
        """The block of ticks holding tick k: its reference and noise (`run`'s, drawn in order)."""
        r = self.run
        k0 = k - k % BLOCK_TICKS
        if self._block is None or self._block[0] != k0:
            n = min(BLOCK_TICKS, r.ticks - k0)
            ref = r.trajectory.reference((k0 + np.arange(n)) * r.dt, r.kinematics)
            self._block = (k0, ref, r.sensing.draw(n).copy(), r.actuation.draw(n).copy())
        return self._block

    def observation(self) -> np.ndarray:
        """What the controller sees at the current tick: the `OBS_FIELDS` array.

        The sensing stage runs on a copy of its state, so the run is unchanged. After the last
        tick, the reference there and a noise-free measurement.
        """
        from delta_arc.sim.sensing import sense

        r = self.run
        n = r.n
        obs = np.empty(1 + 5 * n)
        if self.tick < r.ticks:
            k0, ref, noise, _ = self._block_at(self.tick)
            i, noise_i = self.tick - k0, noise[self.tick - k0]
        else:
            ref = r.trajectory.reference(np.array([self.tick * r.dt]), r.kinematics)
            i, noise_i = 0, np.zeros(n)
        delta_m, rate_m = np.empty(n), np.empty(n)
        state = r.sensing.state.copy()
        sense(r.plant.q, r.plant.q_dot, noise_i, r.sensing.params, state, delta_m, rate_m)
        obs[0] = ref.t[i]
        obs[1 : 1 + n], obs[1 + n : 1 + 2 * n] = delta_m, rate_m
        obs[1 + 2 * n : 1 + 3 * n], obs[1 + 3 * n : 1 + 4 * n] = ref.delta[i], ref.delta_dot[i]
        obs[1 + 4 * n :] = ref.delta_ddot[i]
        return obs

    def advance(self, n: int) -> tuple[np.ndarray, JointReference]:
        """Runs the next n ticks (fewer at the run's end).

        Returns:
            The ticks' rows (`compiled_loop.ROW_FIELDS` layout; a view, valid until the next
            call) and their reference.

        Raises:
            SimulationDiverged: If the run diverged (`divergence`; the rows up to it are lost).
        """
        r, engine = self.run, self.engine
        if engine is None:
            raise ConfigError("Stepper.advance", n, "a call after Stepper.reset()")
        end = min(self.tick + n, r.ticks)
        parts: list[tuple[np.ndarray, JointReference]] = []
        try:
            while self.tick < end:
                k0, ref, sense_noise, torque_noise = self._block_at(self.tick)
                i0, i1 = self.tick - k0, min(end - k0, len(ref.t))
                sub = JointReference(*(a[i0:i1] for a in ref))
                try:
                    engine.block(self.tick, sub, sense_noise[i0:i1], torque_noise[i0:i1])
                finally:
                    self.tick += engine.rows_written
                rows = engine.rows[: i1 - i0]  # the next block overwrites the engine's rows
                parts.append((rows if self.tick >= end else rows.copy(), sub))
            if self.tick >= r.ticks:
                engine.final_check(r.ticks)
        except _Divergence as exc:
            self.divergence = SimulationDiverged(exc.time, exc.reason)
            raise self.divergence from None
        if len(parts) == 1:
            return parts[0]
        if not parts:
            return engine.rows[:0], JointReference(*(np.zeros((0, *a.shape[1:])) for a in ref))
        columns = zip(*(p[1] for p in parts), strict=True)  # t, p, delta, ... of each part
        return np.concatenate([p[0] for p in parts]), JointReference(*map(np.concatenate, columns))

    def block_log(self, rows: np.ndarray, ref: JointReference) -> RunLog:
        """Rows `advance` returned as a `RunLog` block (every channel, every tick)."""
        return self.run._block_log(rows, ref, len(rows))

    def close(self) -> None:
        """Syncs the Python objects (the controller's state) with the run's end."""
        if self.engine is not None:
            self.engine.finish()


def _provenance(scenario: Scenario) -> dict[str, Any]:
    """What produced the run: versions, commit, the scenario's hash.

    The command line is the caller's to add (a sweep's workers share the sweep's).
    """
    from delta_arc.outputs.provenance import provenance

    info = provenance(scenario)
    info.pop("command_line", None)
    return info


def _torque_reason(peak: float, rs) -> str:
    return f"torque {peak:.3g} N m > run.max_torque={rs.max_torque:g}"


__all__ = [
    "BLOCK_TICKS",
    "CHANNELS",
    "PLANTS",
    "SUMMARY_KEYS",
    "Metrics",
    "RunResult",
    "Sink",
    "Stepper",
    "build_controller",
    "build_nominal",
    "build_plant",
    "build_trajectory",
    "build_uncertainty",
    "run",
    "summarize",
]
