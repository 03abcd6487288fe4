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

import numpy as np

from delta_arc import _validate as v
from delta_arc._jit import kernel
from delta_arc.control.base import BuildContext, Controller, KernelController, observation
from delta_arc.control.parameters import ARC_FIELDS, ARCParameters
from delta_arc.dynamics.nominal import NominalModel
from delta_arc.dynamics.uncertainty import Uncertainty, joint_load
from delta_arc.errors import ConfigError

_NARC = len(ARC_FIELDS)


class ARC(KernelController):
    """Adaptive robust control, eqs. 20-25 (see module docstring); kernel `arc_step`.

    Args:
        model: The nominal model (M, C, G) the controller believes in.
        params: Gains and adaptation constants (gamma ``"design"`` is resolved here).
        uncertainty: Supplies the nominal friction law and disturbance Fe_bar that C1 cancels
            (its bounds are ignored: the controller only knows nominal values).
    """

    name = "arc"
    Parameters = ARCParameters
    signals = ("rho_hat", "gamma_bound")
    kernel = None  # set below, after the kernels are defined

    def __init__(
        self,
        model: NominalModel,
        params: ARCParameters | None = None,
        uncertainty: Uncertainty | None = None,
    ) -> None:
        if not isinstance(model, NominalModel):
            raise ConfigError(
                f"{type(self).__name__}(model)", model, "a NominalModel (e.g. LumpedNominal())"
            )
        super().__init__(model)
        if params is not None and not isinstance(params, ARCParameters):
            raise ConfigError(f"{type(self).__name__}(params)", params, "an ARCParameters")
        if uncertainty is not None and not isinstance(uncertainty, Uncertainty):
            raise ConfigError(f"{type(self).__name__}(uncertainty)", uncertainty, "an Uncertainty")
        self.params, self.info = (params or ARCParameters()).resolved()
        # Bounds zeroed: the nominal load does not depend on time.
        self.nominal = (uncertainty or Uncertainty()).nominal()
        self.reset()

    @classmethod
    def from_parameters(cls, params: ARCParameters, context: BuildContext) -> Controller:
        """See `Controller.from_parameters`."""
        return cls(context.model, params, context.uncertainty)

    @property
    def gamma(self) -> float:
        """The robust gain in use."""
        return float(self.params.gamma)

    def kernel_params(self) -> np.ndarray:
        """`ARCParameters.array` with the nominal uncertainty."""
        return self.params.array(self.nominal)

    def initial_state(self) -> np.ndarray:
        """[rho_hat(t0)]."""
        return np.array([self.params.rho_hat0])

    @property
    def rho_hat(self) -> float:
        """The adaptive estimate the last torque used (what the log records; nan before)."""
        return float(self.signal_values[0])

    @property
    def gamma_bound(self) -> float:
        """The bound Gamma the last torque used [N m] (nan before)."""
        return float(self.signal_values[1])

    @property
    def rho_hat_now(self) -> float:
        """The current estimate (advanced past the last torque)."""
        return float(self._state[0])

    def parts(self, o) -> tuple[list[float], list[float], list[float], float]:
        """C1, C2, s and the bound factor g = Gamma_rho at a tick (no state change)."""
        assert self.model is not None  # ARC.__init__ refuses anything but a NominalModel
        mass, cor, grav = self.model.terms(o.delta, o.delta_dot)
        obs = o.as_array()
        n = o.n
        c1, c2, s = np.empty(n), np.empty(n), np.empty(n)
        prm = v.read_only(self.kernel_params())  # the types arc_step passes, so no compile
        load = np.empty(n)
        joint_load(0.0, v.writable(np.asarray(o.delta_dot, dtype=float)), prm[_NARC:], load)
        g = arc_parts(mass, cor, grav, load, obs, prm, c1, c2, s, np.empty(4 * n))
        return c1.tolist(), c2.tolist(), s.tolist(), float(g)


# --- compiled kernels ----------------------------------------------------------------------------


@kernel
def arc_parts(mass, cor, grav, load, obs, prm, c1, c2, s, work):  # pragma: no cover - compiled
    """C1, C2 and s into the given arrays; returns the bound factor g (`ARC.parts`).

    ``work``: 4 n floats of scratch (the step allocates once a tick, not once an array).
    """
    a = prm[0]
    n = c1.shape[0]
    _, q, q_dot, q_d, q_d_dot, q_d_ddot = observation(obs, n)
    r, r_dot = work[:n], work[n : 2 * n]
    acc_ref, vel_ref = work[2 * n : 3 * n], work[3 * n : 4 * n]
    for k in range(n):
        r[k] = q[k] - q_d[k]
        r_dot[k] = q_dot[k] - q_d_dot[k]
        acc_ref[k] = q_d_ddot[k] - a * r_dot[k]  # delta_d_ddot - A r_dot
        vel_ref[k] = q_d_dot[k] - a * r[k]  # delta_d_dot - A r
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += mass[i, j] * acc_ref[j] + cor[i, j] * vel_ref[j]
        c1[i] = acc + grav[i] + load[i]
        c2[i] = -prm[1] * r[i] - prm[2] * r_dot[i]
        s[i] = r_dot[i] + a * r[i]
    norm_vel = _norm(vel_ref)
    g = _norm(acc_ref) + norm_vel + 1.0
    if prm[10] != 0.0:
        g += norm_vel * norm_vel
    return g


@kernel
def _norm(x):  # pragma: no cover - compiled
    """The Euclidean norm, summed in index order."""
    total = x[0] ** 2
    for k in range(1, x.shape[0]):
        total += x[k] ** 2
    return math.sqrt(total)


@kernel
def adapt(rho, s_norm, g, dt, prm):  # pragma: no cover - compiled
    """rho_hat after one control period of the adaptive law (leakage + dead zone)."""
    exponent = -s_norm if prm[8] != 0.0 else s_norm
    leak = prm[6] * math.exp(exponent) + prm[7]
    adapting = prm[9] == 0.0 or s_norm * g > prm[4]
    drive = prm[5] * s_norm * g if adapting else 0.0
    if prm[11] == 0.0 or leak == 0.0:
        return rho + dt * (drive - leak * rho)
    # rho_dot = drive - leak rho with both held: rho -> drive/leak exponentially.
    target = drive / leak
    return target + (rho - target) * math.exp(-leak * dt)


@kernel
def arc_step(obs, mass, cor, grav, prm, state, dt, tau, signals):  # pragma: no cover - compiled
    """C1 + C2 + C3, then rho_hat (``state[0]``) advanced over ``dt``; signals = (rho, Gamma)."""
    n = tau.shape[0]
    _, _, q_dot, _, _, _ = observation(obs, n)
    work = np.empty(8 * n)  # load, C1, C2, s, then arc_parts' scratch
    load, c1, c2, s = work[:n], work[n : 2 * n], work[2 * n : 3 * n], work[3 * n : 4 * n]
    joint_load(0.0, q_dot, prm[_NARC:], load)  # the nominal friction and disturbance
    g = arc_parts(mass, cor, grav, load, obs, prm, c1, c2, s, work[4 * n :])
    rho = state[0]
    gamma_bound = rho * g
    signals[0], signals[1] = rho, gamma_bound
    gain = -prm[3] * gamma_bound * gamma_bound
    s_sq = s[0] * s[0]
    for k in range(1, n):
        s_sq += s[k] * s[k]
    s_norm = math.sqrt(s_sq)
    state[0] = adapt(rho, s_norm, g, dt, prm)
    for k in range(n):
        tau[k] = c1[k] + c2[k] + gain * s[k]


@kernel
def nominal_step(obs, mass, cor, grav, prm, state, dt, tau, signals):  # pragma: no cover
    """C1 + C2 only (`NominalControl`); same parameter array as `arc_step`."""
    n = tau.shape[0]
    _, _, q_dot, _, _, _ = observation(obs, n)
    work = np.empty(8 * n)  # as in arc_step
    load, c1, c2, s = work[:n], work[n : 2 * n], work[2 * n : 3 * n], work[3 * n : 4 * n]
    joint_load(0.0, q_dot, prm[_NARC:], load)
    arc_parts(mass, cor, grav, load, obs, prm, c1, c2, s, work[4 * n :])
    for k in range(n):
        tau[k] = c1[k] + c2[k]


ARC.kernel = arc_step
