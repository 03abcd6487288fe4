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
from delta_arc.control.base import Controller, Observation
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

    def reset(self) -> None:
        """Restores rho_hat(t0)."""
        self.rho_hat = self.params.rho_hat0
        self.gamma_bound = math.nan

    def parts(self, o: Observation) -> tuple[list[float], list[float], list[float], float]:
        """C1, C2, s and the bound factor g = Gamma_rho at a tick (no state change).

        Plain float arithmetic on the 3-vectors: a tick costs a few microseconds instead of the
        tens that numpy's per-call overhead adds on arrays this small.
        """
        p = self.params
        a = p.a
        delta, rate = o.delta.tolist(), o.delta_dot.tolist()
        d_d, d_dot, d_ddot = o.delta_d.tolist(), o.delta_d_dot.tolist(), o.delta_d_ddot.tolist()
        r = [delta[k] - d_d[k] for k in range(3)]
        r_dot = [rate[k] - d_dot[k] for k in range(3)]
        acc_ref = [d_ddot[k] - a * r_dot[k] for k in range(3)]  # delta_d_ddot - A r_dot
        vel_ref = [d_dot[k] - a * r[k] for k in range(3)]  # delta_d_dot - A r
        mass, coriolis, gravity = (x.tolist() for x in self.model.terms(o.delta, o.delta_dot))
        load = self._nominal_load(rate)
        c1 = [
            sum(mass[i][j] * acc_ref[j] + coriolis[i][j] * vel_ref[j] for j in range(3))
            + gravity[i]
            + load[i]
            for i in range(3)
        ]
        c2 = [-p.b * r[k] - p.d * r_dot[k] for k in range(3)]
        s = [r_dot[k] + a * r[k] for k in range(3)]
        norm_vel = math.sqrt(sum(x * x for x in vel_ref))
        g = math.sqrt(sum(x * x for x in acc_ref)) + norm_vel + 1.0
        if p.gamma_form == "quadratic":
            g += norm_vel * norm_vel
        return c1, c2, s, g

    def _nominal_load(self, rate: list[float]) -> list[float]:
        """Fe_bar + Mf_bar(delta_dot): the nominal disturbance and friction C1 cancels [N m]."""
        return self.nominal.joint_load_floats(0.0, rate)

    def compute(self, observation: Observation, dt: float) -> np.ndarray:
        """C1 + C2 + C3, then advances rho_hat over the period ``dt``."""
        p = self.params
        c1, c2, s, g = self.parts(observation)
        gamma_bound = self.rho_hat * g
        self.gamma_bound = gamma_bound
        gain = -p.gamma * gamma_bound * gamma_bound
        self._adapt(math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]), g, dt)
        return np.array([c1[k] + c2[k] + gain * s[k] for k in range(3)])

    def _adapt(self, s_norm: float, g: float, dt: float) -> None:
        p = self.params
        exponent = -s_norm if p.leakage_exponent == "negative" else s_norm
        leak = p.v2 * math.exp(exponent) + p.v3
        adapting = p.dead_zone == "off" or s_norm * g > p.eps
        drive = p.v1 * s_norm * g if adapting else 0.0
        rho = self.rho_hat
        if p.adaptation_integrator == "euler" or leak == 0.0:
            rho = rho + dt * (drive - leak * rho)
        else:
            # rho_dot = drive - leak rho with both held: rho -> drive/leak exponentially.
            target = drive / leak
            rho = target + (rho - target) * math.exp(-leak * dt)
        self.rho_hat = rho
