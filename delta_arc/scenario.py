"""Scenarios: every setting of a run, from a TOML file shipped with the package or the user's.

A scenario has five sections, each a frozen, validated dataclass: ``[run]``, ``[controller]``,
``[trajectory]``, ``[uncertainty]`` and ``[initial]``. Every value can be overridden with
``section.key=value`` (the value in TOML syntax: ``controller.gamma=12.54``,
``uncertainty.friction_on=false``, ``initial.delta=[0.3, 0.3, 0.3]``). Unknown keys and
ill-typed values are refused with the valid keys listed.

The shipped ``paper`` scenario is section 5.2 exactly: the helix, the paper's gains, uncertainty
bounds 0.8 and gamma from the optimal design for beta = (1, 1, 1) (6.7754, the paper's 6.78).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from delta_arc import _validate as v
from delta_arc.errors import ConfigError, UnknownNameError
from delta_arc.geometry import HOME_DELTA
from delta_arc.uncertainty import StribeckFriction, Uncertainty

PLANTS = ("mujoco", "mujoco-lumped", "ode")
CONTROLLERS = ("arc", "nominal", "pd")
NOMINAL_MODELS = ("pinocchio-lumped", "pinocchio-distributed", "lumped")
LOOPS = ("auto", "compiled", "python", "callback")
ODE_MODELS = ("lumped", "pinocchio-lumped", "pinocchio-distributed")


@dataclass(frozen=True)
class RunSettings:
    """How the simulation runs.

    Attributes:
        duration: Simulated time [s].
        control_rate_hz: Control ticks per second; a whole number of physics steps per tick.
        physics_dt: MuJoCo timestep [s] (ignored by the ``ode`` plant).
        plant: ``"mujoco"`` (distributed masses, the true plant), ``"mujoco-lumped"`` or
            ``"ode"`` (the paper's lumped equations integrated by scipy).
        loop: How the MuJoCo plant is driven: ``"compiled"`` (one compiled kernel per tick; the
            Pinocchio models through their compiled twin), ``"python"`` (the runner's own loop
            over physics steps, calling the controller objects and Pinocchio itself),
            ``"callback"`` (``mujoco.set_mjcb_control``), or ``"auto"`` (default: compiled
            where a kernel covers the controller, else python); see scripts/bench_sim.py.
        ode_rtol: Relative tolerance of the ``ode`` plant's integrator.
        ode_model: The reduced model the ``ode`` plant integrates: ``"lumped"`` (Appendix A in
            closed form), ``"pinocchio-lumped"`` or ``"pinocchio-distributed"`` (the rigid
            counterpart of ``mujoco-lumped`` / ``mujoco``).
        max_joint_speed: Divergence limit on |delta_dot| [rad/s].
        max_loop_closure_error: Divergence limit on the loop-closure error [m].
        max_torque: Divergence limit on a commanded torque |tau_i| [N m] (the paper's stay
            below ~30; a controller sampled too slowly chatters with exploding torques).
        seed: Seed for anything random in the scenario (Monte Carlo draws).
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

    def __post_init__(self) -> None:
        v.positive("run.duration", self.duration)
        v.positive("run.control_rate_hz", self.control_rate_hz)
        v.positive("run.physics_dt", self.physics_dt)
        v.one_of("run.plant", self.plant, PLANTS)
        v.one_of("run.loop", self.loop, LOOPS)
        v.positive("run.ode_rtol", self.ode_rtol)
        v.one_of("run.ode_model", self.ode_model, ODE_MODELS)
        v.positive("run.max_joint_speed", self.max_joint_speed)
        v.positive("run.max_loop_closure_error", self.max_loop_closure_error)
        v.positive("run.max_torque", self.max_torque)

    @property
    def control_dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_rate_hz

    def substeps(self) -> int:
        """Physics steps per control period.

        Raises:
            ConfigError: If the control period is not a whole number of physics steps.
        """
        ratio = self.control_dt / self.physics_dt
        n = round(ratio)
        if n < 1 or abs(ratio - n) > 1e-9 * ratio:
            base = 1.0 / self.physics_dt
            choices = ", ".join(f"{base / k:g}" for k in (1, 2, 4, 5, 10) if base / k >= 1)
            raise ConfigError(
                "run.control_rate_hz",
                self.control_rate_hz,
                f"a rate whose period is a whole number of {self.physics_dt * 1e3:g} ms physics "
                f"steps (the ratio is {ratio:.4g})",
                f"e.g. {choices} Hz, or change run.physics_dt",
            )
        return n


@dataclass(frozen=True)
class ControllerSettings:
    """Which controller and its parameters (see `delta_arc.control.arc` for the readings).

    Attributes:
        kind: ``"arc"`` (C1 + C2 + C3), ``"nominal"`` (C1 + C2) or ``"pd"``.
        nominal_model: The model the controller believes in: ``"pinocchio-lumped"`` (paper's
            masses, derived from the MJCF), ``"pinocchio-distributed"`` (the plant's own
            masses) or ``"lumped"`` (Appendix A in closed form, equal to ``"pinocchio-lumped"``
            to 3e-7: the ``paper`` scenario's choice).
        gamma: Robust gain, or ``"design"`` to take gamma_opt for ``beta``.
        beta: Weights (beta1, beta2, beta3) of the fuzzy performance index.
        design_mode: Omega mode of the design: ``"paper"`` or ``"full"``.
        a, b, d, eps, v1, v2, v3, rho_hat0: The paper's gains (section 5.1).
        leakage_exponent, dead_zone, gamma_form, adaptation_integrator: Readings of the text.
        kp, kd: PD gains of the ``pd`` baseline [N m/rad], [N m s/rad].
        torque_limit: Per-motor torque limit [N m]; 0 for none.
    """

    kind: str = "arc"
    nominal_model: str = "pinocchio-lumped"
    gamma: float | str = "design"
    beta: tuple[float, float, float] = (1.0, 1.0, 1.0)
    design_mode: str = "paper"
    a: float = 5.0
    b: float = 1.0
    d: float = 1.0
    eps: float = 0.01
    v1: float = 2.0
    v2: float = 0.5
    v3: float = 0.1
    rho_hat0: float = 0.02
    leakage_exponent: str = "negative"
    dead_zone: str = "paper"
    gamma_form: str = "paper"
    adaptation_integrator: str = "exact"
    kp: float = 50.0
    kd: float = 2.0
    torque_limit: float = 0.0

    def __post_init__(self) -> None:
        v.one_of("controller.kind", self.kind, CONTROLLERS)
        v.one_of("controller.nominal_model", self.nominal_model, NOMINAL_MODELS)
        if isinstance(self.gamma, str):
            if self.gamma != "design":
                raise ConfigError("controller.gamma", self.gamma, 'a number > 0 or "design"')
        else:
            v.positive("controller.gamma", self.gamma)
        object.__setattr__(
            self, "beta", tuple(float(b) for b in v.vector("controller.beta", self.beta))
        )
        for k, b in enumerate(self.beta):
            v.positive(f"controller.beta[{k}]", b)
        v.one_of("controller.design_mode", self.design_mode, ("paper", "full"))
        v.non_negative("controller.torque_limit", self.torque_limit)


@dataclass(frozen=True)
class TrajectorySettings:
    """The desired path (see `delta_arc.trajectory`).

    Attributes:
        kind: ``"helix"`` (the paper's), ``"pick_and_place"`` or ``"fixed_point"``.
        radius, omega, depth, descent: Helix parameters [m, rad/s, m, m/s].
        pick, place, lift, leg_time, dwell: Pick-and-place parameters [m, m, m, s, s].
        point: Fixed point [m].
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

    def __post_init__(self) -> None:
        v.one_of("trajectory.kind", self.kind, ("helix", "pick_and_place", "fixed_point"))


@dataclass(frozen=True)
class UncertaintySettings:
    """The injected uncertainty (see `delta_arc.uncertainty.Uncertainty` for each field)."""

    dm: float = 0.8
    dfn: float = 0.8
    dfe: float = 0.8
    platform_mass: float = 0.3
    normal_force: float = 15.0
    disturbance: tuple[float, float, float] = (2.0, 4.0, 6.0)
    friction_on: bool = True
    disturbance_on: bool = True
    phase_m: float = 0.0
    phase_n: float = 0.0
    phase_e: float = 0.0
    mu_d: float = 0.1
    mu_s: float = 0.2
    mu_v: float = 2.0
    stribeck_velocity: float = 0.1
    friction_arm: float = 0.04

    def __post_init__(self) -> None:
        self.build()  # validates every field through the Uncertainty it describes

    def build(self) -> Uncertainty:
        """The plant's `Uncertainty` with these values (the field names are the same)."""
        values = dataclasses.asdict(self)
        friction = {f.name: values.pop(f.name) for f in dataclasses.fields(StribeckFriction)}
        return Uncertainty(**values, friction=StribeckFriction(**friction))


@dataclass(frozen=True)
class InitialSettings:
    """The initial state (section 5.1).

    Attributes:
        delta: Joint angles at t0 [rad].
        delta_dot: Joint rates at t0 [rad/s].
    """

    delta: tuple[float, float, float] = (HOME_DELTA,) * 3
    delta_dot: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "delta", tuple(v.vector("initial.delta", self.delta)))
        object.__setattr__(self, "delta_dot", tuple(v.vector("initial.delta_dot", self.delta_dot)))


SECTIONS: dict[str, type] = {
    "run": RunSettings,
    "controller": ControllerSettings,
    "trajectory": TrajectorySettings,
    "uncertainty": UncertaintySettings,
    "initial": InitialSettings,
}


@dataclass(frozen=True)
class Scenario:
    """All settings of one run.

    Attributes:
        name: Scenario name (the shipped file's stem, or the user's file name).
        run, controller, trajectory, uncertainty, initial: The sections.
    """

    name: str = "custom"
    run: RunSettings = field(default_factory=RunSettings)
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    trajectory: TrajectorySettings = field(default_factory=TrajectorySettings)
    uncertainty: UncertaintySettings = field(default_factory=UncertaintySettings)
    initial: InitialSettings = field(default_factory=InitialSettings)

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (TOML/JSON-ready) of every section."""
        out: dict[str, Any] = {"name": self.name}
        for section in SECTIONS:
            values = dataclasses.asdict(getattr(self, section))
            out[section] = {k: list(x) if isinstance(x, tuple) else x for k, x in values.items()}
        return out

    def with_overrides(self, overrides: dict[str, Any]) -> Scenario:
        """A copy with ``{"section.key": value}`` applied (values already parsed).

        Raises:
            UnknownNameError: For an unknown section or key (lists the valid ones).
            ConfigError: For a value of the wrong type or out of range.
        """
        sections = {name: dataclasses.asdict(getattr(self, name)) for name in SECTIONS}
        for key, value in overrides.items():
            section, _, name = key.partition(".")
            _check_key(section, name)
            sections[section][name] = _coerce(key, value, sections[section][name])
        return _build(self.name, sections)

    def flat(self) -> dict[str, Any]:
        """``{"section.key": value}`` for every setting."""
        return {
            f"{section}.{k}": x
            for section, values in self.to_dict().items()
            if isinstance(values, dict)
            for k, x in values.items()
        }


def valid_keys() -> list[str]:
    """Every ``section.key`` a scenario accepts."""
    return [f"{s}.{f.name}" for s, cls in SECTIONS.items() for f in dataclasses.fields(cls)]


def _check_key(section: str, name: str) -> None:
    if section not in SECTIONS:
        raise UnknownNameError("scenario section", section, list(SECTIONS))
    names = [f.name for f in dataclasses.fields(SECTIONS[section])]
    if name not in names:
        raise UnknownNameError(
            "scenario key", f"{section}.{name}", [f"{section}.{n}" for n in names]
        )


def _coerce(key: str, value: Any, default: Any) -> Any:
    """Checks ``value`` against the type of the field's default; ints are accepted as floats."""
    if key == "controller.gamma":
        if isinstance(value, str) or (
            isinstance(value, int | float) and not isinstance(value, bool)
        ):
            return float(value) if not isinstance(value, str) else value
        raise ConfigError(key, value, 'a number or "design"')
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(key, value, "true or false")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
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
        if not isinstance(value, list | tuple) or len(value) != len(default):
            raise ConfigError(key, value, f"a list of {len(default)} numbers")
        if not all(isinstance(x, int | float) and not isinstance(x, bool) for x in value):
            raise ConfigError(key, value, f"a list of {len(default)} numbers")
        return tuple(float(x) for x in value)
    raise ConfigError(key, value, f"a value like {default!r}")


def _build(name: str, sections: dict[str, dict[str, Any]]) -> Scenario:
    built = {s: SECTIONS[s](**values) for s, values in sections.items()}
    return Scenario(name=name, **built)


def from_dict(data: dict[str, Any], name: str = "custom") -> Scenario:
    """A scenario from a nested dict (a parsed TOML file); missing values take the defaults.

    Raises:
        UnknownNameError: For an unknown section or key.
        ConfigError: For an ill-typed value.
    """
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
    return dataclasses.replace(defaults, name=name).with_overrides(overrides)


def shipped() -> list[str]:
    """Names of the scenarios shipped with the package."""
    files = resources.files("delta_arc") / "scenarios"
    return sorted(p.name.removesuffix(".toml") for p in files.iterdir() if p.name.endswith(".toml"))


def load(name_or_path: str | Path) -> Scenario:
    """A shipped scenario by name (``"paper"``) or a TOML file by path.

    Raises:
        UnknownNameError: For a name that is neither shipped nor an existing file.
        ConfigError: For a file that is not valid TOML.
    """
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.is_file():
        if not path.is_file():
            raise ConfigError("scenario", str(path), "an existing .toml file")
        text, name = path.read_text(), path.stem
    else:
        if str(name_or_path) not in shipped():
            raise UnknownNameError("scenario", str(name_or_path), shipped())
        name = str(name_or_path)
        text = (resources.files("delta_arc") / "scenarios" / f"{name}.toml").read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("scenario", str(name_or_path), f"valid TOML ({exc})") from None
    return from_dict(data, name=name)


def parse_override(text: str) -> tuple[str, Any]:
    """``"section.key=value"`` -> (key, parsed value); the value in TOML syntax, else a string.

    Raises:
        ConfigError: If there is no ``=``.
    """
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError("--set", text, "section.key=value, e.g. controller.gamma=12.54")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"x = {raw}")["x"]
    except tomllib.TOMLDecodeError:
        value = raw  # bare words: strings without quotes
    return key.strip(), value
