"""A plain PD with gravity compensation: the simplest baseline."""

from __future__ import annotations

import numpy as np

from delta_arc._jit import kernel
from delta_arc.control.base import KernelController, observation
from delta_arc.control.parameters import PDParameters
from delta_arc.dynamics.nominal import NominalModel
from delta_arc.errors import ConfigError


@kernel
def pd_step(obs, mass, cor, grav, prm, state, dt, tau, signals):  # pragma: no cover - compiled
    """Tau = G - kp r - kd r_dot."""
    n = tau.shape[0]
    _, q, q_dot, q_d, q_d_dot, _ = observation(obs, n)
    for k in range(n):
        tau[k] = grav[k] - prm[0] * (q[k] - q_d[k]) - prm[1] * (q_dot[k] - q_d_dot[k])


class PDGravity(KernelController):
    """tau = G(delta) - Kp r - Kd r_dot.

    Args:
        model: Nominal model for the gravity term.
        kp: Proportional gain [N m/rad].
        kd: Derivative gain [N m s/rad].
    """

    name = "pd"
    Parameters = PDParameters
    kernel = pd_step

    def __init__(self, model: NominalModel, kp: float = 50.0, kd: float = 2.0) -> None:
        if not isinstance(model, NominalModel):
            raise ConfigError("PDGravity(model)", model, "a NominalModel")
        super().__init__(model)
        self.params = PDParameters(kp, kd)
        self.kp, self.kd = self.params.kp, self.params.kd
        self.reset()

    def kernel_params(self) -> np.ndarray:
        """[kp, kd]."""
        return np.array([self.kp, self.kd])
