"""The built-in controllers' parameters, numba-free: a scenario checks them without the kernels.

`ARCParameters` (the ARC's, ``"arc"``), `NominalParameters` (``"nominal"``) and `PDParameters`
(``"pd"``); each controller's module re-exports its own.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from delta_arc import _validate as v
from delta_arc.errors import ConfigError

if TYPE_CHECKING:
    from delta_arc.dynamics.uncertainty_model import Uncertainty

#: Layout of the ARC parameter array, followed by the nominal uncertainty's array.
ARC_FIELDS = (
    "a", "b", "d", "gamma", "eps", "v1", "v2", "v3",
    "leakage_negative", "dead_zone_paper", "gamma_quadratic", "integrator_exact",
)  # fmt: skip


@dataclass(frozen=True)
class ARCParameters:
    """Gains and adaptation constants; defaults are the paper's section 5.1 values.

    Attributes:
        a: A = a I, the sliding-variable slope [1/s].
        b: B = b I, the proportional gain of C2 [N m/rad].
        d: D = d I, the derivative gain of C2 [N m s/rad].
        gamma: Robust gain gamma of C3, or ``"design"``: gamma_opt of the fuzzy optimal design
            for ``beta`` (the paper's 6.78 for beta = (1, 1, 1)).
        beta: Weights (beta1, beta2, beta3) of the fuzzy performance index (``gamma="design"``).
        design_mode: Omega mode of the design: ``"paper"`` or ``"full"``.
        eps: Dead-zone threshold epsilon.
        v1: Adaptation gain.
        v2: Exponential leakage gain.
        v3: Constant leakage gain.
        rho_hat0: Initial estimate rho_hat(t0) > 0.
        leakage_exponent: ``"negative"`` or ``"positive"`` (see module docstring).
        dead_zone: ``"paper"`` or ``"off"``.
        gamma_form: ``"paper"`` or ``"quadratic"``.
        adaptation_integrator: ``"exact"`` or ``"euler"``.
    """

    a: float = 5.0
    b: float = 1.0
    d: float = 1.0
    gamma: float | str = "design"
    beta: tuple[float, float, float] = (1.0, 1.0, 1.0)
    design_mode: str = "paper"
    eps: float = 0.01
    v1: float = 2.0
    v2: float = 0.5
    v3: float = 0.1
    rho_hat0: float = 0.02
    leakage_exponent: str = "negative"
    dead_zone: str = "paper"
    gamma_form: str = "paper"
    adaptation_integrator: str = "exact"

    def __post_init__(self) -> None:
        for name in ("a", "b", "d", "eps", "rho_hat0"):
            v.positive(f"controller.{name}", getattr(self, name))
        if isinstance(self.gamma, str):
            if self.gamma != "design":
                raise ConfigError("controller.gamma", self.gamma, 'a number > 0 or "design"')
        else:
            v.positive("controller.gamma", self.gamma)
        beta = tuple(float(b) for b in v.vector("controller.beta", self.beta))
        object.__setattr__(self, "beta", beta)
        for k, b in enumerate(beta):
            v.positive(f"controller.beta[{k}]", b)
        v.one_of("controller.design_mode", self.design_mode, ("paper", "full"))
        for name in ("v1", "v2", "v3"):
            v.non_negative(f"controller.{name}", getattr(self, name))
        v.one_of("controller.leakage_exponent", self.leakage_exponent, ("negative", "positive"))
        v.one_of("controller.dead_zone", self.dead_zone, ("paper", "off"))
        v.one_of("controller.gamma_form", self.gamma_form, ("paper", "quadratic"))
        v.one_of("controller.adaptation_integrator", self.adaptation_integrator, ("exact", "euler"))

    def resolved(self) -> tuple[ARCParameters, dict]:
        """A copy with a numeric gamma (gamma_opt of the design for ``"design"``) and its origin.

        Returns:
            ``(params, info)``; info records where gamma came from (and J_min for a design).
        """
        if not isinstance(self.gamma, str):
            return self, {"gamma": float(self.gamma), "gamma_source": "given"}
        from dataclasses import replace

        from delta_arc import design

        result = design.design(design.Weights.of(self.beta), mode=self.design_mode)
        gamma = float(result.gamma_opt)
        info = {
            "gamma": gamma,
            "gamma_source": f"design({self.design_mode}) for beta={list(self.beta)}",
            "J_min": float(result.j_min),
        }
        return replace(self, gamma=gamma), info

    def array(self, nominal: Uncertainty) -> np.ndarray:
        """The kernel's parameter array: `ARC_FIELDS`, then ``nominal``'s uncertainty array.

        Raises:
            ConfigError: While gamma is still ``"design"`` (see `resolved`).
        """
        if isinstance(self.gamma, str):
            raise ConfigError("controller.gamma", self.gamma, "a number (call resolved() first)")
        own = [
            self.a, self.b, self.d, self.gamma, self.eps, self.v1, self.v2, self.v3,
            float(self.leakage_exponent == "negative"), float(self.dead_zone == "paper"),
            float(self.gamma_form == "quadratic"), float(self.adaptation_integrator == "exact"),
        ]  # fmt: skip
        return np.concatenate([np.array(own, dtype=float), nominal.params])


@dataclass(frozen=True)
class NominalParameters:
    """The gains of C1 + C2 (the ARC's A, B, D).

    Attributes:
        a: A = a I [1/s].
        b: B = b I [N m/rad].
        d: D = d I [N m s/rad].
    """

    a: float = 5.0
    b: float = 1.0
    d: float = 1.0

    def __post_init__(self) -> None:
        for name in ("a", "b", "d"):
            v.positive(f"controller.{name}", getattr(self, name))


@dataclass(frozen=True)
class PDParameters:
    """Gains of `PDGravity`.

    Attributes:
        kp: Proportional gain [N m/rad].
        kd: Derivative gain [N m s/rad].
    """

    kp: float = 50.0
    kd: float = 2.0

    def __post_init__(self) -> None:
        v.non_negative("controller.kp", self.kp)
        v.non_negative("controller.kd", self.kd)


#: The ``Parameters`` of the built-in controllers by name (`delta_arc.control.BUILTIN_CONTROLLERS`).
BUILTIN_PARAMETERS: dict[str, type] = {
    "arc": ARCParameters,
    "nominal": NominalParameters,
    "pd": PDParameters,
}


def parameters_class(kind: str) -> Any:
    """The ``Parameters`` dataclass of the controller ``kind`` names.

    A built-in's comes from here, without loading its compiled kernels; any other kind's from
    its class (`delta_arc.control.controller_class`).

    Raises:
        UnknownNameError: For a plain name that is neither built in nor a plugin.
        ConfigError: For a module, file or class that cannot be loaded.
    """
    if isinstance(kind, str) and kind in BUILTIN_PARAMETERS:
        return BUILTIN_PARAMETERS[kind]
    from delta_arc.control.registry import controller_class

    return controller_class(kind).Parameters
