"""Checks of a run against the theory: the Lyapunov function along a run and Theorem 1's radius.

The paper's Theorem 1 promises uniform ultimate boundedness of ``varrho = (r, r_dot, rho_hat -
rho)``: ``|varrho| <= d_under = sqrt(Psi_bar / Psi_under) Y`` after a finite time, with (eqs.
43-49)

    varpi1 = min(lambda_min(D), lambda_min(A B), 1/2 v1^-1 (v2 + v3)),  varpi2 = eps,
    varpi3 = 1/2 v1^-1 (v2 + v3) rho^2 + 1 / (4 gamma),
    Y = (varpi2 + sqrt(varpi2^2 + 4 varpi1 varpi3)) / (2 varpi1),
    Psi_under = 1/2 min_i lambda_min(Theta_i),
    Theta_i = [[sigma a^2 + b + a d, sigma a, 0], [sigma a, sigma, 0], [0, 0, v1^-1]],

sigma the lower bound of M (Assumption 1) and Psi_bar the upper Lyapunov constant (kappa0). rho is
unknown; the paper describes it as "close to 0.6". Both readings of Psi_under's extracted
formula (a minimum over the joints; the text's sum symbol is taken as a garbled min) are the
same here, the joints having equal gains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from delta_arc.design import ControlParameters, lyapunov_constants
from delta_arc.dynamics.nominal import LumpedNominal
from delta_arc.sim.runlog import RunLog


@dataclass(frozen=True)
class UltimateBound:
    """Theorem 1's constants for one gain set.

    Attributes:
        sigma: Lower bound of the inertia eigenvalues used [kg m^2].
        psi_under: Lower Lyapunov constant.
        psi_bar: Upper Lyapunov constant.
        varpi: (varpi1, varpi2, varpi3).
        y: Y, the radius where V_dot turns negative.
        radius: d_under = sqrt(Psi_bar / Psi_under) Y, the ultimate bound on |varrho|.
        rho: The rho assumed.
    """

    sigma: float
    psi_under: float
    psi_bar: float
    varpi: tuple[float, float, float]
    y: float
    radius: float
    rho: float


def ultimate_bound(
    params: ControlParameters, gamma: float, rho: float, sigma: float, kappa0: float
) -> UltimateBound:
    """Theorem 1's ultimate bound on |varrho| (module docstring)."""
    a, b, d = (np.asarray(x, dtype=float) for x in (params.a, params.b, params.d))
    leak = 0.5 * (params.v2 + params.v3) / params.v1
    varpi1 = min(float(d.min()), float((a * b).min()), leak)
    varpi2 = params.eps
    varpi3 = leak * rho**2 + 1.0 / (4.0 * gamma)
    y = (varpi2 + math.sqrt(varpi2**2 + 4.0 * varpi1 * varpi3)) / (2.0 * varpi1)
    eig_min = []
    for ai, bi, di in zip(a, b, d, strict=True):
        theta = np.array(
            [
                [sigma * ai**2 + bi + ai * di, sigma * ai, 0.0],
                [sigma * ai, sigma, 0.0],
                [0.0, 0.0, 1.0 / params.v1],
            ]
        )
        eig_min.append(float(np.linalg.eigvalsh(theta)[0]))
    psi_under = 0.5 * min(eig_min)
    psi_bar = lyapunov_constants(params, kappa0).psi_bar
    radius = math.sqrt(psi_bar / psi_under) * y
    return UltimateBound(sigma, psi_under, psi_bar, (varpi1, varpi2, varpi3), y, radius, rho)


def varrho_norm(log: RunLog, rho: float) -> np.ndarray:
    """(T,) |varrho(t)| = sqrt(|r|^2 + |r_dot|^2 + (rho_hat - rho)^2)."""
    return np.sqrt(
        np.sum(log.r**2, axis=1) + np.sum(log.r_dot**2, axis=1) + (log["rho_hat"] - rho) ** 2
    )


def lyapunov_along(log: RunLog, params: ControlParameters, rho: float, model=None) -> np.ndarray:
    """(T,) V(t) = 1/2 s^T M s + 1/2 r^T (B + A D) r + 1/2 (rho_hat - rho)^2 / v1 along a run.

    M is the lumped nominal inertia at the logged angles (the controller's model) [J].
    """
    model = model or LumpedNominal()
    a, b, d = (np.asarray(x, dtype=float) for x in (params.a, params.b, params.d))
    r, r_dot = log.r, log.r_dot
    s = r_dot + a * r
    mass = model.terms_batch(log["delta"], np.zeros_like(log["delta"])).mass_matrix
    kinetic = 0.5 * np.einsum("ti,tij,tj->t", s, mass, s)
    potential = 0.5 * np.sum((b + a * d) * r**2, axis=1)
    adaptive = 0.5 * (log["rho_hat"] - rho) ** 2 / params.v1
    return kinetic + potential + adaptive


def inertia_lower_bound(deltas: np.ndarray, model=None) -> float:
    """Lower bound sigma = min of lambda_min(M) over configurations [kg m^2] (Assumption 1)."""
    model = model or LumpedNominal()
    mass = model.terms_batch(deltas, np.zeros_like(deltas)).mass_matrix
    return float(np.linalg.eigvalsh(mass)[:, 0].min())
