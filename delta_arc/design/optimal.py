"""Fuzzy optimal design of the robust gain gamma (section 4): Lyapunov constants, omegas, J(gamma).

The chain, after paper-notes ("Lyapunov constants", "Fuzzy performance index and optimal gamma"):

    A_bar   = lambda_max([[A^2, A], [A, I]])
    Psi_bar = max{ 1/2 kappa0 A_bar + 1/2 lambda_max(B + A D), 1/2 v1^-1 }
    phi     = min{ lambda_min(D), lambda_min(A B), 1/2 v1^-1 (v2 + v3) } - 1/2 eps
    theta   = 1/2 v1^-1 (v2 + v3) rho^2 + 1/2 eps,        kappa = Psi_bar / phi
    J(gamma) = b1 (w1 + w2/gamma + w3/gamma^2) + b2 (w4 + w5/gamma + w6/gamma^2) + b3 gamma^2
    w1 = D[kappa V0^2/2 - kappa^2 V0 theta + kappa^3 theta^2/2]    w4 = D[kappa^2 theta^2]
    w2 = D[kappa^3 theta/4 - kappa^2 V0/4]                         w5 = D[kappa^2 theta/2]
    w3 = D[kappa^3/32]                                             w6 = D[kappa^2/16]

and gamma_opt is the positive root of the stationary quartic
``2 b3 g^4 - (b1 w2 + b2 w5) g - 2 (b1 w3 + b2 w6) = 0``.

Interpretation choices, as named options:

- ``leakage_bound``: the adaptive law's leakage gain is ``v2 exp(-|s|) + v3``, between ``v3`` and
  ``v2 + v3``. ``"paper"`` (default) replaces ``exp(.)`` by 1 everywhere, as the paper's proof
  does; this reproduces Psi_bar = 4.3, phi = 0.145, kappa = 29.655, but the decay-rate term is
  then optimistic (the proof is loose there). ``"strict"`` uses ``v3`` in phi (a valid lower
  bound of the decay rate) and keeps ``v2 + v3`` in theta (a valid upper bound).
- ``mode="paper"``: the fuzzy mean of rho ("close to 0.6" on [0, 1.2], mean 0.6) is substituted
  into theta and ``D[V0]`` is given (default `PAPER_D_V0` = 0.20629, the value that reproduces
  the printed omegas; the paper never states it and it cannot be derived from its initial
  state). Every omega is then a crisp expression. This reproduces the paper's Table 2.
- ``mode="full"``: the D-operation is taken over the fuzzy rho of every omega's integrand, with
  ``V0(rho) = V(t0)`` of the Lyapunov function
  ``V = 1/2 s^T M s + 1/2 r^T (B + A D) r + 1/2 (rho_hat - rho)^2 / v1``, ``s = r_dot + A r``,
  computed from an `InitialCondition` (default: `paper_initial_condition`, V0 ~ 0.91 at
  rho = 0.6). ``M`` is the inertia matrix at t0 when given, else the Assumption 2 bound
  ``|M| <= kappa0`` is used (``1/2 s^T M s <= 1/2 kappa0 |s|^2``, an upper bound of V0).
- Theorem 4 assumes every omega > 0. Only w3 and w6 (> 0 whenever kappa > 0) are needed for a
  unique positive root; if ``b1 w2 + b2 w5 <= 0`` (V0 above kappa theta) the root is still
  unique and a global minimum, and the Theorem 4 bound is vacuous (reported as 0).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from delta_arc import _validate as v
from delta_arc.design.fuzzy import DEFAULT_NODES, FuzzySet, Triangular, d_operation
from delta_arc.errors import ConfigError, ShapeError

# --- the paper's numbers (targets for comparison, never returned as computed output) -------------

#: Bound kappa0 on |M| used in the paper's section 5.1 [kg m^2].
PAPER_KAPPA0 = 0.1

#: D[V0] that reproduces the paper's printed omegas (backed out of w2 = 339.32) [J].
PAPER_D_V0 = 0.20629

#: Fuzzy description of rho in the adaptive law: "close to 0.6" on [0, 1.2].
PAPER_RHO = Triangular(0.0, 0.6, 1.2)

#: Fuzzy description of the uncertainty amplitudes Dmo, DFn, DFe: "close to 0.8" on [0, 1.6].
PAPER_UNCERTAINTY = Triangular(0.0, 0.8, 1.6)

#: Initial joint angles (all arms) [rad] and adaptive estimate of section 5.1.
PAPER_INITIAL_DELTA = 0.3322
PAPER_INITIAL_RHO_HAT = 0.02

#: Section 5.1's printed constants: Psi_bar, phi, kappa.
PAPER_PSI_BAR = 4.3
PAPER_PHI = 0.145
PAPER_KAPPA = 29.66

#: Section 5.1's printed omegas w1..w6.
PAPER_OMEGAS = (35.32, 339.32, 814.99, 3.06, 25.94, 54.96)

#: Table 2: (beta1, beta2, beta3) -> (gamma_opt, J_min), as printed.
PAPER_TABLE2: tuple[tuple[tuple[float, float, float], float, float], ...] = (
    ((1.0, 1.0, 100.0), 1.87, 832.17),
    ((1.0, 1.0, 10.0), 3.51, 336.26),
    ((1.0, 1.0, 1.0), 6.78, 157.15),
    ((1.0, 100.0, 1.0), 12.54, 772.78),
    ((100.0, 1.0, 1.0), 27.14, 5.63e3),
)

MODES = ("paper", "full")
LEAKAGE_BOUNDS = ("paper", "strict")
ROOT_METHODS = ("brentq", "roots")
OMEGA_NAMES = ("w1", "w2", "w3", "w4", "w5", "w6")


# --- parameters ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class ControlParameters:
    """Gains of the adaptive robust controller (eqs. 20-25); defaults are section 5.1's.

    The matrices are diagonal (``A = diag[a_i]`` ...); a scalar is broadcast to all three joints.

    Attributes:
        a: Diagonal of A, the sliding-variable gain in ``s = r_dot + A r`` [1/s].
        b: Diagonal of B, the position gain of C2 [N m/rad].
        d: Diagonal of D, the velocity gain of C2 [N m s/rad].
        eps: Dead-zone width of the adaptive law (> 0).
        v1: Adaptation gain (> 0).
        v2: Leakage gain multiplying ``exp(-|s|)`` (>= 0).
        v3: Constant leakage gain (>= 0).
    """

    a: tuple[float, float, float] | float = (5.0, 5.0, 5.0)
    b: tuple[float, float, float] | float = (1.0, 1.0, 1.0)
    d: tuple[float, float, float] | float = (1.0, 1.0, 1.0)
    eps: float = 0.01
    v1: float = 2.0
    v2: float = 0.5
    v3: float = 0.1

    def __post_init__(self) -> None:
        for name in ("a", "b", "d"):
            object.__setattr__(
                self, name, _positive_diagonal(f"control.{name}", getattr(self, name))
            )
        object.__setattr__(self, "eps", v.positive("control.eps", self.eps))
        object.__setattr__(self, "v1", v.positive("control.v1", self.v1))
        object.__setattr__(self, "v2", v.non_negative("control.v2", self.v2))
        object.__setattr__(self, "v3", v.non_negative("control.v3", self.v3))

    @property
    def a_matrix(self) -> np.ndarray:
        """(3, 3) A [1/s]."""
        return v.read_only(np.diag(self.a))

    @property
    def b_matrix(self) -> np.ndarray:
        """(3, 3) B [N m/rad]."""
        return v.read_only(np.diag(self.b))

    @property
    def d_matrix(self) -> np.ndarray:
        """(3, 3) D [N m s/rad]."""
        return v.read_only(np.diag(self.d))


@dataclass(frozen=True)
class Weights:
    """Weighting factors of the fuzzy performance index (eq. 64), each > 0.

    Attributes:
        beta1: Weight of the transient part J1.
        beta2: Weight of the steady-state part J2.
        beta3: Weight of the control cost J3 = gamma^2.
    """

    beta1: float
    beta2: float
    beta3: float

    def __post_init__(self) -> None:
        for name in ("beta1", "beta2", "beta3"):
            value = v.finite(f"weights.{name}", getattr(self, name))
            if value <= 0.0:
                raise ConfigError(
                    f"weights.{name}",
                    getattr(self, name),
                    "> 0",
                    "every weighting factor must be positive (Theorem 4); use a small "
                    "positive weight to de-emphasise a part",
                )
            object.__setattr__(self, name, value)

    @classmethod
    def of(cls, beta: Weights | Sequence[float]) -> Weights:
        """Weights from a `Weights` or a sequence ``(beta1, beta2, beta3)``."""
        if isinstance(beta, Weights):
            return beta
        values = tuple(beta)
        if len(values) != 3:
            raise ShapeError("beta", (len(values),), (3,))
        return cls(*values)

    def as_tuple(self) -> tuple[float, float, float]:
        """``(beta1, beta2, beta3)``."""
        return (self.beta1, self.beta2, self.beta3)


@dataclass(frozen=True)
class Omegas:
    """Coefficients w1..w6 of J(gamma) (eq. 68).

    w1 and w4 are D-operations of squares (>= 0), w3 = D[kappa^3/32] and w6 = D[kappa^2/16]
    are > 0, w5 = D[kappa^2 theta/2] >= 0; w2 = D[kappa^3 theta/4 - kappa^2 V0/4] may have
    either sign (it is negative when V0 exceeds kappa theta).

    Attributes:
        w1: Constant part of J1.
        w2: 1/gamma part of J1.
        w3: 1/gamma^2 part of J1.
        w4: Constant part of J2.
        w5: 1/gamma part of J2.
        w6: 1/gamma^2 part of J2.
    """

    w1: float
    w2: float
    w3: float
    w4: float
    w5: float
    w6: float

    def __post_init__(self) -> None:
        for name in ("w1", "w4", "w5"):
            object.__setattr__(self, name, v.non_negative(f"omegas.{name}", getattr(self, name)))
        object.__setattr__(self, "w2", v.finite("omegas.w2", self.w2))
        for name in ("w3", "w6"):
            value = v.finite(f"omegas.{name}", getattr(self, name))
            if value <= 0.0:
                raise ConfigError(
                    f"omegas.{name}",
                    value,
                    "> 0",
                    "w3 = kappa^3/32 and w6 = kappa^2/16 need kappa > 0",
                )
            object.__setattr__(self, name, value)

    def as_tuple(self) -> tuple[float, float, float, float, float, float]:
        """``(w1, w2, w3, w4, w5, w6)``."""
        return (self.w1, self.w2, self.w3, self.w4, self.w5, self.w6)


@dataclass(frozen=True, eq=False)
class InitialCondition:
    """Tracking errors at t0 and the inertia there, from which V0 = V(t0) is computed.

    Attributes:
        r: (3,) joint position error ``delta(t0) - delta_d(t0)`` [rad].
        r_dot: (3,) joint rate error ``delta_dot(t0) - delta_d_dot(t0)`` [rad/s].
        rho_hat: Initial adaptive estimate rho_hat(t0) (> 0).
        inertia: (3, 3) symmetric positive definite M(delta(t0)) [kg m^2], or None to use the
            Assumption 2 bound ``|M| <= kappa0``.
    """

    r: np.ndarray
    r_dot: np.ndarray
    rho_hat: float
    inertia: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "r", v.read_only(v.vector("r", self.r).copy()))
        object.__setattr__(self, "r_dot", v.read_only(v.vector("r_dot", self.r_dot).copy()))
        object.__setattr__(self, "rho_hat", v.positive("rho_hat", self.rho_hat))
        if self.inertia is not None:
            object.__setattr__(self, "inertia", v.read_only(_inertia("inertia", self.inertia)))

    def sliding(self, params: ControlParameters) -> np.ndarray:
        """(3,) ``s = r_dot + A r`` at t0 [rad/s]."""
        return self.r_dot + params.a_matrix @ self.r


@dataclass(frozen=True)
class LyapunovConstants:
    """Constants of the Lyapunov analysis (eqs. 27-52).

    Attributes:
        a_bar: ``lambda_max([[A^2, A], [A, I]])``.
        psi_bar: Upper Lyapunov constant Psi_bar.
        phi: Decay constant phi (> 0).
        kappa: ``Psi_bar / phi``, the time constant of the comparison system [s].
        kappa0: The bound on |M| used [kg m^2].
        theta_rho2: Coefficient of rho^2 in theta: ``1/2 v1^-1 (v2 + v3)``.
        theta_offset: Constant part of theta: ``1/2 eps``.
        leakage_bound: How ``exp(-|s|)`` was bounded (see the module docstring).
    """

    a_bar: float
    psi_bar: float
    phi: float
    kappa: float
    kappa0: float
    theta_rho2: float
    theta_offset: float
    leakage_bound: str = "paper"

    def theta(self, rho: np.ndarray | float) -> np.ndarray:
        """``theta(rho) = theta_rho2 rho^2 + theta_offset``, vectorised."""
        rho = np.asarray(rho, dtype=float)
        return self.theta_rho2 * rho**2 + self.theta_offset


class MassModel(Protocol):
    """Anything with an inertia matrix (the nominal model, the plant, a test double)."""

    def mass_matrix(self, delta: np.ndarray) -> np.ndarray:
        """(3, 3) M(delta) [kg m^2] for (3,) joint angles [rad]."""
        ...


# --- Lyapunov constants --------------------------------------------------------------------------


def lyapunov_constants(
    params: ControlParameters | None = None,
    kappa0: float = PAPER_KAPPA0,
    *,
    leakage_bound: str = "paper",
) -> LyapunovConstants:
    """A_bar, Psi_bar, phi, kappa and theta's coefficients for the given controller gains.

    Args:
        params: Controller gains (default: section 5.1's).
        kappa0: Bound on the inertia norm, ``|M| <= kappa0`` (Assumption 2) [kg m^2]; the paper
            uses 0.1; `kappa0_from_nominal` computes one from a model.
        leakage_bound: ``"paper"`` or ``"strict"`` (see the module docstring).

    Returns:
        The constants.

    Raises:
        ConfigError: If kappa0 <= 0, or phi <= 0 (then kappa is meaningless); the message says
            which gain to change.
    """
    p = ControlParameters() if params is None else params
    kappa0 = v.positive("kappa0", kappa0)
    v.one_of("leakage_bound", leakage_bound, LEAKAGE_BOUNDS)
    a, b, d = p.a_matrix, p.b_matrix, p.d_matrix
    eye = np.eye(3)
    a_bar = float(np.linalg.eigvalsh(np.block([[a @ a, a], [a, eye]]))[-1])
    psi_bar = max(0.5 * kappa0 * a_bar + 0.5 * float(np.linalg.eigvalsh(b + a @ d)[-1]), 0.5 / p.v1)
    # The leakage gain v2 exp(-|s|) + v3 lies in [v3, v2 + v3]; the decay term needs its lower
    # bound, theta its upper bound. The paper uses v2 + v3 for both.
    decay_leakage = p.v2 + p.v3 if leakage_bound == "paper" else p.v3
    terms = {
        "lambda_min(D)": float(np.linalg.eigvalsh(d)[0]),
        "lambda_min(A B)": float(np.linalg.eigvalsh(a @ b)[0]),
        "leakage/(2 v1)": 0.5 * decay_leakage / p.v1,
    }
    smallest = min(terms, key=terms.__getitem__)
    phi = terms[smallest] - 0.5 * p.eps
    if phi <= 0.0:
        listed = ", ".join(f"{k}={x:g}" for k, x in terms.items())
        raise ConfigError(
            "phi",
            phi,
            "> 0 (else kappa = Psi_bar / phi is meaningless)",
            f"phi = min({listed}) - eps/2; lower control.eps below {2 * terms[smallest]:g} "
            f"or raise {smallest}",
        )
    return LyapunovConstants(
        a_bar=a_bar,
        psi_bar=psi_bar,
        phi=phi,
        kappa=psi_bar / phi,
        kappa0=kappa0,
        theta_rho2=0.5 * (p.v2 + p.v3) / p.v1,
        theta_offset=0.5 * p.eps,
        leakage_bound=leakage_bound,
    )


def kappa0_from_nominal(model: MassModel, configurations: np.ndarray) -> float:
    """kappa0 as the largest spectral norm of M over the given configurations.

    This bounds |M| only on those configurations: sample the workspace densely enough.

    Args:
        model: Object with ``mass_matrix(delta) -> (3, 3)`` [kg m^2].
        configurations: (n, 3) or (3,) joint angles [rad].

    Returns:
        ``max_i |M(delta_i)|_2`` [kg m^2].

    Raises:
        ShapeError: If configurations or a returned M has the wrong shape.
        ConfigError: If no configuration is given or M is not finite.
    """
    deltas = np.atleast_2d(v.batch_of_vectors("configurations", configurations))
    if deltas.ndim != 2 or deltas.shape[0] == 0:
        raise ConfigError("configurations", deltas.shape, "(n, 3) with n >= 1")
    norms = [
        np.linalg.norm(_inertia("mass_matrix(delta)", model.mass_matrix(q)), 2) for q in deltas
    ]
    return float(max(norms))


# --- V0 and the omegas ---------------------------------------------------------------------------


def initial_lyapunov_value(
    params: ControlParameters,
    initial: InitialCondition,
    rho: np.ndarray | float,
    *,
    kappa0: float | None = None,
) -> np.ndarray:
    """V0 = V(t0) as a function of the (unknown) rho, vectorised in rho.

    ``V = 1/2 s^T M s + 1/2 r^T (B + A D) r + 1/2 (rho_hat - rho)^2 / v1``, ``s = r_dot + A r``.
    Without ``initial.inertia`` the first term is bounded by ``1/2 kappa0 |s|^2``.

    Args:
        params: Controller gains.
        initial: Errors (and inertia) at t0.
        rho: Value(s) of the uncertainty bound rho.
        kappa0: Bound on |M| [kg m^2]; needed only when ``initial.inertia`` is None.

    Returns:
        V0, same shape as ``rho`` [J].

    Raises:
        ConfigError: If neither an inertia nor kappa0 is available.
    """
    s = initial.sliding(params)
    if initial.inertia is not None:
        kinetic = 0.5 * float(s @ initial.inertia @ s)
    elif kappa0 is not None:
        kinetic = 0.5 * v.positive("kappa0", kappa0) * float(s @ s)
    else:
        raise ConfigError(
            "initial.inertia", None, "a (3, 3) inertia matrix", "or pass kappa0 to bound |M|"
        )
    potential = 0.5 * float(
        initial.r @ (params.b_matrix + params.a_matrix @ params.d_matrix) @ initial.r
    )
    rho = np.asarray(rho, dtype=float)
    return kinetic + potential + 0.5 * (initial.rho_hat - rho) ** 2 / params.v1


def omega_integrands(
    kappa: float, theta: np.ndarray | float, v0: np.ndarray | float
) -> tuple[np.ndarray, ...]:
    """The six expressions under the D-operation in w1..w6 (eq. 68), vectorised.

    Args:
        kappa: Comparison-system time constant [s].
        theta: theta value(s).
        v0: V0 value(s) [J], broadcastable against theta.

    Returns:
        Six arrays: the integrands of w1..w6.
    """
    th = np.asarray(theta, dtype=float)
    v0 = np.asarray(v0, dtype=float)
    k = float(kappa)
    ones = np.ones(np.broadcast_shapes(th.shape, v0.shape))
    return (
        k * v0**2 / 2 - k**2 * v0 * th + k**3 * th**2 / 2,
        k**3 * th / 4 - k**2 * v0 / 4,
        ones * k**3 / 32,
        ones * k**2 * th**2,
        ones * k**2 * th / 2,
        ones * k**2 / 16,
    )


def omegas_paper(
    constants: LyapunovConstants,
    *,
    rho: FuzzySet | float = PAPER_RHO,
    d_v0: float = PAPER_D_V0,
) -> Omegas:
    """The omegas as the paper computes them: rho's fuzzy mean substituted, D[V0] given.

    Args:
        constants: Lyapunov constants.
        rho: Fuzzy rho (its mean is used) or a crisp value.
        d_v0: D[V0], the fuzzy mean of the initial Lyapunov value [J].

    Returns:
        w1..w6.
    """
    rho_value = rho.mean() if isinstance(rho, FuzzySet) else v.non_negative("rho", rho)
    d_v0 = v.non_negative("d_v0", d_v0)
    values = omega_integrands(constants.kappa, constants.theta(rho_value), d_v0)
    return Omegas(*(float(x) for x in values))


def omegas_full(
    constants: LyapunovConstants,
    params: ControlParameters,
    initial: InitialCondition,
    *,
    rho: FuzzySet = PAPER_RHO,
    nodes: int = DEFAULT_NODES,
) -> Omegas:
    """The omegas as D-operations over the fuzzy rho, with V0(rho) from the initial state.

    Args:
        constants: Lyapunov constants (kappa0 there bounds M if ``initial.inertia`` is None).
        params: Controller gains (must be those the constants came from).
        initial: Errors (and inertia) at t0.
        rho: Fuzzy description of rho.
        nodes: Gauss-Legendre nodes per piece of rho's membership function.

    Returns:
        w1..w6.
    """

    def integrand(j: int) -> Callable[[np.ndarray], np.ndarray]:
        def f(x: np.ndarray) -> np.ndarray:
            v0 = initial_lyapunov_value(params, initial, x, kappa0=constants.kappa0)
            return omega_integrands(constants.kappa, constants.theta(x), v0)[j]

        return f

    return Omegas(*(d_operation(integrand(j), rho, nodes=nodes) for j in range(6)))


def paper_initial_condition(
    geometry: Any = None, mass_model: MassModel | None = None
) -> InitialCondition:
    """Initial errors and inertia of the paper's simulation (section 5.1) at t0 = 0.

    delta(t0) = 0.3322 rad on every arm, delta_dot(t0) = 0, rho_hat(t0) = 0.02; the desired path
    ``p_d(t) = [0.1 cos t, 0.1 sin t, -(0.4 + 0.02 t / pi)]`` m gives delta_d(0) by inverse
    kinematics and delta_d_dot(0) = J^-1 p_d_dot(0). The platform mass at t0 is the nominal one
    (``mo(t) = 0.3 (1 + 0.8 sin t)``), so the nominal and the true M coincide there.

    Args:
        geometry: A `delta_arc.robot.geometry.DeltaGeometry` (default: the paper's); used for the
            inverse kinematics, the Jacobian and the masses.
        mass_model: Object with ``mass_matrix(delta)``; default: the lumped model of the
            paper's Appendix A, ``M = (ma/3 + mp/2) la^2 I + (mo + 3/2 mp) J^T J``.

    Returns:
        The initial condition, with the inertia at delta(t0).
    """
    from delta_arc.dynamics.nominal import LumpedNominal
    from delta_arc.robot.geometry import DeltaGeometry

    geo = DeltaGeometry() if geometry is None else geometry
    delta_d, delta_d_dot = _desired_joint_state(geo, 0.0)
    delta0 = np.full(3, PAPER_INITIAL_DELTA)
    model = LumpedNominal(geo) if mass_model is None else mass_model
    return InitialCondition(
        r=delta0 - delta_d,
        r_dot=np.zeros(3) - delta_d_dot,
        rho_hat=PAPER_INITIAL_RHO_HAT,
        inertia=model.mass_matrix(delta0),
    )


# --- J(gamma) and its minimiser ------------------------------------------------------------------


def performance_parts(
    gamma: np.ndarray | float, omegas: Omegas
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unweighted parts of J: transient J1, steady-state J2, control cost J3 = gamma^2.

    Args:
        gamma: Robust gain(s) (> 0).
        omegas: w1..w6.

    Returns:
        J1, J2, J3, each the shape of ``gamma``.
    """
    g = np.asarray(gamma, dtype=float)
    w1, w2, w3, w4, w5, w6 = omegas.as_tuple()
    return w1 + w2 / g + w3 / g**2, w4 + w5 / g + w6 / g**2, g**2


def performance_index(
    gamma: np.ndarray | float, weights: Weights | Sequence[float], omegas: Omegas
) -> np.ndarray:
    """J(gamma) = b1 J1 + b2 J2 + b3 J3 (eq. 68), vectorised in gamma."""
    b = Weights.of(weights)
    j1, j2, j3 = performance_parts(gamma, omegas)
    return b.beta1 * j1 + b.beta2 * j2 + b.beta3 * j3


def performance_index_slope(
    gamma: np.ndarray | float, weights: Weights | Sequence[float], omegas: Omegas
) -> np.ndarray:
    """dJ/dgamma (eq. 70), vectorised in gamma."""
    b = Weights.of(weights)
    g = np.asarray(gamma, dtype=float)
    w1, w2, w3, w4, w5, w6 = omegas.as_tuple()
    return (
        -b.beta1 * (w2 / g**2 + 2 * w3 / g**3)
        - b.beta2 * (w5 / g**2 + 2 * w6 / g**3)
        + 2 * b.beta3 * g
    )


def stationary_quartic(weights: Weights | Sequence[float], omegas: Omegas) -> np.ndarray:
    """Coefficients (highest power first) of ``gamma^3 dJ/dgamma``.

    ``2 b3 g^4 - (b1 w2 + b2 w5) g - 2 (b1 w3 + b2 w6)`` (eq. 71).

    Returns:
        (5,) coefficients, for `numpy.roots`.
    """
    b = Weights.of(weights)
    linear = b.beta1 * omegas.w2 + b.beta2 * omegas.w5
    constant = 2.0 * (b.beta1 * omegas.w3 + b.beta2 * omegas.w6)
    return np.array([2.0 * b.beta3, 0.0, 0.0, -linear, -constant])


def theorem4_bound(weights: Weights | Sequence[float], omegas: Omegas) -> float:
    """Theorem 4's lower bound ``((b1 w2 + b2 w5) / (8 b3))^(1/3)`` on gamma_opt.

    Returns 0 when ``b1 w2 + b2 w5 <= 0`` (then every positive gamma satisfies the bound).
    """
    b = Weights.of(weights)
    linear = b.beta1 * omegas.w2 + b.beta2 * omegas.w5
    return math.cbrt(max(linear, 0.0) / (8.0 * b.beta3))


def brentq(
    f: Callable[[float], float], a: float, b: float, xtol: float, rtol: float, maxiter: int = 100
) -> float:
    """A root of ``f`` in the bracket [a, b]: Brent's method as ``scipy.optimize.brentq`` does it.

    The same steps in the same order as SciPy's C ``brentq`` (so the same root, bit for bit:
    tested), here because importing ``scipy.optimize`` costs about half a second of every run's
    start, for one call.

    Raises:
        ValueError: If f(a) and f(b) have the same sign, or f is NaN somewhere on the way.
        RuntimeError: If it has not converged in ``maxiter`` iterations.
    """

    def value(x: float) -> float:
        fx = f(x)
        if math.isnan(fx):  # as SciPy's wrapper does
            raise ValueError(f"the function value at x={x} is NaN")
        return fx

    xpre, xcur = float(a), float(b)
    xblk = fblk = spre = scur = 0.0
    fpre, fcur = value(xpre), value(xcur)
    if fpre == 0:
        return xpre
    if fcur == 0:
        return xcur
    if math.copysign(1.0, fpre) == math.copysign(1.0, fcur):
        raise ValueError("f(a) and f(b) must have different signs")
    for _ in range(maxiter):
        if fpre != 0 and fcur != 0 and math.copysign(1.0, fpre) != math.copysign(1.0, fcur):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:  # interpolate
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:  # extrapolate
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):  # a good short step
                spre, scur = scur, stry
            else:  # bisect
                spre = scur = sbis
        else:  # bisect
            spre = scur = sbis
        xpre, fpre = xcur, fcur
        xcur += scur if abs(scur) > delta else (delta if sbis > 0 else -delta)
        fcur = value(xcur)
    raise RuntimeError(f"brentq did not converge in {maxiter} iterations")


def optimal_gain(
    weights: Weights | Sequence[float], omegas: Omegas, *, method: str = "brentq"
) -> float:
    """The unique positive root gamma_opt of the stationary quartic (eq. 71).

    The quartic ``2 b3 g^4 - c1 g - c0`` with ``c0 > 0`` has one sign change in its
    coefficients, so by Descartes' rule exactly one positive root, where J is globally minimal.

    Args:
        weights: beta1..beta3.
        omegas: w1..w6.
        method: ``"brentq"`` (bracketed solve between the Theorem 4 bound and the Cauchy root
            bound) or ``"roots"`` (eigenvalues of the companion matrix, `numpy.roots`).

    Returns:
        gamma_opt.
    """
    b = Weights.of(weights)
    v.one_of("method", method, ROOT_METHODS)
    coeffs = stationary_quartic(b, omegas)
    if method == "roots":
        roots = np.roots(coeffs)
        real = roots[np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots))].real
        return float(real[real > 0].max())  # exactly one by Descartes' rule
    lead, linear, constant = coeffs[0], -coeffs[3], -coeffs[4]

    def quartic(g: float) -> float:
        return lead * g**4 - linear * g - constant

    try:
        with np.errstate(over="ignore", invalid="ignore"):
            low = theorem4_bound(b, omegas)  # quartic(low) < 0 there (and at 0)
            high = 1.0 + max(abs(linear), constant) / lead  # Cauchy bound: every root below
            finite = np.all(np.isfinite(coeffs)) and np.all(np.isfinite([low, high]))
            gamma = (
                brentq(quartic, low, high, xtol=1e-14, rtol=4 * np.finfo(float).eps)
                if finite
                else math.nan
            )
    except (OverflowError, ValueError, ZeroDivisionError):  # float range exceeded inside
        gamma = math.nan
    if not math.isfinite(gamma):
        raise ConfigError(
            "beta",
            b.as_tuple(),
            "weights for which the design stays finite in double precision",
            "only their ratios matter much: scale them towards 1 (e.g. 1 1 1)",
        )
    return gamma


# --- the whole design ----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class DesignResult:
    """Outcome of one design: constants, omegas, gamma_opt, J_min and the parts there.

    Attributes:
        mode: ``"paper"`` or ``"full"``.
        weights: beta1..beta3.
        params: Controller gains.
        constants: Lyapunov constants.
        d_v0: D[V0] used or computed [J].
        omegas: w1..w6.
        gamma_opt: Optimal robust gain.
        j_min: J(gamma_opt).
        bound: Theorem 4 lower bound on gamma_opt.
        j1: Unweighted transient part J1(gamma_opt).
        j2: Unweighted steady-state part J2(gamma_opt).
        j3: Unweighted control cost J3(gamma_opt) = gamma_opt^2.
        initial: The initial condition (``mode="full"`` only).
    """

    mode: str
    weights: Weights
    params: ControlParameters
    constants: LyapunovConstants
    d_v0: float
    omegas: Omegas
    gamma_opt: float
    j_min: float
    bound: float
    j1: float
    j2: float
    j3: float
    initial: InitialCondition | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data (floats, lists, dicts)."""
        c = self.constants
        out: dict[str, Any] = {
            "mode": self.mode,
            "beta": list(self.weights.as_tuple()),
            "constants": {
                "A_bar": c.a_bar,
                "Psi_bar": c.psi_bar,
                "phi": c.phi,
                "kappa": c.kappa,
                "kappa0": c.kappa0,
                "leakage_bound": c.leakage_bound,
            },
            "D_V0": self.d_v0,
            "omegas": dict(zip(OMEGA_NAMES, self.omegas.as_tuple(), strict=True)),
            "gamma_opt": self.gamma_opt,
            "J_min": self.j_min,
            "theorem4_bound": self.bound,
            "parts": {"J1": self.j1, "J2": self.j2, "J3": self.j3},
        }
        if self.initial is not None:
            out["initial"] = {
                "r": self.initial.r.tolist(),
                "r_dot": self.initial.r_dot.tolist(),
                "rho_hat": self.initial.rho_hat,
                "inertia": None if self.initial.inertia is None else self.initial.inertia.tolist(),
            }
        return out


def design(
    weights: Weights | Sequence[float],
    *,
    mode: str = "paper",
    params: ControlParameters | None = None,
    kappa0: float = PAPER_KAPPA0,
    rho: FuzzySet = PAPER_RHO,
    d_v0: float = PAPER_D_V0,
    initial: InitialCondition | None = None,
    leakage_bound: str = "paper",
) -> DesignResult:
    """Runs the optimal design: constants, omegas (in ``mode``), gamma_opt and J_min.

    Args:
        weights: beta1..beta3 (each > 0).
        mode: ``"paper"`` (rho's mean substituted, ``d_v0`` given) or ``"full"``
            (D-operation over ``rho``, V0 from ``initial``); see the module docstring.
        params: Controller gains (default: section 5.1's).
        kappa0: Bound on |M| [kg m^2].
        rho: Fuzzy description of rho.
        d_v0: D[V0] for ``mode="paper"`` [J].
        initial: Initial condition for ``mode="full"`` (default: `paper_initial_condition`).
        leakage_bound: ``"paper"`` or ``"strict"``.

    Returns:
        The design.
    """
    b = Weights.of(weights)
    v.one_of("mode", mode, MODES)
    p = ControlParameters() if params is None else params
    constants = lyapunov_constants(p, kappa0, leakage_bound=leakage_bound)
    used_initial = None
    if mode == "paper":
        omegas = omegas_paper(constants, rho=rho, d_v0=d_v0)
        d_v0_used = float(d_v0)
    else:
        used_initial = paper_initial_condition() if initial is None else initial
        omegas = omegas_full(constants, p, used_initial, rho=rho)
        d_v0_used = d_operation(
            lambda x: initial_lyapunov_value(p, used_initial, x, kappa0=kappa0), rho
        )
    gamma = optimal_gain(b, omegas)
    j1, j2, j3 = (float(x) for x in performance_parts(gamma, omegas))
    return DesignResult(
        mode=mode,
        weights=b,
        params=p,
        constants=constants,
        d_v0=d_v0_used,
        omegas=omegas,
        gamma_opt=gamma,
        j_min=b.beta1 * j1 + b.beta2 * j2 + b.beta3 * j3,
        bound=theorem4_bound(b, omegas),
        j1=j1,
        j2=j2,
        j3=j3,
        initial=used_initial,
    )


@dataclass(frozen=True)
class Table2Row:
    """One row of the paper's Table 2 beside the computed design.

    Attributes:
        beta: (beta1, beta2, beta3).
        gamma_opt: Computed optimal gain.
        j_min: Computed minimum of J.
        paper_gamma_opt: The paper's gamma_opt.
        paper_j_min: The paper's J_min.
    """

    beta: tuple[float, float, float]
    gamma_opt: float
    j_min: float
    paper_gamma_opt: float
    paper_j_min: float

    @property
    def gamma_diff(self) -> float:
        """Computed minus printed gamma_opt."""
        return self.gamma_opt - self.paper_gamma_opt

    @property
    def j_min_rel_diff(self) -> float:
        """(computed - printed) / printed J_min."""
        return (self.j_min - self.paper_j_min) / self.paper_j_min

    def to_dict(self) -> dict[str, Any]:
        """``{"beta", "gamma_opt", "J_min", "paper_gamma_opt", "paper_J_min"}``."""
        return {
            "beta": list(self.beta),
            "gamma_opt": self.gamma_opt,
            "J_min": self.j_min,
            "paper_gamma_opt": self.paper_gamma_opt,
            "paper_J_min": self.paper_j_min,
        }


def compare_table2(**design_kwargs: Any) -> list[Table2Row]:
    """Designs for the five weight sets of Table 2, beside the printed values.

    Args:
        **design_kwargs: Passed to `design` (e.g. ``mode="full"``).

    Returns:
        Five rows, in the paper's order.
    """
    rows = []
    for beta, paper_gamma, paper_j in PAPER_TABLE2:
        result = design(beta, **design_kwargs)
        rows.append(Table2Row(beta, result.gamma_opt, result.j_min, paper_gamma, paper_j))
    return rows


def plot_performance_index(
    result: DesignResult, ax: Any, *, gammas: np.ndarray | None = None
) -> None:
    """Draws J(gamma) and its weighted parts on a matplotlib Axes, gamma_opt marked.

    Args:
        result: A design.
        ax: matplotlib Axes to draw on (the caller owns the figure and the backend).
        gammas: Gains to evaluate; default: 200 log-spaced from gamma_opt/20 to 20 gamma_opt.
    """
    g = (
        np.geomspace(result.gamma_opt / 20, result.gamma_opt * 20, 200)
        if gammas is None
        else gammas
    )
    b = result.weights
    j1, j2, j3 = performance_parts(g, result.omegas)
    ax.plot(g, performance_index(g, b, result.omegas), "k", lw=2, label="J")
    ax.plot(g, b.beta1 * j1, label=r"$\beta_1 J_1$ (transient)")
    ax.plot(g, b.beta2 * j2, label=r"$\beta_2 J_2$ (steady state)")
    ax.plot(g, b.beta3 * j3, label=r"$\beta_3 J_3 = \beta_3\gamma^2$ (control cost)")
    ax.axvline(result.gamma_opt, color="0.4", ls="--", lw=1, label=r"$\gamma_{opt}$")
    ax.plot([result.gamma_opt], [result.j_min], "ko")
    ax.text(
        0.5,
        0.96,
        rf"$\gamma_{{opt}}$ = {result.gamma_opt:.4g},  $J_{{min}}$ = {result.j_min:.5g}",
        transform=ax.transAxes,
        ha="center",
        va="top",
        bbox={"fc": "white", "ec": "0.8", "alpha": 0.9},
    )
    if result.bound > 0:
        ax.axvline(result.bound, color="0.7", ls=":", lw=1, label="Theorem 4 bound")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"robust gain $\gamma$")
    ax.set_ylabel("fuzzy performance index")
    beta = ", ".join(f"{x:g}" for x in b.as_tuple())
    ax.set_title(rf"J($\gamma$), $\beta$ = ({beta}), mode {result.mode}")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, which="both", alpha=0.3)


# --- private -------------------------------------------------------------------------------------


def _positive_diagonal(name: str, value: Any) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    arr = v.vector(name, arr)
    for i, x in enumerate(arr):
        if x <= 0.0:
            raise ConfigError(
                f"{name}[{i}]", float(x), "> 0", "the controller gains must be positive"
            )
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _inertia(name: str, value: Any) -> np.ndarray:
    m = np.array(value, dtype=float)
    if m.shape != (3, 3):
        raise ShapeError(name, m.shape, (3, 3))
    if not np.all(np.isfinite(m)):
        raise ConfigError(name, m.tolist(), "finite values")
    if not np.allclose(m, m.T, rtol=1e-9, atol=1e-12):
        raise ConfigError(name, m.tolist(), "a symmetric matrix")
    if np.linalg.eigvalsh(m)[0] <= 0.0:
        raise ConfigError(name, m.tolist(), "a positive definite matrix")
    return m


def _desired_joint_state(geometry: Any, time: float) -> tuple[np.ndarray, np.ndarray]:
    """delta_d(t) [rad] and delta_d_dot(t) [rad/s] on the paper's helix (section 5.1)."""
    from delta_arc.trajectory import Helix

    ref = Helix().joints(np.array([time]), geometry)
    return ref.delta[0], ref.delta_dot[0]
