"""The nominal controller C1 + C2 (the paper's figure 9 comparison): no robust term C3."""

from __future__ import annotations

import numpy as np

from delta_arc.control.arc import nominal_step
from delta_arc.control.base import BuildContext, Controller, KernelController
from delta_arc.control.parameters import ARCParameters, NominalParameters
from delta_arc.dynamics.nominal import NominalModel
from delta_arc.dynamics.uncertainty import Uncertainty
from delta_arc.errors import ConfigError


class NominalControl(KernelController):
    """tau = C1 + C2: nominal model compensation plus PD on the error, nothing for uncertainty.

    Args:
        model: The nominal model.
        params: A, B, D (an `ARCParameters` is accepted too: its A, B, D are used).
        uncertainty: Supplies the nominal friction and disturbance C1 cancels.
    """

    name = "nominal"
    Parameters = NominalParameters
    kernel = nominal_step

    def __init__(
        self,
        model: NominalModel,
        params: NominalParameters | ARCParameters | None = None,
        uncertainty: Uncertainty | None = None,
    ) -> None:
        if not isinstance(model, NominalModel):
            raise ConfigError("NominalControl(model)", model, "a NominalModel")
        super().__init__(model)
        p = params or NominalParameters()
        if not isinstance(p, NominalParameters | ARCParameters):
            raise ConfigError("NominalControl(params)", p, "a NominalParameters")
        self.params = NominalParameters(p.a, p.b, p.d)
        self.nominal = (uncertainty or Uncertainty()).nominal()
        self.reset()

    @classmethod
    def from_parameters(cls, params: NominalParameters, context: BuildContext) -> Controller:
        """See `Controller.from_parameters`."""
        return cls(context.model, params, context.uncertainty)

    def kernel_params(self) -> np.ndarray:
        """The `arc_step` layout (gamma unused)."""
        p = self.params
        return ARCParameters(a=p.a, b=p.b, d=p.d, gamma=1.0).array(self.nominal)
