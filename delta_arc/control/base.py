"""The controller interface: ``reset()`` and ``step(observation, dt) -> torque``.

Controllers never touch MuJoCo or a clock: the runner hands them the time, the measured state and
the reference, and the control period ``dt`` they hold the torque over.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from delta_arc import _validate as v


class Observation(NamedTuple):
    """What a controller sees at a tick.

    Attributes:
        t: Time [s].
        delta: (3,) measured joint angles [rad].
        delta_dot: (3,) measured joint rates [rad/s].
        delta_d: (3,) desired angles [rad].
        delta_d_dot: (3,) desired rates [rad/s].
        delta_d_ddot: (3,) desired accelerations [rad/s^2].
    """

    t: float
    delta: np.ndarray
    delta_dot: np.ndarray
    delta_d: np.ndarray
    delta_d_dot: np.ndarray
    delta_d_ddot: np.ndarray


class Controller(ABC):
    """Base class: computes a torque per tick; applies the optional torque limit in one place.

    Args:
        torque_limit: Per-motor limit |tau_i| <= limit [N m]; ``None`` (default) for none.

    Attributes:
        rho_hat: The adaptive estimate used in the last torque (nan when not adaptive).
        gamma_bound: The uncertainty bound Gamma used in the last torque (nan when unused).
    """

    name = "controller"

    def __init__(self, torque_limit: float | None = None) -> None:
        if torque_limit is not None:
            torque_limit = v.positive("controller.torque_limit", torque_limit)
        self.torque_limit = torque_limit
        self.rho_hat = math.nan
        self.gamma_bound = math.nan

    def reset(self) -> None:
        """Restores the initial internal state (adaptive estimates, ...)."""
        self.rho_hat = math.nan
        self.gamma_bound = math.nan

    def step(self, observation: Observation, dt: float) -> np.ndarray:
        """The torque to hold over the next control period.

        Args:
            observation: State and reference at this tick.
            dt: The control period the torque is held for [s].

        Returns:
            (3,) motor torques [N m], limited to ``torque_limit`` when set.
        """
        tau = self.compute(observation, dt)
        if self.torque_limit is not None:
            tau = np.clip(tau, -self.torque_limit, self.torque_limit)
        return tau

    @abstractmethod
    def compute(self, observation: Observation, dt: float) -> np.ndarray:
        """The unlimited torque (see `step`)."""
