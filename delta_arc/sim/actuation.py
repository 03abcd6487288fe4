"""The actuation stage: the torque the motors apply for the controller's command (``[actuation]``).

Between the controller and the plant, every control tick, in both loops and through the same
compiled kernel `actuate`, after the saturation at ``torque_limit`` (the logged ``tau``):

1. the motor's first-order torque lag at ``bandwidth_hz`` (time constant T = 1 / (2 pi f)):
   over a period of the held command u the torque goes from y to
   ``u + (y - u) exp(-dt / T)``, and the torque held over the period is that curve's mean
   ``u + (y - u) (1 - exp(-dt / T)) T / dt`` (the motor starts at the first command);
2. plus white noise ``torque_noise_std`` (standard normals drawn per block by
   `Actuation.draw` from ``run.seed``, so both loops apply the same numbers).

The result is the logged ``tau_applied``. With both off (the default) it is the command, bit for
bit. Each of the robot's n actuated joints has its own motor with these settings.
"""

from __future__ import annotations

import math

import numpy as np

from delta_arc._jit import kernel
from delta_arc.sim.scenario import ActuationSettings

#: Layout of the parameter array.
ACTUATE_PARAM_FIELDS = ("active", "decay", "mean_factor", "noise_std")


@kernel
def actuate(tau, noise, ap, state, applied):  # pragma: no cover - compiled
    """One tick of the motors: the torque held over the period for the command.

    Args:
        tau: (n,) commanded (saturated) torque [N m].
        noise: (n,) standard normal draws for this tick.
        ap: The parameter array (`ACTUATE_PARAM_FIELDS`).
        state: (n + 1,) the motor torques at the end of the last period [N m] and a started
            flag, updated.
        applied: (n,) out: the torque held over the period [N m].
    """
    n = tau.shape[0]
    if ap[0] == 0.0:  # the ideal motor
        for j in range(n):
            applied[j] = tau[j]
        return
    decay, mean_factor, std = ap[1], ap[2], ap[3]
    lag = decay < 1.0
    started = state[n] != 0.0
    for j in range(n):
        u = tau[j]
        y = u
        if lag:
            if started:
                y0 = state[j]
                y = u + (y0 - u) * mean_factor
                state[j] = u + (y0 - u) * decay
            else:
                state[j] = u
        if std > 0.0:
            y += std * noise[j]
        applied[j] = y
    state[n] = 1.0


class Actuation:
    """The actuation stage of one run: parameters, motor state and the seeded noise.

    Args:
        settings: The ``[actuation]`` section.
        control_dt: The control period [s].
        seed: ``run.seed`` (the noise stream is its own).
        n: Number of actuated joints (motors).
    """

    def __init__(
        self, settings: ActuationSettings, control_dt: float, seed: int, n: int = 3
    ) -> None:
        self.settings = settings
        self.n = int(n)
        self.control_dt = float(control_dt)
        self.seed = int(seed)
        self.limit = settings.torque_limit or math.inf
        if settings.bandwidth_hz > 0:
            x = 2 * math.pi * settings.bandwidth_hz * self.control_dt  # dt / T
            decay, mean_factor = math.exp(-x), -math.expm1(-x) / x
        else:
            decay, mean_factor = 1.0, 1.0
        params = np.array(
            [0.0 if settings.ideal else 1.0, decay, mean_factor, settings.torque_noise_std]
        )
        params.setflags(write=False)
        self.params = params
        self._noise = np.zeros((0, self.n))
        self.reset()

    @property
    def ideal(self) -> bool:
        """Whether the command acts exactly and at once."""
        return self.settings.ideal

    def reset(self) -> None:
        """Restores the motors' initial state and restarts the noise stream."""
        self.state = np.zeros(self.n + 1)
        self._rng = np.random.default_rng([self.seed, 2])

    def draw(self, ticks: int) -> np.ndarray:
        """(ticks, n) standard normal draws for the next ticks (zeros, undrawn, without noise)."""
        if self.settings.torque_noise_std > 0:
            return self._rng.standard_normal((ticks, self.n))
        if self._noise.shape[0] < ticks:
            self._noise = np.zeros((ticks, self.n))
        return self._noise[:ticks]

    def apply(self, tau: np.ndarray, noise: np.ndarray) -> np.ndarray:
        """One tick in Python (the same kernel the compiled loop calls): (n,) applied [N m]."""
        applied = np.empty(self.n)
        actuate(tau, noise, self.params, self.state, applied)
        return applied


__all__ = ["ACTUATE_PARAM_FIELDS", "Actuation", "actuate"]
