"""The plant protocol: what the runner asks of any physics engine, and the plant's compiled form.

dm_control's ``control.Physics`` is the model: one protocol (reset, step, time, state, set
control, a divergence check) that every engine implements, so the runner never asks which engine
it holds. The runner owns the clock: it derives the physics steps per control period from the
plant's `Plant.physics_dt` (`steps_per_period`) and calls `Plant.set_control` then
`Plant.step` once per period.

A plant that can run inside the compiled loop hands it a `CompiledPlant`: its kernels and the
arrays they work on (for MuJoCo: views of ``MjData`` and ``MjModel`` and their raw addresses, so
the kernels call ``mj_step`` themselves). The runner composes them with the controller's and
the nominal model's compiled forms into one block kernel (`delta_arc.sim.compiled_loop`),
exactly as it composes those. A plant without one (the ``ode`` plant integrates with scipy)
runs in the Python loop, through the same protocol.

Every plant writes the same per-tick log fields (`LOG_FIELDS`, in this order in a log row):
the end-effector position, the loop-closure error, and the uncertainty's signals at the tick
(payload mass, friction normal force, disturbance on each actuated joint).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from delta_arc import status
from delta_arc._jit import kernel
from delta_arc.dynamics.plants import whole_steps
from delta_arc.errors import ConfigError

# --- divergence ----------------------------------------------------------------------------------

#: `Plant.check_divergence` codes, in the plant's range of `delta_arc.status`.
STATUS_NONFINITE = status.PLANT.start  # qpos or qvel not finite
STATUS_SPEED = status.PLANT.start + 1  # an actuated joint's speed past the limit; value = speed
STATUS_CLOSURE = status.PLANT.start + 2  # the loop-closure error past the limit; value = error

#: Layout of the limits array a divergence check takes.
LIMIT_FIELDS = ("max_joint_speed", "max_loop_closure_error")
LIMIT_SPEED, LIMIT_CLOSURE = 0, 1


def limits_array(max_joint_speed: float, max_loop_closure_error: float) -> np.ndarray:
    """The (2,) `LIMIT_FIELDS` array (read-only)."""
    arr = np.array([max_joint_speed, max_loop_closure_error], dtype=float)
    arr.setflags(write=False)
    return arr


def divergence_reason(code: int, value: float, limits: np.ndarray) -> str:
    """The one-line reason for a non-zero `Plant.check_divergence` code."""
    if code == STATUS_NONFINITE:
        return "non-finite state"
    if code == STATUS_SPEED:
        return f"joint speed {value:.3g} rad/s > run.max_joint_speed={limits[LIMIT_SPEED]:g}"
    if code == STATUS_CLOSURE:
        return (
            f"loop-closure error {value:.3g} m > "
            f"run.max_loop_closure_error={limits[LIMIT_CLOSURE]:g}"
        )
    return f"plant status {code}"


# --- the log fields every plant writes -----------------------------------------------------------

#: The plant's part of a log row: (name, width); ``"n"`` is the number of actuated joints.
LOG_FIELDS = (
    ("platform_pos", 3),  # the end effector in the base frame [m]
    ("loop_closure_error", 1),  # the largest loop-closure gap [m]
    ("platform_mass", 1),  # the payload mass in the plant [kg]
    ("normal_force", 1),  # the friction normal force [N]
    ("disturbance", "n"),  # the disturbance on each actuated joint [N m]
)
#: Offsets of the fields in the plant's part of a row (the disturbance is last: width n).
LOG_END_EFFECTOR, LOG_CLOSURE, LOG_PAYLOAD, LOG_NORMAL_FORCE, LOG_DISTURBANCE = 0, 3, 4, 5, 6


@kernel
def log_width(n):  # pragma: no cover - compiled
    """Width of the plant's part of a row for ``n`` actuated joints."""
    return LOG_DISTURBANCE + n


def log_layout(n: int) -> dict[str, tuple[int, int]]:
    """``name -> (start, stop)`` of `LOG_FIELDS` in the plant's part of a row."""
    out, start = {}, 0
    for name, width in LOG_FIELDS:
        w = n if width == "n" else int(width)
        out[name] = (start, start + w)
        start += w
    return out


# --- the compiled form ---------------------------------------------------------------------------


@dataclass(frozen=True)
class CompiledPlant:
    """A plant's compiled form: its kernels and what they work on.

    Every kernel takes ``(arrays, ints, floats, ...)`` first: ``arrays`` a tuple of the arrays
    the plant's kernels share (the plant's own layout), ``ints`` and ``floats`` its parameters.

    Attributes:
        observe: ``observe(arrays, ints, floats, q, q_dot)``: the actuated joints' true positions
            and rates into ``q``, ``q_dot`` (n,).
        set_control: ``set_control(arrays, ints, floats, tau)``: holds the (n,) torque.
        step: ``step(arrays, ints, floats, n_steps)``: advances ``n_steps`` physics steps.
        check: ``check(arrays, ints, floats, limits, out) -> status``: the divergence check of
            `Plant.check_divergence` (the value in ``out[0]``).
        record: ``record(arrays, ints, floats, t, part)``: the `LOG_FIELDS` at tick time ``t``
            into ``part`` (`log_width` wide).
        configuration: ``configuration(arrays, ints, floats, qpos)``: the (nq,) configuration
            logged for 3-D views.
        arrays: The tuple of arrays.
        ints: (k,) int64 parameters.
        floats: (m,) float64 parameters.
    """

    observe: Any
    set_control: Any
    step: Any
    check: Any
    record: Any
    configuration: Any
    arrays: tuple
    ints: np.ndarray
    floats: np.ndarray

    def __post_init__(self) -> None:
        from delta_arc._jit import is_compiled

        for name in ("observe", "set_control", "step", "check", "record", "configuration"):
            if not is_compiled(getattr(self, name)):
                raise ConfigError(
                    f"CompiledPlant.{name}", getattr(self, name), "a numba-compiled function"
                )

    @property
    def kernels(self) -> tuple:
        """The six kernels, in the order the compiled loop composes them."""
        return (
            self.observe, self.set_control, self.step, self.check, self.record,
            self.configuration,
        )  # fmt: skip


# --- the protocol --------------------------------------------------------------------------------


class Plant(ABC):
    """The true plant a run drives (see the module docstring).

    Attributes:
        uncertainty: The uncertainty the plant applies (`delta_arc.dynamics.uncertainty`).
    """

    uncertainty: Any

    @property
    @abstractmethod
    def n_actuated(self) -> int:
        """Number of actuated joints (the size of ``q``, ``q_dot`` and the control)."""

    @property
    @abstractmethod
    def time(self) -> float:
        """Simulated time [s]."""

    @property
    @abstractmethod
    def physics_dt(self) -> float:
        """Duration of one `step` [s]."""

    @property
    @abstractmethod
    def nq(self) -> int:
        """Width of the configuration `qpos` returns (the log's ``qpos`` channel)."""

    @abstractmethod
    def reset(self, q=None, q_dot=None, time: float = 0.0) -> None:
        """Time, state and control back to a start.

        The actuated joints go to ``q`` [rad or m] with rates ``q_dot`` (zero when omitted), or
        the plant takes its own rest state for ``q=None``.
        """

    @property
    @abstractmethod
    def q(self) -> np.ndarray:
        """(n,) actuated joint positions (a copy)."""

    @property
    @abstractmethod
    def q_dot(self) -> np.ndarray:
        """(n,) actuated joint rates (a copy)."""

    @abstractmethod
    def set_control(self, tau) -> None:
        """Holds the (n,) actuator torques [N m] until the next call."""

    @abstractmethod
    def step(self, n_steps: int = 1) -> None:
        """Advances ``n_steps`` physics steps with the held control and the uncertainty."""

    @abstractmethod
    def check_divergence(self, limits: np.ndarray) -> tuple[int, float]:
        """Whether the state is sound: ``(code, value)``.

        The code is 0 while it is, else a ``STATUS_*`` code of this module with the offending
        value (`divergence_reason` words it).

        Args:
            limits: The `LIMIT_FIELDS` array (`limits_array`).
        """

    @abstractmethod
    def record(self, t: float, part: np.ndarray) -> None:
        """Writes the `LOG_FIELDS` of the current state, at tick time ``t``, into ``part``."""

    @abstractmethod
    def qpos(self) -> np.ndarray:
        """(nq,) the configuration logged for 3-D views (MuJoCo's qpos of the robot)."""

    def compiled(self) -> CompiledPlant | None:
        """This plant's compiled form, or ``None`` (then runs use the Python loop)."""
        return None

    def warnings(self) -> dict[str, int]:
        """The engine's warnings so far: name -> count (empty when none)."""
        return {}

    @property
    def info(self) -> dict[str, Any]:
        """Run metadata about the plant (merged into the run's ``meta``)."""
        return {}

    def steps_per_period(self, control_dt: float) -> int:
        """Physics steps per control period of ``control_dt`` seconds (`whole_steps`).

        Raises:
            ConfigError: If the period is not a whole number of physics steps.
        """
        return whole_steps(control_dt, self.physics_dt)


def is_finite(*arrays: np.ndarray) -> bool:
    """Whether every element is finite (a sum is non-finite if any element is)."""
    return math.isfinite(sum(float(a.sum()) for a in arrays))


__all__ = [
    "LIMIT_FIELDS",
    "LOG_FIELDS",
    "STATUS_CLOSURE",
    "STATUS_NONFINITE",
    "STATUS_SPEED",
    "CompiledPlant",
    "Plant",
    "divergence_reason",
    "limits_array",
    "log_layout",
    "log_width",
    "whole_steps",
]
