"""The nominal controller C1 + C2 (the paper's figure 9 comparison): no robust term C3."""

from __future__ import annotations

from delta_arc import kernels
from delta_arc.control.arc import ARC


class NominalControl(ARC):
    """tau = C1 + C2: nominal model compensation plus PD on the error, nothing for uncertainty.

    `ARC.compute` with the kernel's nominal kind (no C3, no adaptation).

    Takes `ARC`'s arguments; of the parameters only A, B and D are used.
    """

    name = "nominal"

    _kind = kernels.KIND_NOMINAL

    def reset(self) -> None:
        """No adaptive state: rho_hat and Gamma are reported as nan."""
        self.rho_hat = float("nan")
        self.gamma_bound = float("nan")
