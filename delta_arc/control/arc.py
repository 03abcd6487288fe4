"""The paper's adaptive robust controller (eqs. 20-25): tau = C1 + C2 + C3 with leakage + dead-zone.

With ``r = delta - delta_d`` and ``s = r_dot + A r``::

    C1 = M (delta_d_ddot - A r_dot) + C (delta_d_dot - A r) + G + Fe_bar + Mf_bar(delta_dot)
    C2 = -B r - D r_dot
    C3 = -gamma s Gamma^2,   Gamma = rho_hat g
    g  = |delta_d_ddot - A r_dot| + |delta_d_dot - A r| + 1

    rho_hat_dot = v1 |s| g - (v2 exp(-|s|) + v3) rho_hat     if |s| g > eps   (adaptation)
    rho_hat_dot =          - (v2 exp(-|s|) + v3) rho_hat     otherwise        (dead zone)

Readings of the ambiguous extracted text (paper-notes), each a named parameter:

- ``leakage_exponent``: ``"negative"`` (default, exp(-|s|): Remark 6's "negative exponential
  form") or ``"positive"`` (exp(+|s|)).
- ``dead_zone``: ``"paper"`` (default: adapt while |s| Gamma_rho > eps, else leakage only; the
  text's second ">" read as "<=") or ``"off"`` (always adapt).
- ``gamma_form``: ``"paper"`` (default: Gamma = rho (|a| + |b| + 1), Euclidean norms, section 5.1)
  or ``"quadratic"`` (Gamma = rho (|a| + |b| + |b|^2 + 1), a bound quadratic in the velocity
  error as the Coriolis term is).
- ``adaptation_integrator``: ``"exact"`` (default: the adaptive law, linear in rho_hat with its
  coefficients held over the control period, solved exactly, which keeps rho_hat > 0 at any
  rate) or ``"euler"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from delta_arc import _validate as v
from delta_arc import kernels
from delta_arc.control.base import Controller, Observation
from delta_arc.geometry import vec3
from delta_arc.nominal import NominalModel
from delta_arc.uncertainty import Uncertainty


@dataclass(frozen=True)
class ARCParameters:
    """Gains and adaptation constants; defaults are the paper's section 5.1 values.

    Attributes:
        a: A = a I, the sliding-variable slope [1/s].
        b: B = b I, the proportional gain of C2 [N m/rad].
        d: D = d I, the derivative gain of C2 [N m s/rad].
        gamma: Robust gain gamma of C3 (paper's gamma_opt for beta = (1, 1, 1): 6.78).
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
    gamma: float = 6.78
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
        for name in ("a", "b", "d", "gamma", "eps", "rho_hat0"):
            v.positive(f"controller.{name}", getattr(self, name))
        for name in ("v1", "v2", "v3"):
            v.non_negative(f"controller.{name}", getattr(self, name))
        v.one_of("controller.leakage_exponent", self.leakage_exponent, ("negative", "positive"))
        v.one_of("controller.dead_zone", self.dead_zone, ("paper", "off"))
        v.one_of("controller.gamma_form", self.gamma_form, ("paper", "quadratic"))
        v.one_of("controller.adaptation_integrator", self.adaptation_integrator, ("exact", "euler"))


class ARC(Controller):
    """Adaptive robust control, eqs. 20-25 (see module docstring).

    Args:
        model: The nominal model (M, C, G) the controller believes in.
        params: Gains and adaptation constants.
        uncertainty: Supplies the nominal friction law and disturbance Fe_bar that C1 cancels
            (its bounds are ignored: the controller only knows nominal values).
        torque_limit: Optional per-motor limit [N m].
    """

    name = "arc"
    _kind = kernels.KIND_ARC

    def __init__(
        self,
        model: NominalModel,
        params: ARCParameters | None = None,
        uncertainty: Uncertainty | None = None,
        torque_limit: float | None = None,
    ) -> None:
        super().__init__(torque_limit)
        self.model = model
        self.params = params or ARCParameters()
        # Bounds zeroed: the nominal load does not depend on time.
        self.nominal = (uncertainty or Uncertainty()).nominal()
        self.reset()

    @property
    def params(self) -> ARCParameters:
        """Gains and adaptation constants (settable: the kernel's array follows)."""
        return self._params

    @params.setter
    def params(self, params: ARCParameters) -> None:
        self._params = params
        # The limit is applied by Controller.step, not in the kernel.
        self._prm = kernels.controller_params(self._kind, params)

    def reset(self) -> None:
        """Restores rho_hat(t0)."""
        self.rho_hat = self.params.rho_hat0
        self.gamma_bound = math.nan

    def parts(self, o: Observation) -> tuple[list[float], list[float], list[float], float]:
        """C1, C2, s and the bound factor g = Gamma_rho at a tick (no state change)."""
        mass, cor, grav = self.model.terms(o.delta, o.delta_dot)
        c1, c2, s = np.empty(3), np.empty(3), np.empty(3)
        d, rate, d_d, d_dot, d_ddot = _arrays(o)
        load = self._nominal_load(rate)
        g = kernels.arc_parts(
            mass, cor, grav, load, d, rate, d_d, d_dot, d_ddot, self._prm, c1, c2, s
        )
        return c1.tolist(), c2.tolist(), s.tolist(), float(g)

    def _nominal_load(self, rate: np.ndarray) -> np.ndarray:
        """Fe_bar + Mf_bar(delta_dot): the nominal disturbance and friction C1 cancels [N m]."""
        out = np.empty(3)
        kernels.joint_load(0.0, rate, self.nominal.params, out)
        return out

    def compute(self, observation: Observation, dt: float) -> np.ndarray:
        """C1 + C2 + C3, then advances rho_hat over the period ``dt`` (`kernels.control_torque`)."""
        o = observation
        mass, cor, grav = self.model.terms(o.delta, o.delta_dot)
        state = np.array([self.rho_hat, self.gamma_bound])
        tau = np.empty(3)
        d, rate, d_d, d_dot, d_ddot = _arrays(o)
        load = self._nominal_load(rate)
        kernels.control_torque(
            mass, cor, grav, load, d, rate, d_d, d_dot, d_ddot, self._prm, state, float(dt), tau
        )
        if self._kind == kernels.KIND_ARC:
            self.rho_hat, self.gamma_bound = float(state[0]), float(state[1])
        return tau


def _arrays(o: Observation) -> list[np.ndarray]:
    """Delta, delta_dot and the reference of an observation as (3,) float64 arrays (kernel inputs).

    Raises:
        ShapeError: For a field not of shape (3,).
    """
    return [vec3(name, x) for name, x in zip(o._fields[1:], o[1:], strict=True)]
