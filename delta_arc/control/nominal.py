"""The nominal controller C1 + C2 (the paper's figure 9 comparison): no robust term C3."""

from __future__ import annotations

import numpy as np

from delta_arc.control.arc import ARC, ARCParameters
from delta_arc.control.base import Observation
from delta_arc.nominal import NominalModel
from delta_arc.uncertainty import Uncertainty


class NominalControl(ARC):
    """tau = C1 + C2: nominal model compensation plus PD on the error, nothing for uncertainty.

    Args:
        model: The nominal model (M, C, G).
        params: Gains A, B, D (the rest of ARCParameters is unused).
        uncertainty: Nominal parts of friction and disturbance that C1 cancels.
        torque_limit: Optional per-motor limit [N m].
    """

    name = "nominal"

    def __init__(
        self,
        model: NominalModel,
        params: ARCParameters | None = None,
        uncertainty: Uncertainty | None = None,
        torque_limit: float | None = None,
    ) -> None:
        super().__init__(model, params, uncertainty, torque_limit)

    def reset(self) -> None:
        """No adaptive state: rho_hat and Gamma are reported as nan."""
        self.rho_hat = float("nan")
        self.gamma_bound = float("nan")

    def compute(self, observation: Observation, dt: float) -> np.ndarray:
        """C1 + C2 (see `ARC.compute`)."""
        c1, c2, _, _ = self.parts(observation)
        return np.array([c1[k] + c2[k] for k in range(3)])
