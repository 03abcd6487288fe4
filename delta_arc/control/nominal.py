"""The nominal controller C1 + C2 (the paper's figure 9 comparison): no robust term C3."""

from __future__ import annotations

import numpy as np

from delta_arc.control.arc import ARC
from delta_arc.control.base import Observation


class NominalControl(ARC):
    """tau = C1 + C2: nominal model compensation plus PD on the error, nothing for uncertainty.

    Takes `ARC`'s arguments; of the parameters only A, B and D are used.
    """

    name = "nominal"

    def reset(self) -> None:
        """No adaptive state: rho_hat and Gamma are reported as nan."""
        self.rho_hat = float("nan")
        self.gamma_bound = float("nan")

    def compute(self, observation: Observation, dt: float) -> np.ndarray:
        """C1 + C2 (see `ARC.compute`)."""
        c1, c2, _, _ = self.parts(observation)
        return np.array([c1[k] + c2[k] for k in range(3)])
