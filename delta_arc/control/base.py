"""The controller protocol: what the runner hands a controller each tick and what it expects back.

Two ways to write a controller, both run by the same fixed-rate loop with the same metrics,
divergence detection, recordings, videos and sweeps:

- **In Python**: subclass `Controller`, implement `Controller.compute` (and `Controller.reset`
  when it has state). The run uses the Python loop.
- **Compiled**: subclass `KernelController` and give it a numba-compiled ``step`` (the class
  attribute `KernelController.kernel`) with the signature ::

      step(obs, mass, coriolis, gravity, params, state, dt, tau, signals) -> None

  With n the robot's number of actuated joints (``n = tau.shape[0]``): ``obs`` is the
  (1 + 5 n,) observation array (`OBS_FIELDS`: t, delta, delta_dot, delta_d, delta_d_dot,
  delta_d_ddot, each vector n long), ``mass`` (n, n), ``coriolis`` (n, n) and ``gravity`` (n,)
  the nominal model's terms at the measured state, ``params`` the controller's read-only float64
  array (`KernelController.kernel_params`), ``state`` its float64 state (kept from tick to tick;
  `KernelController.initial_state`), ``dt`` the control period [s]; the step writes the torque
  into ``tau`` (n,) [N m] and may write ``signals``: one value per name of the class's
  `Controller.signals` (nan on entry; the log records them under those names, e.g. ARC's
  ``rho_hat`` and ``gamma_bound``). Kernels read the observation through `observation`
  (``t, q, q_dot, q_d, q_d_dot, q_d_ddot = observation(obs, n)``, views of ``obs``), never by
  literal offsets. The compiled loop calls the kernel directly, with no Python in between; the
  Python loop calls the same kernel through `KernelController.compute`, so both loops give the
  same torques. The built-in `ARC`, `NominalControl` and `PDGravity` are written exactly this
  way, and run on any robot.

Controllers never touch MuJoCo or a clock: the runner hands them the time, the measured state and
the reference, and the period ``dt`` they hold the torque over. Saturation and motor dynamics
belong to the actuation stage of the loop, not to a controller.

Parameters a scenario can set are declared by the class attribute ``Parameters``: a frozen
dataclass whose fields (with defaults) are the keys of the scenario's ``[controller]`` table for
this kind; the runner builds the controller with `Controller.from_parameters`.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple

import numpy as np

from delta_arc import _validate as v
from delta_arc._jit import kernel
from delta_arc.errors import ConfigError, ShapeError

if TYPE_CHECKING:
    from delta_arc.dynamics.nominal import NominalModel
    from delta_arc.dynamics.uncertainty import Uncertainty

#: Layout of the compiled observation array: the time, then five vectors of n (`obs_offset`).
OBS_FIELDS = ("t", "delta", "delta_dot", "delta_d", "delta_d_dot", "delta_d_ddot")
#: Field numbers of `OBS_FIELDS`, for `obs_offset`.
OBS_T, OBS_Q, OBS_Q_DOT, OBS_Q_D, OBS_Q_D_DOT, OBS_Q_D_DDOT = range(6)


@kernel
def obs_size(n):  # pragma: no cover - compiled
    """Length of the observation array for n actuated joints."""
    return 1 + 5 * n


@kernel
def obs_offset(field, n):  # pragma: no cover - compiled
    """Where field number ``field`` (``OBS_*``) starts in the observation of n joints."""
    return 0 if field == OBS_T else 1 + (field - 1) * n


@kernel
def observation(obs, n):  # pragma: no cover - compiled
    """``(t, q, q_dot, q_d, q_d_dot, q_d_ddot)`` of an observation of n joints (views)."""
    q, qd = obs_offset(OBS_Q, n), obs_offset(OBS_Q_DOT, n)
    qr, qrd, qrdd = obs_offset(OBS_Q_D, n), obs_offset(OBS_Q_D_DOT, n), obs_offset(OBS_Q_D_DDOT, n)
    return (
        obs[0], obs[q : q + n], obs[qd : qd + n], obs[qr : qr + n], obs[qrd : qrd + n],
        obs[qrdd : qrdd + n],
    )  # fmt: skip


class Observation(NamedTuple):
    """What a controller sees at a tick.

    Attributes:
        t: Time [s].
        delta: (n,) measured actuated joint positions [rad].
        delta_dot: (n,) measured rates [rad/s].
        delta_d: (n,) desired positions [rad].
        delta_d_dot: (n,) desired rates [rad/s].
        delta_d_ddot: (n,) desired accelerations [rad/s^2].
    """

    t: float
    delta: np.ndarray
    delta_dot: np.ndarray
    delta_d: np.ndarray
    delta_d_dot: np.ndarray
    delta_d_ddot: np.ndarray

    @property
    def n(self) -> int:
        """Number of actuated joints."""
        return int(np.size(self.delta))

    def as_array(self) -> np.ndarray:
        """The (1 + 5 n,) observation array of the compiled protocol (`OBS_FIELDS`).

        Raises:
            ShapeError: For a vector field not of shape (n,).
        """
        n = self.n
        out = np.empty(obs_size(n))
        out[0] = float(self.t)
        for k, (name, x) in enumerate(zip(self._fields[1:], self[1:], strict=True)):
            arr = np.asarray(x, dtype=float)
            if arr.shape != (n,):
                raise ShapeError(f"observation.{name}", arr.shape, (n,))
            start = 1 + k * n
            out[start : start + n] = arr
        return out


@dataclass(frozen=True)
class BuildContext:
    """What a controller may need to build itself from a scenario.

    Attributes:
        model: The nominal model (M, C, G) it believes in.
        uncertainty: The nominal uncertainty (friction law, disturbance Fe_bar; bounds zero).
        control_dt: The control period [s].
    """

    model: NominalModel
    uncertainty: Uncertainty
    control_dt: float


@dataclass(frozen=True)
class NoParameters:
    """A controller without scenario parameters."""


class Controller(ABC):
    """Base class of every controller (see the module docstring).

    Args:
        model: The nominal model the controller believes in (may be ``None`` if unused).

    Class attributes:
        signals: Names of the values the controller reports each tick besides its torque (the
            log records each under its name; ARC: ``("rho_hat", "gamma_bound")``). None here.

    Attributes:
        signal_values: (len(signals),) the values reported with the last torque (nan before).
        info: Extra run metadata (e.g. where a gain came from), merged into the run's summary.
    """

    name: ClassVar[str] = "controller"
    Parameters: ClassVar[type] = NoParameters
    signals: ClassVar[tuple[str, ...]] = ()

    def __init__(self, model: NominalModel | None = None) -> None:
        from delta_arc.dynamics.nominal import NominalModel

        if model is not None and not isinstance(model, NominalModel):
            raise ConfigError(
                f"{type(self).__name__}(model)", model, "a NominalModel (e.g. LumpedNominal())"
            )
        self.model = model
        self.signal_values = np.full(len(self.signals), math.nan)
        self.info: dict[str, Any] = {}

    @classmethod
    def from_parameters(cls, params: Any, context: BuildContext) -> Controller:
        """Builds the controller from its validated ``Parameters`` and the run's context.

        The default passes the model and every parameter field as keyword arguments.
        """
        fields = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
        return cls(context.model, **fields)  # type: ignore[call-arg]

    @property
    def n_actuated(self) -> int | None:
        """The number of joints it controls: its model's (None without a model)."""
        return None if self.model is None else model_size(self.model)

    def reset(self) -> None:
        """Restores the initial internal state (adaptive estimates, ...)."""
        self.signal_values = np.full(len(self.signals), math.nan)

    def step(self, observation: Observation, dt: float) -> np.ndarray:
        """The torque to hold over the next control period.

        Args:
            observation: State and reference at this tick.
            dt: The control period the torque is held for [s], > 0.

        Returns:
            (n,) motor torques [N m] (possibly non-finite: the runner reports that as a
            divergence).

        Raises:
            ConfigError: For ``dt`` not > 0.
            ShapeError: If `compute` returns anything but one number per joint.
        """
        v.positive("dt", dt)
        tau = np.asarray(self.compute(observation, float(dt)), dtype=float)
        n = observation.n
        if tau.shape != (n,):
            raise ShapeError(f"{type(self).__name__}.compute() result", tau.shape, (n,))
        return tau

    @abstractmethod
    def compute(self, observation: Observation, dt: float) -> np.ndarray:
        """The torque (see `step`), (n,) [N m]."""

    def compiled(self) -> CompiledController | None:
        """This controller's compiled form, or ``None`` (then runs use the Python loop)."""
        return None


@dataclass(frozen=True)
class CompiledController:
    """A controller's compiled form (see the module docstring for ``step``'s signature).

    Attributes:
        step: The numba-compiled step.
        params: (n,) float64 parameters, read-only.
        state: (m,) float64 initial state (copied for each run).
        owner: The Python controller it belongs to (its state is synced back after a run).
    """

    step: Any
    params: np.ndarray
    state: np.ndarray
    owner: Any = None

    def __post_init__(self) -> None:
        from delta_arc._jit import is_compiled

        if not is_compiled(self.step):
            raise ConfigError(
                "CompiledController.step", self.step, "a numba-compiled function (@numba.njit)"
            )
        for name in ("params", "state"):
            arr = np.array(getattr(self, name), dtype=np.float64).ravel()
            arr = arr if arr.size else np.zeros(1)  # numba wants a typed, non-empty array
            if name == "params":
                arr.setflags(write=False)
            object.__setattr__(self, name, arr)


class KernelController(Controller):
    """A controller whose arithmetic is one numba-compiled ``step`` (see the module docstring).

    Subclasses set the class attribute `kernel` and override `kernel_params` (and
    `initial_state` when the step keeps state). `compute` evaluates the nominal model and runs
    the kernel, so the Python loop and the compiled loop execute the same code.
    """

    kernel: ClassVar[Any] = None

    def __init__(self, model: NominalModel | None = None) -> None:
        super().__init__(model)
        self._signals = np.full(max(1, len(self.signals)), math.nan)
        self._tau = np.empty(3)
        self._state = np.zeros(1)

    def kernel_params(self) -> np.ndarray:
        """The kernel's float64 parameter array (default: empty)."""
        return np.zeros(0)

    def initial_state(self) -> np.ndarray:
        """The kernel's state at t0 (default: empty)."""
        return np.zeros(0)

    def reset(self) -> None:
        """Restores the kernel's initial state."""
        super().reset()
        self._form = self.compiled()
        self._state = self._form.state.copy()

    def compiled(self) -> CompiledController:
        """`kernel` with `kernel_params` and `initial_state`.

        Raises:
            ConfigError: If the class sets no compiled `kernel`.
        """
        return CompiledController(
            type(self).kernel, self.kernel_params(), self.initial_state(), owner=self
        )

    def sync_state(self, state: np.ndarray, signals: np.ndarray) -> None:
        """Takes over the state a compiled run left (called by the runner after the run).

        Args:
            state: The kernel's state array.
            signals: (len(signals),) the values reported with the last torque.
        """
        self._state = np.array(state, dtype=float)
        self.signal_values = np.array(signals[: len(self.signals)], dtype=float)

    def compute(self, observation: Observation, dt: float) -> np.ndarray:
        """The nominal terms at the measured state, then the kernel (see the module docstring).

        Raises:
            ConfigurationOutsideWorkspace: If the nominal model cannot be evaluated there.
        """
        if not hasattr(self, "_form"):
            self.reset()
        obs = observation.as_array()
        n = observation.n
        if self._tau.shape != (n,):
            self._tau = np.empty(n)
        if self.model is not None:
            terms = self.model.terms(observation.delta, observation.delta_dot)
            mass, cor, grav = terms.mass_matrix, terms.coriolis, terms.gravity
        else:
            mass, cor, grav = np.zeros((n, n)), np.zeros((n, n)), np.zeros(n)
        self._signals[:] = math.nan
        self._form.step(  # `compiled`'s step: the class's kernel, or one composed per instance
            obs,
            np.ascontiguousarray(mass, dtype=float),
            np.ascontiguousarray(cor, dtype=float),
            np.ascontiguousarray(grav, dtype=float),
            self._form.params,
            self._state,
            float(dt),
            self._tau,
            self._signals,
        )
        self.signal_values = self._signals[: len(self.signals)].copy()
        return self._tau.copy()


def model_size(model: Any) -> int:
    """The number of actuated joints a nominal model describes (3 for the Delta's models)."""
    size = getattr(model, "n_actuated", None)
    return int(size) if size is not None else 3
