"""A plain PD with gravity compensation: the simplest baseline."""

from __future__ import annotations

import numpy as np

from delta_arc import _validate as v
from delta_arc.control.base import Controller, Observation
from delta_arc.nominal import NominalModel


class PDGravity(Controller):
    """tau = G(delta) - Kp r - Kd r_dot.

    Args:
        model: Nominal model for the gravity term.
        kp: Proportional gain [N m/rad].
        kd: Derivative gain [N m s/rad].
        torque_limit: Optional per-motor limit [N m].
    """

    name = "pd"

    def __init__(
        self,
        model: NominalModel,
        kp: float = 50.0,
        kd: float = 2.0,
        torque_limit: float | None = None,
    ) -> None:
        super().__init__(torque_limit)
        self.model = model
        self.kp = v.non_negative("controller.kp", kp)
        self.kd = v.non_negative("controller.kd", kd)

    def compute(self, observation: Observation, dt: float) -> np.ndarray:
        """See `Controller.compute`."""
        o = observation
        r = o.delta - o.delta_d
        r_dot = o.delta_dot - o.delta_d_dot
        return self.model.gravity(o.delta) - self.kp * r - self.kd * r_dot
