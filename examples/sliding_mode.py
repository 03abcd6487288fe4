"""A sliding-mode controller with a boundary layer, written only through delta_arc's public API.

The classic robust baseline the paper does not have: the nominal model's computed torque on a
sliding surface s = r_dot + lambda r, plus a switching term that the boundary layer smooths::

    tau = M (delta_d_ddot - lambda r_dot) + C (delta_d_dot - lambda r) + G - k sat(s / phi)

``k`` [N m] must exceed what the nominal model leaves out (the disturbance Fe, friction, the
payload's variation); inside the layer |s| < phi the law is a proportional one of gain k / phi.

Two versions of the same law:

- `SlidingMode`, compiled: a numba ``step`` with the protocol's signature; it runs in the
  compiled loop at the speed of the built-in controllers
  (``delta-arc simulate --controller examples/sliding_mode.py:SlidingMode --out runs/smc``).
- `PySlidingMode`, plain Python: `delta_arc.Controller.compute`; it runs in the Python loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

import delta_arc as da


@dataclass(frozen=True)
class SlidingModeParameters:
    """The scenario keys of ``[controller]`` for this controller.

    Attributes:
        lam: Slope lambda of the sliding surface [1/s].
        k: Switching gain [N m].
        phi: Boundary-layer width on s [rad/s].
    """

    lam: float = 5.0
    k: float = 12.0
    phi: float = 0.2

    def __post_init__(self) -> None:
        for name in ("lam", "k", "phi"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value > 0):
                raise da.ConfigError(f"controller.{name}", value, "a number > 0")


@numba.njit(cache=True)
def sliding_mode_step(obs, mass, cor, grav, params, state, dt, tau, signals):
    """The protocol's compiled step (see `delta_arc.control.base`)."""
    lam, k, phi = params[0], params[1], params[2]
    n = tau.shape[0]  # the robot's actuated joints: the law runs on any robot
    _, q, q_dot, q_d, q_d_dot, q_d_ddot = da.observation(obs, n)
    acc_ref, vel_ref, s = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        r = q[i] - q_d[i]
        r_dot = q_dot[i] - q_d_dot[i]
        acc_ref[i] = q_d_ddot[i] - lam * r_dot
        vel_ref[i] = q_d_dot[i] - lam * r
        s[i] = r_dot + lam * r
    for i in range(n):
        computed = grav[i]
        for j in range(n):
            computed += mass[i, j] * acc_ref[j] + cor[i, j] * vel_ref[j]
        x = s[i] / phi
        sat = x if -1.0 <= x <= 1.0 else (1.0 if x > 0.0 else -1.0)
        tau[i] = computed - k * sat


class SlidingMode(da.KernelController):
    """Sliding-mode control with a boundary layer, compiled (see the module docstring).

    Args:
        model: The nominal model (M, C, G).
        lam: Slope of the sliding surface [1/s].
        k: Switching gain [N m].
        phi: Boundary-layer width [rad/s].
    """

    name = "sliding_mode"
    Parameters = SlidingModeParameters
    kernel = sliding_mode_step

    def __init__(self, model: da.NominalModel, lam: float = 5.0, k: float = 12.0, phi: float = 0.2):
        super().__init__(model)
        self.params = SlidingModeParameters(lam, k, phi)
        self.reset()

    def kernel_params(self) -> np.ndarray:
        """[lambda, k, phi]."""
        p = self.params
        return np.array([p.lam, p.k, p.phi])


class PySlidingMode(da.Controller):
    """The same law in plain Python: runs in the Python loop."""

    name = "sliding_mode_python"
    Parameters = SlidingModeParameters

    def __init__(self, model: da.NominalModel, lam: float = 5.0, k: float = 12.0, phi: float = 0.2):
        super().__init__(model)
        self.params = SlidingModeParameters(lam, k, phi)

    def compute(self, observation: da.Observation, dt: float) -> np.ndarray:
        """Computed torque on the sliding surface minus the saturated switching term."""
        o, p = observation, self.params
        r, r_dot = o.delta - o.delta_d, o.delta_dot - o.delta_d_dot
        s = r_dot + p.lam * r
        terms = self.model.terms(o.delta, o.delta_dot)
        computed = (
            terms.mass_matrix @ (o.delta_d_ddot - p.lam * r_dot)
            + terms.coriolis @ (o.delta_d_dot - p.lam * r)
            + terms.gravity
        )
        return computed - p.k * np.clip(s / p.phi, -1.0, 1.0)
