"""The environment's controller: an action held over the ticks of a step, alone or on a base law.

The action lives in the first ``n`` entries of the controller's state array, where the
environment writes it before each step; the compiled loop's kernel reads it there at every tick
of the step (a zero-order hold at the control rate, then the actuation stage as for any
controller). ``"torque"`` commands the action; ``"residual"`` adds it to the torque of a base
controller, whose own kernel runs on the rest of the state array, unchanged.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from delta_arc._jit import compose, kernel
from delta_arc.control import CompiledController, Controller, KernelController, Observation
from delta_arc.errors import ConfigError

ACTIONS = ("torque", "residual")


@kernel
def held_torque_step(obs, mass, cor, grav, params, state, dt, tau, signals):  # pragma: no cover
    """The torque is the held action: ``tau = state[:n]``."""
    for j in range(tau.shape[0]):
        tau[j] = state[j]


@functools.cache
def residual_step(base_step: Any) -> Any:
    """A step that runs ``base_step`` on ``state[n:]`` and adds the held action ``state[:n]``.

    Composed (`delta_arc._jit.compose`): a closure over a kernel would miss numba's disk cache
    in every process, and add an entry to it each time.
    """

    def step(obs, mass, cor, grav, params, state, dt, tau, signals):  # pragma: no cover
        n = tau.shape[0]
        base_step(obs, mass, cor, grav, params, state[n:], dt, tau, signals)
        for j in range(n):
            tau[j] += state[j]

    return compose(step)


class HeldAction(KernelController):
    """A held action as the torque, or added to a compiled base controller's torque.

    Args:
        n_actuated: Number of actuated joints (the action's size).
        base: The base controller for a residual action (its nominal model is used); None for
            the torque itself.

    Raises:
        ConfigError: For a base controller without a compiled form (use `PythonResidual`).
    """

    name = "held_action"

    def __init__(self, n_actuated: int, base: Controller | None = None) -> None:
        if base is not None:  # the base law's signals (ARC's rho_hat, Gamma) are logged as its
            self.signals = tuple(base.signals)  # type: ignore[misc]
        self._n, self.base = int(n_actuated), base
        super().__init__(base.model if base is not None else None)
        if base is not None:
            self.info = {**base.info, "base_controller": base.name}
        self.reset()

    @property
    def n_actuated(self) -> int:
        """The action's size: the plant's actuated joints."""
        return self._n

    def compiled(self) -> CompiledController:
        """The held-torque kernel, or the residual kernel over the base's compiled form."""
        action = np.zeros(self._n)
        if self.base is None:
            return CompiledController(held_torque_step, np.zeros(1), action, owner=self)
        form = self.base.compiled()
        if form is None:
            raise ConfigError("base controller", self.base.name, "one with a compiled form")
        return CompiledController(
            residual_step(form.step), form.params, np.concatenate([action, form.state]), owner=self
        )

    def hold(self, state: np.ndarray, action: np.ndarray) -> None:
        """Writes the action into the live state array the next ticks read."""
        state[: self._n] = action


class PythonResidual(Controller):
    """A held action added to a Python base controller's torque (the Python loop's residual).

    Args:
        base: The base controller.
    """

    name = "python_residual"

    def __init__(self, base: Controller) -> None:
        self.signals = tuple(base.signals)  # type: ignore[misc]
        super().__init__(base.model)
        self.base = base
        self.info = {**base.info, "base_controller": base.name}
        self.action = np.zeros(0)

    def reset(self) -> None:
        """Resets the base controller; the held action becomes zero."""
        super().reset()
        self.base.reset()
        self.action = np.zeros(0)

    def compute(self, observation: Observation, dt: float) -> np.ndarray:
        """The base's torque plus the held action."""
        tau = self.base.step(observation, dt)
        self.signal_values = self.base.signal_values.copy()
        return tau + self.action if self.action.size else tau

    def hold(self, state: Any, action: np.ndarray) -> None:
        """Holds the action from the next tick on (``state`` is unused)."""
        self.action = np.array(action, dtype=float)


def held_controller(action: str, n_actuated: int, base: Controller | None) -> Any:
    """The controller for an action kind: `HeldAction` or, for a Python base, `PythonResidual`."""
    if action == "torque":
        return HeldAction(n_actuated)
    if base is None:
        raise ConfigError("base_controller", None, "a controller for a residual action")
    if base.compiled() is not None:
        return HeldAction(n_actuated, base)
    return PythonResidual(base)


__all__ = ["ACTIONS", "HeldAction", "PythonResidual", "held_controller"]
