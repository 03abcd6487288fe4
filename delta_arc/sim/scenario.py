"""Scenarios: every setting of a run, from a TOML file shipped with the package or the user's.

A scenario has five sections, each a frozen, validated dataclass: ``[run]``, ``[controller]``,
``[trajectory]``, ``[uncertainty]`` and ``[initial]``. Every value can be overridden with
``section.key=value`` (the value in TOML syntax: ``controller.gamma=12.54``,
``uncertainty.friction_on=false``, ``initial.delta=[0.3, 0.3, 0.3]``). Unknown keys and
ill-typed values are refused with the valid keys listed. A path inside a scenario file
(`PATH_KEYS`, a controller file in ``controller.kind``) is relative to that file; one given as an
override, to the working directory (`resolve_path`).

The shipped ``paper`` scenario is section 5.2 exactly: the helix, the paper's gains, uncertainty
bounds 0.8 and gamma from the optimal design for beta = (1, 1, 1) (6.7754, the paper's 6.78).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import numbers
import sys
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from delta_arc import _validate as v
from delta_arc.dynamics.plants import ODE_MODELS, whole_steps
from delta_arc.dynamics.uncertainty_model import StribeckFriction, Uncertainty
from delta_arc.errors import ConfigError, InputFileError, UnknownNameError
from delta_arc.robot.geometry import DeltaGeometry

PLANTS = ("mujoco", "mujoco-lumped", "ode")
NOMINAL_MODELS = ("pinocchio-lumped", "pinocchio-distributed", "lumped", "pinocchio")
LOOPS = ("auto", "compiled", "python")
TRAJECTORY_KINDS = ("helix", "pick_and_place", "fixed_point", "waypoints")
#: Spaces of ``trajectory.kind = "waypoints"``: the end effector's (t, x, y, z) or the joints'.
WAYPOINT_SPACES = ("task", "joint")


@dataclass(frozen=True)
class RunSettings:
    """How the simulation runs.

    Attributes:
        duration: Simulated time [s].
        control_rate_hz: Control ticks per second; a whole number of physics steps per tick.
        physics_dt: MuJoCo timestep [s] (ignored by the ``ode`` plant).
        plant: ``"mujoco"`` (distributed masses, the true plant), ``"mujoco-lumped"`` or
            ``"ode"`` (the paper's lumped equations integrated by scipy).
        loop: How the MuJoCo plant is driven: ``"compiled"`` (blocks of ticks in one compiled
            call composed from the components' compiled forms, MuJoCo's ``mj_step`` called from
            it), ``"python"`` (the runner's own loop calling the Python objects: any
            controller, Pinocchio itself), or ``"auto"`` (default: compiled where every
            component has a compiled form, else python); see scripts/bench_sim.py.
        ode_rtol: Relative tolerance of the ``ode`` plant's integrator.
        ode_model: The reduced model the ``ode`` plant integrates: ``"lumped"`` (Appendix A in
            closed form), ``"pinocchio-lumped"`` or ``"pinocchio-distributed"`` (the rigid
            counterpart of ``mujoco-lumped`` / ``mujoco``).
        max_joint_speed: Divergence limit on |delta_dot| [rad/s].
        max_loop_closure_error: Divergence limit on the loop-closure error [m].
        max_torque: Divergence limit on a commanded torque |tau_i| [N m] (the paper's stay
            below ~30; a controller sampled too slowly chatters with exploding torques).
        seed: Seed for anything random in the scenario (Monte Carlo draws, sensor noise).
        log_rate_hz: Rate of the stored log [Hz]: 0 (default) keeps every tick; else a rate
            that divides the control rate (every n-th tick is stored; metrics use every tick).
    """

    duration: float = 10.0
    control_rate_hz: float = 4000.0
    physics_dt: float = 0.000125
    plant: str = "mujoco"
    loop: str = "auto"
    ode_rtol: float = 1e-7
    ode_model: str = "lumped"
    max_joint_speed: float = 100.0
    max_loop_closure_error: float = 1e-3
    max_torque: float = 1000.0
    seed: int = 0
    log_rate_hz: float = 0.0

    def __post_init__(self) -> None:
        v.positive("run.duration", self.duration)
        v.positive("run.control_rate_hz", self.control_rate_hz)
        if self.ticks() < 1:
            raise ConfigError(
                "run.duration",
                self.duration,
                f">= one control period ({self.control_dt:g} s at {self.control_rate_hz:g} Hz)",
                "a shorter run logs nothing",
            )
        v.non_negative("run.log_rate_hz", self.log_rate_hz)
        self.log_every()
        v.positive("run.physics_dt", self.physics_dt)
        v.one_of("run.plant", self.plant, PLANTS)
        v.one_of("run.loop", self.loop, LOOPS)
        v.positive("run.ode_rtol", self.ode_rtol)
        if self.ode_rtol < ODE_RTOL_MIN:
            raise ConfigError(
                "run.ode_rtol",
                self.ode_rtol,
                f">= {ODE_RTOL_MIN:.3g} (scipy raises a smaller one to that silently)",
            )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError("run.seed", self.seed, "a whole number >= 0 (numpy's seeds)")
        v.one_of("run.ode_model", self.ode_model, ODE_MODELS)
        v.positive("run.max_joint_speed", self.max_joint_speed)
        v.positive("run.max_loop_closure_error", self.max_loop_closure_error)
        v.positive("run.max_torque", self.max_torque)

    @property
    def control_dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_rate_hz

    def ticks(self) -> int:
        """Control ticks of the run (the runner's count)."""
        return int(math.floor(self.duration / self.control_dt + 1e-9))

    def log_every(self) -> int:
        """Control ticks per logged row (1 when ``log_rate_hz`` is 0).

        Raises:
            ConfigError: If ``log_rate_hz`` does not divide the control rate into whole ticks.
        """
        if self.log_rate_hz == 0:
            return 1
        ratio = self.control_rate_hz / self.log_rate_hz
        n = round(ratio)
        if n < 1 or abs(ratio - n) > 1e-9 * ratio:
            rate = self.control_rate_hz
            choices = ", ".join(f"{rate / k:g}" for k in (1, 4, 10, 40, 100) if rate / k >= 1)
            raise ConfigError(
                "run.log_rate_hz",
                self.log_rate_hz,
                f"0 (every tick) or a rate dividing run.control_rate_hz={rate:g} into whole "
                f"ticks (the ratio is {ratio:.4g})",
                f"e.g. {choices} Hz",
            )
        return n

    def logged_rows(self) -> int:
        """Rows the log of a full run holds (every ``log_every()``-th tick, the first included)."""
        return -(-self.ticks() // self.log_every())

    def substeps(self) -> int:
        """Physics steps per control period.

        Raises:
            ConfigError: If the control period is not a whole number of physics steps.
        """
        return whole_steps(self.control_dt, self.physics_dt, self.control_rate_hz)


CONTROLLER_COMMON = ("kind", "nominal_model")


@dataclass(frozen=True)
class ControllerSettings:
    """Which controller, the nominal model it believes in, and its parameters.

    The keys of the ``[controller]`` table are ``kind``, ``nominal_model`` and the fields of the
    kind's ``Parameters`` dataclass (`delta_arc.control.Controller`): for ``"arc"`` those of
    `delta_arc.control.ARCParameters` (gains, gamma or ``"design"``, the named readings of the
    text), for ``"nominal"`` a, b, d, for ``"pd"`` kp, kd; for a user's class its own.

    Attributes:
        kind: ``"arc"`` (C1 + C2 + C3), ``"nominal"`` (C1 + C2), ``"pd"``, an installed
            plugin's name, ``"package.module:Class"`` or ``"path/to/file.py:Class"``
            (`delta_arc.control.registry`).
        nominal_model: The model the controller believes in: ``"pinocchio-lumped"`` (paper's
            masses, derived by Pinocchio from the MJCF: the default), ``"pinocchio-distributed"``
            (the plant's own masses) or ``"lumped"`` (Appendix A in closed form, the
            cross-check).
        params: The kind's parameters (missing ones take the class's defaults).
    """

    kind: str = "arc"
    nominal_model: str = "pinocchio-lumped"
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        v.one_of("controller.nominal_model", self.nominal_model, NOMINAL_MODELS)
        if not isinstance(self.params, dict):
            raise ConfigError("controller", self.params, "a table of the controller's parameters")
        object.__setattr__(self, "params", dict(self.params))
        # Validates the kind and every parameter; keeps every value, normalised.
        object.__setattr__(self, "params", dataclasses.asdict(self.parameters()))

    def __getattr__(self, name: str) -> Any:
        """A parameter of the kind by name (``settings.gamma``)."""
        params = self.__dict__.get("params", {})
        if name in params:
            return params[name]
        raise AttributeError(f"controller {self.__dict__.get('kind')!r} has no parameter {name!r}")

    def controller_class(self) -> Any:
        """The class ``kind`` names (see `delta_arc.control.controller_class`)."""
        from delta_arc.control.registry import controller_class

        return controller_class(self.kind)

    def parameters_class(self) -> Any:
        """The kind's ``Parameters`` (see `delta_arc.control.parameters.parameters_class`)."""
        from delta_arc.control.parameters import parameters_class

        return parameters_class(self.kind)

    def parameter_defaults(self) -> dict[str, Any]:
        """``{key: default}`` of the kind's ``Parameters``."""
        cls = self.parameters_class()
        out = {}
        for f in dataclasses.fields(cls):
            if f.default is not dataclasses.MISSING:
                out[f.name] = f.default
            elif f.default_factory is not dataclasses.MISSING:
                out[f.name] = f.default_factory()
            else:
                out[f.name] = None  # required: no default
        return out

    def parameters(self) -> Any:
        """The kind's validated ``Parameters`` instance.

        Raises:
            UnknownNameError: For a key the kind does not take (lists the valid ones).
            ConfigError: For a value of the wrong type or out of range.
        """
        cls = self.parameters_class()
        defaults = self.parameter_defaults()
        values = {}
        for key, value in self.params.items():
            if key not in defaults:
                valid = [f"controller.{n}" for n in (*CONTROLLER_COMMON, *defaults)]
                raise UnknownNameError(
                    f"scenario key for controller {self.kind!r}", f"controller.{key}", valid
                )
            values[key] = _coerce_field(cls, key, value, defaults[key])
        missing = [k for k, d in defaults.items() if d is None and k not in values]
        if missing:
            raise ConfigError(
                f"controller.{missing[0]}", None, f"a value (required by {self.kind!r})"
            )
        try:
            return cls(**values)
        except (TypeError, ValueError) as exc:
            if isinstance(exc, ConfigError):
                raise
            raise ConfigError(f"controller ({self.kind})", values, str(exc)) from None

    def flat(self) -> dict[str, Any]:
        """``{key: value}`` of the table: kind, nominal_model and every parameter."""
        return {"kind": self.kind, "nominal_model": self.nominal_model, **self.params}

    def with_values(self, values: dict[str, Any]) -> ControllerSettings:
        """A copy with ``{key: value}`` applied; a new ``kind`` keeps the parameters it shares."""
        kind = values.get("kind", self.kind)
        if not isinstance(kind, str):
            raise ConfigError("controller.kind", kind, "a controller name (a string)")
        params = dict(self.params)
        if kind != self.kind:
            new = ControllerSettings(kind, self.nominal_model).parameter_defaults()
            params = {k: x for k, x in params.items() if k in new}
        nominal = values.get("nominal_model", self.nominal_model)
        if not isinstance(nominal, str):
            raise ConfigError("controller.nominal_model", nominal, f"one of {NOMINAL_MODELS}")
        params.update({k: x for k, x in values.items() if k not in CONTROLLER_COMMON})
        return ControllerSettings(kind, nominal, params)


def _coerce_field(cls: type, key: str, value: Any, default: Any) -> Any:
    """`_coerce` for a parameter dataclass field; fields annotated ``... | str`` take strings."""
    hints = {f.name: str(f.type) for f in dataclasses.fields(cls)}
    if isinstance(value, str) and "str" in hints.get(key, ""):
        return value
    if default is None:
        return value
    if isinstance(default, str) and not isinstance(value, str) and "float" in hints.get(key, ""):
        default = 0.0  # a number where the default is a word ("design")
    return _coerce(f"controller.{key}", value, default)


VELOCITY_ESTIMATES = ("measured", "finite_difference", "filtered")
#: The smallest ``run.ode_rtol`` scipy's solve_ivp honours (100 machine epsilons).
ODE_RTOL_MIN = 100 * sys.float_info.epsilon
#: The largest ``sensing.delay_ticks`` accepted (a second at 10 kHz).
MAX_DELAY_TICKS = 10000


@dataclass(frozen=True)
class SensingSettings:
    """What happens between the plant's joints and the controller (`delta_arc.sim.sensing`).

    The defaults are the ideal sensor: the controller sees the exact angles and rates of the
    tick, bit for bit the loop without this section.

    Attributes:
        angle_noise_std: White noise on each measured angle [rad], drawn from ``run.seed``.
        encoder_counts_per_rev: Encoder resolution [counts/rev]: angles are rounded to
            multiples of 2 pi / counts; 0 (default) for none.
        velocity: How the rates are obtained: ``"measured"`` (the true rates, default),
            ``"finite_difference"`` (of the measured angles over one control period) or
            ``"filtered"`` (the finite difference through a first-order low-pass at
            ``velocity_cutoff_hz``).
        velocity_cutoff_hz: Cutoff of the ``"filtered"`` rate estimate [Hz], below the
            control loop's Nyquist rate ``run.control_rate_hz / 2`` (checked by the runner).
        delay_ticks: Whole control periods between measuring and the torque computed from
            the measurement: at tick k the controller sees the measurement of tick k - D.
    """

    angle_noise_std: float = 0.0
    encoder_counts_per_rev: int = 0
    velocity: str = "measured"
    velocity_cutoff_hz: float = 500.0
    delay_ticks: int = 0

    def __post_init__(self) -> None:
        _non_negative_number("sensing.angle_noise_std", self.angle_noise_std, "[rad]")
        _whole_number("sensing.encoder_counts_per_rev", self.encoder_counts_per_rev, 2**40)
        v.one_of("sensing.velocity", self.velocity, VELOCITY_ESTIMATES)
        if not (math.isfinite(self.velocity_cutoff_hz) and self.velocity_cutoff_hz > 0):
            raise ConfigError(
                "sensing.velocity_cutoff_hz",
                self.velocity_cutoff_hz,
                "> 0 and below the Nyquist rate run.control_rate_hz / 2 [Hz]",
            )
        _whole_number("sensing.delay_ticks", self.delay_ticks, MAX_DELAY_TICKS)
        default_cutoff = SensingSettings.__dataclass_fields__["velocity_cutoff_hz"].default
        if self.velocity != "filtered" and self.velocity_cutoff_hz != default_cutoff:
            raise ConfigError(
                "sensing.velocity_cutoff_hz",
                self.velocity_cutoff_hz,
                f"no setting with sensing.velocity={self.velocity!r} (it has no effect there)",
                "set sensing.velocity = 'filtered' to filter the rates, or drop the cutoff",
            )

    @property
    def ideal(self) -> bool:
        """Whether the controller sees the exact state of the tick (every setting off)."""
        return (
            self.angle_noise_std == 0
            and self.encoder_counts_per_rev == 0
            and self.velocity == "measured"
            and self.delay_ticks == 0
        )

    def check_delay(self, ticks: int) -> None:
        """Refuses a delay at least as long as the run: the controller would see no measurement.

        Raises:
            ConfigError: For ``delay_ticks >= ticks``.
        """
        if self.delay_ticks >= ticks:
            raise ConfigError(
                "sensing.delay_ticks",
                self.delay_ticks,
                f"fewer than the run's {ticks} control ticks (run.duration x run.control_rate_hz)",
                "the controller would never see a measurement: shorten the delay",
            )

    def check_rate(self, control_rate_hz: float) -> None:
        """Refuses a rate-filter cutoff at or above the loop's Nyquist rate.

        Raises:
            ConfigError: For ``velocity = "filtered"`` with a cutoff >= control_rate_hz / 2.
        """
        nyquist = control_rate_hz / 2
        if self.velocity == "filtered" and self.velocity_cutoff_hz >= nyquist:
            raise ConfigError(
                "sensing.velocity_cutoff_hz",
                self.velocity_cutoff_hz,
                f"> 0 and < {nyquist:g} Hz, the Nyquist rate of run.control_rate_hz="
                f"{control_rate_hz:g}",
            )


@dataclass(frozen=True)
class ActuationSettings:
    """What happens between the controller's torque and the motor shafts.

    The defaults are the ideal motor: the commanded torque acts at once, exactly.

    Attributes:
        torque_limit: Per-motor saturation |tau_i| <= limit [N m]; 0 (default) for none.
        bandwidth_hz: First-order lag of the motor torque behind the (saturated) command,
            cutoff [Hz]; 0 (default) for an ideal motor.
        torque_noise_std: White noise on each applied torque [N m], drawn from ``run.seed``.
    """

    torque_limit: float = 0.0
    bandwidth_hz: float = 0.0
    torque_noise_std: float = 0.0

    def __post_init__(self) -> None:
        v.non_negative("actuation.torque_limit", self.torque_limit)
        _non_negative_number(
            "actuation.bandwidth_hz", self.bandwidth_hz, "[Hz] (0 for an ideal motor)"
        )
        _non_negative_number("actuation.torque_noise_std", self.torque_noise_std, "[N m]")

    @property
    def ideal(self) -> bool:
        """Whether the saturated command acts exactly and at once."""
        return self.bandwidth_hz == 0 and self.torque_noise_std == 0


def _non_negative_number(field: str, value: float, unit: str) -> None:
    if not (math.isfinite(value) and value >= 0):
        raise ConfigError(field, value, f"a finite number >= 0 {unit}")


def _whole_number(field: str, value: int, high: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= high:
        raise ConfigError(field, value, f"a whole number in [0, {high}]")


class _GeometryBase:
    """The robot's dimensions and masses (`delta_arc.robot.DeltaGeometry`; the paper's).

    Its fields are `DeltaGeometry`'s (lengths, radii, masses, joint range, singularity margin)
    but the platform mass, which is ``uncertainty.platform_mass`` (the nominal payload). Another
    robot than the paper's gets its MJCF generated on the fly (cached by content), so the MuJoCo
    plant, the Pinocchio nominal models and the closed-form model describe the same robot.
    """

    def __post_init__(self) -> None:
        geometry = self.build(0.3)  # validates every field through the DeltaGeometry it describes
        if geometry != DeltaGeometry():  # another robot than the paper's: its models generated
            from delta_arc.robot import mjcf

            mjcf.check_generates(geometry)

    def build(self, platform_mass: float) -> DeltaGeometry:
        """The `DeltaGeometry` with these values and the given platform mass [kg]."""
        return DeltaGeometry(**dataclasses.asdict(self), mo=platform_mass)  # type: ignore[call-overload]


#: The ``[geometry]`` section: `DeltaGeometry`'s fields (one definition) but ``mo``.
GeometrySettings: Any = dataclasses.make_dataclass(
    "GeometrySettings",
    [
        (f.name, f.type, dataclasses.field(default=f.default))
        for f in dataclasses.fields(DeltaGeometry)
        if f.init and f.name != "mo"
    ],
    bases=(_GeometryBase,),
    frozen=True,
)
GeometrySettings.__module__ = __name__  # pickled by reference, like the other sections
GeometrySettings.__doc__ = _GeometryBase.__doc__


@dataclass(frozen=True)
class TrajectorySettings:
    """The desired path (see `delta_arc.trajectory`).

    Attributes:
        kind: ``"helix"`` (the paper's), ``"pick_and_place"``, ``"fixed_point"`` or
            ``"waypoints"`` (a CSV file through a quintic spline).
        radius, omega, depth, descent: Helix parameters [m, rad/s, m, m/s].
        pick, place, lift, leg_time, dwell: Pick-and-place parameters [m, m, m, s, s].
        point: Fixed point [m].
        file: Waypoint CSV file (in a scenario file, relative to that file).
        space: ``"task"``: rows ``t, x, y, z`` of the end effector [s, m] (a robot of
            ``[robot]`` reaches them through its numerical inverse kinematics); ``"joint"``:
            rows ``t, q1, ..., qn`` of the actuated joints [s, rad].
    """

    kind: str = "helix"
    radius: float = 0.1
    omega: float = 1.0
    depth: float = 0.4
    descent: float = 0.02 / math.pi
    pick: tuple[float, float, float] = (-0.1, 0.0, -0.45)
    place: tuple[float, float, float] = (0.1, 0.05, -0.45)
    lift: float = 0.05
    leg_time: float = 0.4
    dwell: float = 0.2
    point: tuple[float, float, float] = (0.0, 0.0, -0.4)
    file: str = ""
    space: str = "task"

    def __post_init__(self) -> None:
        v.one_of("trajectory.kind", self.kind, TRAJECTORY_KINDS)
        v.one_of("trajectory.space", self.space, WAYPOINT_SPACES)
        if self.kind == "waypoints" and not self.file:
            raise ConfigError(
                "trajectory.file", self.file, "a CSV file of t, x, y, z rows for kind waypoints"
            )


#: The defaults of `UncertaintySettings`: the paper's, as `Uncertainty` holds them.
_PAPER_UNCERTAINTY, _PAPER_FRICTION = Uncertainty(), StribeckFriction()


@dataclass(frozen=True)
class UncertaintySettings:
    """The injected uncertainty (`delta_arc.dynamics.uncertainty.Uncertainty` has each field).

    Flat (the friction's constants beside the rest, as in the ``[uncertainty]`` table); each
    default is `Uncertainty`'s own, so the two cannot drift apart.
    """

    dm: float = _PAPER_UNCERTAINTY.dm
    dfn: float = _PAPER_UNCERTAINTY.dfn
    dfe: float = _PAPER_UNCERTAINTY.dfe
    platform_mass: float = _PAPER_UNCERTAINTY.platform_mass
    normal_force: float = _PAPER_UNCERTAINTY.normal_force
    disturbance: tuple[float, ...] = _PAPER_UNCERTAINTY.disturbance
    friction_on: bool = _PAPER_UNCERTAINTY.friction_on
    disturbance_on: bool = _PAPER_UNCERTAINTY.disturbance_on
    phase_m: float = _PAPER_UNCERTAINTY.phase_m
    phase_n: float = _PAPER_UNCERTAINTY.phase_n
    phase_e: float = _PAPER_UNCERTAINTY.phase_e
    mu_d: float = _PAPER_FRICTION.mu_d
    mu_s: float = _PAPER_FRICTION.mu_s
    mu_v: float = _PAPER_FRICTION.mu_v
    stribeck_velocity: float = _PAPER_FRICTION.stribeck_velocity
    friction_arm: float = _PAPER_FRICTION.friction_arm
    payload_body: str = ""  # "": the robot's payload body (Uncertainty's None)

    def __post_init__(self) -> None:
        self.build()  # validates every field through the Uncertainty it describes

    def build(self) -> Uncertainty:
        """The plant's `Uncertainty` with these values (the field names are the same).

        ``payload_body = ""`` is the robot's own payload body.
        """
        values = dataclasses.asdict(self)
        friction = {f.name: values.pop(f.name) for f in dataclasses.fields(StribeckFriction)}
        values["payload_body"] = values["payload_body"] or None
        return Uncertainty(**values, friction=StribeckFriction(**friction))


@dataclass(frozen=True)
class InitialSettings:
    """The initial state (section 5.1).

    Attributes:
        delta: Actuated joint positions at t0 [rad or m], one per actuated joint; empty: the
            robot's keyframe (the Delta's home angles).
        delta_dot: Their rates at t0 [rad/s or m/s]; empty: at rest.
    """

    delta: tuple[float, ...] = ()
    delta_dot: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for name in ("delta", "delta_dot"):
            value = getattr(self, name)
            size = len(value) if isinstance(value, tuple | list) else 1
            arr = v.vector(f"initial.{name}", value, size) if size else np.zeros(0)
            object.__setattr__(self, name, tuple(float(x) for x in arr))


@dataclass(frozen=True)
class RobotSettings:
    """The robot (``[robot]``): a closed chain from its MJCF (`delta_arc.Robot.from_mjcf`).

    Without ``mjcf`` the robot is the paper's Delta, generated from ``[geometry]``.

    Attributes:
        mjcf: The MJCF file (in a scenario file, relative to that file).
        actuated: The actuated joints (empty: those the MJCF's actuators drive, in order).
        end_effector: The end-effector site (logged as ``platform_pos``; task-space paths).
        keyframe: The keyframe a run starts from without ``[initial]``.
        constraint_settings: ``"tuned"`` (the project's loop settings) or ``"as-written"``.
    """

    mjcf: str = ""
    actuated: tuple[str, ...] = ()
    end_effector: str = ""
    keyframe: str = "home"
    constraint_settings: str = "tuned"

    def __post_init__(self) -> None:
        v.one_of("robot.constraint_settings", self.constraint_settings, ("tuned", "as-written"))

    @property
    def is_delta(self) -> bool:
        """Whether the robot is the Delta of ``[geometry]`` (no ``mjcf``)."""
        return not self.mjcf

    def build(self) -> Any:
        """The `delta_arc.Robot` of the MJCF (built once per settings; None for the Delta).

        Raises:
            ModelError, UnknownNameError: As `delta_arc.Robot.from_mjcf`.
        """
        if self.is_delta:
            return None
        return _robot(self)


@functools.cache
def _robot(settings: RobotSettings) -> Any:
    from delta_arc.robot.base import Robot

    return Robot.from_mjcf(
        settings.mjcf, list(settings.actuated) or None, settings.end_effector or None,
        settings.keyframe or None, settings.constraint_settings,
    )  # fmt: skip


SECTIONS: dict[str, type] = {
    "run": RunSettings,
    "controller": ControllerSettings,
    "trajectory": TrajectorySettings,
    "uncertainty": UncertaintySettings,
    "initial": InitialSettings,
    "actuation": ActuationSettings,
    "sensing": SensingSettings,
    "geometry": GeometrySettings,
    "robot": RobotSettings,
}
#: The Scenario attribute of a section, where it is not the section's name.
_ATTRIBUTES = {"robot": "robot_settings"}


def _attribute(section: str) -> str:
    return _ATTRIBUTES.get(section, section)


@dataclass(frozen=True)
class Scenario:
    """All settings of one run.

    Attributes:
        name: Scenario name (the shipped file's stem, or the user's file name).
        run, controller, trajectory, uncertainty, initial, actuation, sensing, geometry: The
            sections.
        robot_settings: The ``[robot]`` section.
    """

    name: str = "custom"
    run: RunSettings = field(default_factory=RunSettings)
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    trajectory: TrajectorySettings = field(default_factory=TrajectorySettings)
    uncertainty: UncertaintySettings = field(default_factory=UncertaintySettings)
    initial: InitialSettings = field(default_factory=InitialSettings)
    actuation: ActuationSettings = field(default_factory=ActuationSettings)
    sensing: SensingSettings = field(default_factory=SensingSettings)
    geometry: _GeometryBase = field(default_factory=GeometrySettings)
    robot_settings: RobotSettings = field(default_factory=RobotSettings)

    def __post_init__(self) -> None:
        self.sensing.check_rate(self.run.control_rate_hz)  # the checks across sections
        self.sensing.check_delay(self.run.ticks())
        if not self.robot_settings.is_delta:
            return  # the robot's n is known once it is built (the runner checks)
        n = self.n_actuated
        for key, value in (
            ("initial.delta", self.initial.delta), ("initial.delta_dot", self.initial.delta_dot),
            ("uncertainty.disturbance", self.uncertainty.disturbance),
        ):  # fmt: skip
            if value and len(value) != n:
                raise ConfigError(
                    key, list(value), f"a list of {n} numbers, one per actuated joint"
                )

    @property
    def n_actuated(self) -> int:
        """The number of actuated joints of the scenario's robot (the Delta's 3)."""
        robot = self.robot_settings.build()
        return 3 if robot is None else robot.n_actuated

    def mechanism(self) -> Any:
        """The `delta_arc.Robot` of ``[robot]``, or None for the Delta of ``[geometry]``."""
        return self.robot_settings.build()

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (TOML/JSON-ready) of every section."""
        out: dict[str, Any] = {"name": self.name}
        for section in SECTIONS:
            if section == "robot" and self.robot_settings.is_delta:
                continue  # the Delta's scenarios read as they always did
            values = _section_values(getattr(self, _attribute(section)))
            out[section] = {k: list(x) if isinstance(x, tuple) else x for k, x in values.items()}
        return out

    def to_toml(self) -> str:
        """The scenario as a TOML file that `load` reads back equal (``load(f) == self``).

        Every section is written whole (defaults included), so the file does not depend on the
        defaults of the version that reads it. Floats are written with ``repr`` (exact).

        Raises:
            ConfigError: For a value TOML cannot hold (None, an object).
        """
        lines = [
            "# A delta_arc scenario with every value resolved (overrides applied).",
            f"name = {_toml_value('name', self.name)}",
        ]
        for section, values in self.to_dict().items():
            if section == "name":
                continue
            lines += ["", f"[{section}]"]
            lines += [
                f"{_toml_key(k)} = {_toml_value(f'{section}.{k}', x)}" for k, x in values.items()
            ]
        return "\n".join(lines) + "\n"

    def robot(self) -> DeltaGeometry:
        """The robot this scenario runs (the ``[geometry]`` section, payload from uncertainty)."""
        return self.geometry.build(self.uncertainty.platform_mass)

    def with_overrides(self, overrides: dict[str, Any]) -> Scenario:
        """A copy with ``{"section.key": value}`` applied (values already parsed).

        Raises:
            UnknownNameError: For an unknown section or key (lists the valid ones).
            ConfigError: For a value of the wrong type or out of range.
        """
        if not isinstance(overrides, dict):
            raise ConfigError("overrides", overrides, 'a dict {"section.key": value}')
        sections = {name: _section_values(getattr(self, _attribute(name))) for name in SECTIONS}
        controller: dict[str, Any] = {}
        for key, value in overrides.items():
            if not isinstance(key, str):
                raise ConfigError("override key", key, '"section.key" (a string)')
            section, _, name = key.partition(".")
            if section == "controller":  # validated against the kind's own parameters
                if not name:
                    raise UnknownNameError("scenario key", key, ["controller.kind", "..."])
                controller[name] = value
                continue
            _check_key(section, name)
            sections[section][name] = _coerce(key, value, sections[section][name])
        built = {
            _attribute(s): SECTIONS[s](**values)
            for s, values in sections.items()
            if s != "controller"
        }
        return Scenario(name=self.name, controller=self.controller.with_values(controller), **built)

    def flat(self) -> dict[str, Any]:
        """``{"section.key": value}`` for every setting."""
        return {
            f"{section}.{k}": x
            for section, values in self.to_dict().items()
            if isinstance(values, dict)
            for k, x in values.items()
        }


def _toml_key(key: str) -> str:
    bare = key.replace("_", "").replace("-", "").isalnum() and key.isascii()
    return key if bare else json.dumps(key, ensure_ascii=False)


def _toml_value(key: str, value: Any) -> str:
    """One value in TOML syntax (strings, booleans, numbers, arrays and tables of them)."""
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):  # numpy's too: written as the float they hold
        value = float(value)
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # a TOML basic string
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(key, x) for x in value) + "]"
    if isinstance(value, dict):
        items = (f"{_toml_key(str(k))} = {_toml_value(f'{key}.{k}', x)}" for k, x in value.items())
        return "{ " + ", ".join(items) + " }"
    raise ConfigError(key, value, "a value TOML can hold (a string, boolean, number or list)")


def _section_values(section: Any) -> dict[str, Any]:
    if isinstance(section, ControllerSettings):
        return section.flat()
    return dataclasses.asdict(section)


def valid_keys(controller_kind: str = "arc") -> list[str]:
    """Every ``section.key`` a scenario accepts (the controller's for ``controller_kind``)."""
    keys = []
    for s, cls in SECTIONS.items():
        if cls is ControllerSettings:
            names = ControllerSettings(controller_kind).flat()
            keys += [f"controller.{n}" for n in names]
        else:
            keys += [f"{s}.{f.name}" for f in dataclasses.fields(cls)]
    return keys


def _check_key(section: str, name: str) -> None:
    if section not in SECTIONS:
        raise UnknownNameError("scenario section", section, list(SECTIONS))
    names = [f.name for f in dataclasses.fields(SECTIONS[section])]
    if name not in names:
        raise UnknownNameError(
            "scenario key", f"{section}.{name}", [f"{section}.{n}" for n in names]
        )


_WHOLE_NUMBER_KEYS = {
    "sensing.delay_ticks": f"a whole number of control ticks in [0, {MAX_DELAY_TICKS}]",
    "sensing.encoder_counts_per_rev": "a whole number of counts per revolution >= 0",
}


#: Lists with one entry per actuated joint (their length is checked against the robot's).
_PER_JOINT_KEYS = {"uncertainty.disturbance", "initial.delta", "initial.delta_dot"}
#: Lists of names.
_NAME_LIST_KEYS = {"robot.actuated"}
#: Lists that may be empty: the initial state (empty: the robot's keyframe, at rest).
_MAY_BE_EMPTY = {"initial.delta", "initial.delta_dot"}


def _coerce(key: str, value: Any, default: Any) -> Any:
    """Checks ``value`` against the type of the field's default; ints are accepted as floats."""
    if key in _NAME_LIST_KEYS:
        if not isinstance(value, list | tuple) or not all(isinstance(x, str) for x in value):
            raise ConfigError(key, value, 'a list of names, e.g. ["shoulder_left", ...]')
        return tuple(value)
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(key, value, "true or false")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            if key in _WHOLE_NUMBER_KEYS:
                raise ConfigError(key, value, _WHOLE_NUMBER_KEYS[key])
            raise ConfigError(key, value, "an integer")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(key, value, "a number")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(key, value, 'a string (quote it in TOML: key="...")')
        return value
    if isinstance(default, tuple | list):
        wanted = (
            "a list of numbers, one per actuated joint"
            if key in _PER_JOINT_KEYS
            else f"a list of {len(default)} numbers"
        )
        if not isinstance(value, list | tuple) or (not value and key not in _MAY_BE_EMPTY):
            raise ConfigError(key, value, wanted)
        if key not in _PER_JOINT_KEYS and len(value) != len(default):
            raise ConfigError(key, value, wanted)
        if not all(isinstance(x, int | float) and not isinstance(x, bool) for x in value):
            raise ConfigError(key, value, wanted)
        return tuple(float(x) for x in value)
    raise ConfigError(key, value, f"a value like {default!r}")


def from_dict(
    data: dict[str, Any], name: str = "custom", base: str | Path | None = None
) -> Scenario:
    """A scenario from a nested dict (a parsed TOML file); missing values take the defaults.

    Args:
        data: ``{section: {key: value}}``.
        name: The scenario's name.
        base: The directory relative paths in ``data`` are taken against (`resolve_paths`); the
            scenario file's own directory when it comes from a file. None leaves them as
            given (relative to the working directory when used).

    Raises:
        UnknownNameError: For an unknown section or key.
        ConfigError: For an ill-typed value.
    """
    if not isinstance(data, dict):
        raise ConfigError(
            "scenario", data, "a table of sections", 'e.g. {"run": {"duration": 2.0}}'
        )
    defaults = Scenario(name=name)
    overrides: dict[str, Any] = {}
    for section, values in data.items():
        if section == "name":
            name = str(values)
            continue
        if not isinstance(values, dict):
            raise UnknownNameError("scenario section", section, list(SECTIONS))
        for key, value in values.items():
            overrides[f"{section}.{key}"] = value
    if base is not None:
        overrides = resolve_paths(overrides, base)
    return dataclasses.replace(defaults, name=name).with_overrides(overrides)


#: Scenario keys whose value is a file path. A relative path in a scenario file is relative to
#: that file; on the command line (``--set``) or in Python, to the working directory. Add a key
#: here when a section gains one; ``controller.kind`` (``"path/to/file.py:Class"``) is the other
#: kind of value that holds a path.
PATH_KEYS = ("trajectory.file", "robot.mjcf")


def resolve_path(key: str, value: Any, base: str | Path | None = None) -> Any:
    """The value of scenario key ``key`` with a relative file path in it made absolute.

    Args:
        key: A dotted scenario key (``"trajectory.file"``, ``"controller.kind"``, ...).
        value: Its value; values of other keys, and values that hold no path, come back as is.
        base: The directory a relative path is relative to (a scenario file's directory); the
            working directory when None.

    Returns:
        The value, its path absolute (``~`` expanded). A ``controller.kind`` of the form
        ``"path/to/file.py:Class"`` keeps its ``:Class``.
    """
    if not isinstance(value, str) or not value:
        return value
    root = Path.cwd() if base is None else Path(base)
    if key == "controller.kind":
        if ":" not in value:  # a name: the registry (and importlib.metadata) is not needed
            return value
        from delta_arc.control.registry import split_file_kind

        parts = split_file_kind(value)
        if parts is None:
            return value
        return f"{_absolute(parts[0], root)}:{parts[1]}"
    if key in PATH_KEYS:
        return _absolute(value, root)
    return value


def resolve_paths(values: dict[str, Any], base: str | Path | None = None) -> dict[str, Any]:
    """``{key: value}`` of flat scenario keys with every path made absolute (`resolve_path`)."""
    return {key: resolve_path(key, value, base) for key, value in values.items()}


def _absolute(path: str, root: Path) -> str:
    p = Path(path).expanduser()
    return str(p if p.is_absolute() else (root / p).resolve())


def shipped() -> list[str]:
    """Names of the scenarios shipped with the package."""
    files = resources.files("delta_arc") / "scenarios"
    return sorted(p.name.removesuffix(".toml") for p in files.iterdir() if p.name.endswith(".toml"))


def load(name_or_path: str | Path) -> Scenario:
    """A shipped scenario by name (``"paper"``) or a TOML file by path.

    Raises:
        UnknownNameError: For a name that is neither shipped nor an existing file.
        ConfigError: For a file that is not valid TOML, or not a name or path at all.
        InputFileError: For a file that cannot be read, is not UTF-8 text, or is empty.
    """
    if not isinstance(name_or_path, str | Path) or not str(name_or_path):
        raise ConfigError(
            "scenario", name_or_path, "a shipped scenario name or a path to a .toml file",
            f"shipped: {', '.join(shipped())}",
        )  # fmt: skip
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.is_file():
        if not path.is_file():
            raise ConfigError("scenario", str(path), "an existing .toml file")
        text, name = read_toml_text(path, "scenario"), path.stem
    else:
        if str(name_or_path) not in shipped():
            raise UnknownNameError("scenario", str(name_or_path), shipped())
        name = str(name_or_path)
        shipped_file = resources.files("delta_arc") / "scenarios" / f"{name}.toml"
        text = shipped_file.read_text()
        path = Path(str(shipped_file))  # a shipped scenario's paths are relative to it too
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("scenario", str(name_or_path), f"valid TOML ({exc})") from None
    if not data:
        raise InputFileError(
            path,
            "the scenario file sets nothing (it would run the built-in defaults, not the paper's)",
            "start from delta_arc/scenarios/paper.toml, or load the shipped scenario 'paper'",
        )
    return from_dict(data, name=name, base=path.parent if path.is_file() else None)


def read_toml_text(path: Path, what: str) -> str:
    """The text of a TOML file, or one project error saying why it cannot be read.

    Raises:
        InputFileError: If the file cannot be read or is not UTF-8 text.
    """
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputFileError(
            path,
            f"the {what} is not UTF-8 text (byte {exc.start}: {exc.reason})",
            "give a TOML text file",
        ) from None
    except OSError as exc:
        raise InputFileError(
            path, f"cannot read the {what} ({exc.strerror or exc})", "check the path and its mode"
        ) from None


def parse_override(text: str) -> tuple[str, Any]:
    """``"section.key=value"`` -> (key, parsed value); the value in TOML syntax, else a string.

    Raises:
        ConfigError: If there is no ``=``.
    """
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError("override", text, "section.key=value, e.g. controller.gamma=12.54")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"x = {raw}")["x"]
    except tomllib.TOMLDecodeError:
        value = raw  # bare words: strings without quotes
    return key.strip(), value
