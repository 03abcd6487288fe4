"""The reference plant: a rigid reduced model (eq. 3) integrated by scipy.

State ``x = [delta, delta_dot]``; over each control period the torque is held and

    M(delta; mo(t)) delta_ddot = tau - C(delta, delta_dot; mo(t)) delta_dot - G(delta; mo(t))
                                 - Fe(t) - Mf(delta_dot, Fn(t))

is integrated with ``scipy.integrate.solve_ivp`` (RK45 with tight tolerances). M, C, G come from
one of the nominal models (`ODE_MODELS`): ``lumped`` (the paper's Appendix A in closed form, the
model the paper simulated, the default), ``pinocchio-lumped`` or ``pinocchio-distributed`` (the
Pinocchio reduction of that MJCF variant, through its compiled twin): the rigid counterpart of
the MuJoCo plant of the same variant, whose loops are soft.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from delta_arc import _validate as v
from delta_arc.dynamics.nominal import DynamicsTerms, LumpedNominal, NominalModel, PinocchioNominal
from delta_arc.dynamics.plants import ODE_MODELS, base
from delta_arc.dynamics.plants.base import Plant
from delta_arc.dynamics.uncertainty import Uncertainty
from delta_arc.robot import loading, mjcf
from delta_arc.robot.geometry import HOME_DELTA, DeltaGeometry

__all__ = ["ODE_MODELS", "OdePlant", "closed_chain_qpos", "ode_model"]


def ode_model(name: str, geometry: DeltaGeometry, platform_mass: float) -> NominalModel:
    """The reduced model named ``name`` (one of `ODE_MODELS`) with payload ``platform_mass``.

    Raises:
        ConfigError: For an unknown name (the message lists the valid ones).
    """
    v.one_of("run.ode_model", name, ODE_MODELS)
    if name == "lumped":
        return LumpedNominal(geometry, platform_mass=platform_mass)
    variant = name.removeprefix("pinocchio-")
    return PinocchioNominal(variant, platform_mass=platform_mass, geometry=geometry)


def _solve3(m: np.ndarray, b: list[float]) -> list[float]:
    """Solves the 3x3 system m x = b in plain floats (Cramer's rule)."""
    (a, bb, c), (d, e, f), (g, h, i) = m.tolist()
    co0, co1, co2 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * co0 + bb * co1 + c * co2
    r = 1.0 / det
    x0 = (b[0] * co0 + bb * (f * b[2] - i * b[1]) + c * (h * b[1] - e * b[2])) * r
    x1 = (a * (i * b[1] - f * b[2]) + b[0] * co1 + c * (d * b[2] - g * b[1])) * r
    x2 = (a * (e * b[2] - h * b[1]) + bb * (g * b[1] - d * b[2]) + b[0] * co2) * r
    return [x0, x1, x2]


class OdePlant(Plant):
    """A rigid reduced model as a plant, with the same uncertainty as the MuJoCo one.

    Args:
        uncertainty: The injected uncertainty.
        geometry: The robot.
        rtol: Relative tolerance of the integrator.
        model: The reduced model integrated, one of `ODE_MODELS` (the paper's closed form by
            default).
        period: What one `step` integrates [s]: the control period of the run that drives it
            (the torque is held over it).

    Raises:
        ConfigError: For an unknown model name (the message lists the valid ones).
    """

    def __init__(
        self,
        uncertainty: Uncertainty | None = None,
        geometry: DeltaGeometry | None = None,
        rtol: float = 1e-7,
        model: str = "lumped",
        period: float = 1.0 / 4000.0,
    ) -> None:
        self.geometry = geometry or DeltaGeometry()
        self.uncertainty = uncertainty if uncertainty is not None else Uncertainty()
        self.rtol = v.positive("run.ode_rtol", rtol)
        self.period = v.positive("period", period)
        self.model_name = model
        mo = self.uncertainty.platform_mass
        self.model: Any = ode_model(model, self.geometry, mo)
        self._lumped = isinstance(self.model, LumpedNominal)
        # M, C, G are affine in the platform body's mass (its inertia scales with it): a second
        # Pinocchio model 1 kg heavier gives mo(t) by interpolation, without re-exporting the
        # compiled twin at every evaluation.
        self._heavier: Any = None if self._lumped else ode_model(model, self.geometry, mo + 1.0)
        self._x = np.zeros(6)
        self._t = 0.0
        self._torque = np.zeros(3)
        self._mj_model: Any = None  # the MJCF of the lumped variant, for the logged qpos

    @property
    def n_actuated(self) -> int:
        """3: the Delta's arms."""
        return 3

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self._t

    @property
    def physics_dt(self) -> float:
        """One step: the period the torque is held over [s]."""
        return self.period

    @property
    def nq(self) -> int:
        """MuJoCo's nq of the Delta's MJCF (the logged configuration)."""
        return int(self._mujoco_model().nq)

    @property
    def info(self) -> dict[str, Any]:
        """The reduced model integrated."""
        return {"variant": "lumped", "ode_model": self.model_name}

    @property
    def q(self) -> np.ndarray:
        """(3,) joint angles [rad]."""
        return self._x[:3].copy()

    @property
    def q_dot(self) -> np.ndarray:
        """(3,) joint rates [rad/s]."""
        return self._x[3:].copy()

    delta, delta_dot = q, q_dot  # the Delta's names

    @property
    def platform_pos(self) -> np.ndarray:
        """(3,) platform centre by closed-form FK [m]."""
        return self.geometry.forward_kinematics(self._x[:3])

    @property
    def platform_mass(self) -> float:
        """mo(t) [kg]."""
        return self.uncertainty.platform_mass_at(self._t)

    def reset(self, q=None, q_dot=None, time: float = 0.0) -> None:
        """Sets the state and time (``q=None``: the home pose at rest)."""
        self._x[:3] = HOME_DELTA if q is None else v.vector("delta", q)
        self._x[3:] = 0.0 if q_dot is None else v.vector("delta_dot", q_dot)
        self._t = float(time)
        self._torque[:] = 0.0

    def set_control(self, tau) -> None:
        """Motor torques held until the next call [N m]."""
        self._torque[:] = v.vector("joint_torque", tau)

    set_torque = set_control

    def step(self, n_steps: int = 1) -> None:
        """Integrates ``n_steps`` periods with the held torque (see `advance`).

        Raises:
            ConfigurationOutsideWorkspace: If the reduced model leaves its domain (the runner
                reports it as a divergence).
        """
        for _ in range(int(n_steps)):
            self.advance(self.period)

    def acceleration(
        self, t: float, x: np.ndarray, torque: np.ndarray, friction: list[float] | None = None
    ) -> np.ndarray:
        """delta_ddot of eq. 3 at (t, x) with the given torque [rad/s^2].

        Args:
            t: Time [s].
            x: State [delta, delta_dot].
            torque: (3,) motor torques [N m].
            friction: Friction torques to use instead of the Stribeck law at x [N m].
        """
        unc = self.uncertainty
        delta, rate = x[:3], x[3:]
        mass, cor, grav = self._terms(delta, rate, unc.platform_mass_at(t))
        fe = unc.disturbance_at(t).tolist()
        if friction is None:
            friction = [
                a - b for a, b in zip(unc.joint_load_floats(t, rate.tolist()), fe, strict=True)
            ]
        bias = (cor @ rate + grav).tolist()
        tq = torque.tolist()
        rhs = [tq[k] - bias[k] - fe[k] - friction[k] for k in range(3)]
        return np.array(_solve3(mass, rhs))

    def _terms(self, delta: np.ndarray, rate: np.ndarray, platform_mass: float):
        if self._lumped:
            return self.model.terms(delta, rate, platform_mass=platform_mass)
        base = self.model.terms_compiled(delta, rate)
        w = platform_mass - self.model.platform_mass
        if w == 0.0:
            return base
        heavier = self._heavier.terms_compiled(delta, rate)
        return DynamicsTerms(*(a + w * (b - a) for a, b in zip(base, heavier, strict=True)))

    def _rhs(self, t: float, x: np.ndarray, torque: np.ndarray, friction) -> np.ndarray:
        return np.concatenate([x[3:], self.acceleration(t, x, torque, friction)])

    def friction_now(self) -> list[float]:
        """The Stribeck friction torques at the current state [N m] (zeros when off)."""
        unc = self.uncertainty
        if not unc.friction_on:
            return [0.0, 0.0, 0.0]
        return unc.friction.torque(self._x[3:], unc.normal_force_at(self._t)).tolist()

    def advance(self, period: float) -> None:
        """Integrates over ``period`` seconds with the held torque.

        The friction torque is sampled at the start of the period and held, as the MuJoCo plant
        samples it once per physics step: with sgn(delta_dot) inside the right-hand side the
        adaptive integrator collapses its step at every velocity reversal (a stuck joint makes
        it stall for good).
        """
        t0 = self._t
        from scipy.integrate import solve_ivp  # scipy loads on first use, not at import

        sol = solve_ivp(
            self._rhs,
            (t0, t0 + period),
            self._x,
            method="RK45",
            args=(self._torque.copy(), self.friction_now()),
            rtol=self.rtol,
            atol=self.rtol * 1e-3,
            first_step=period * (1 - 1e-9),
        )
        if not sol.success:
            self._x[:] = math.nan
        else:
            self._x[:] = sol.y[:, -1]
        self._t = t0 + period

    def loop_closure_error(self) -> float:
        """0: the reduced model is closed by construction [m]."""
        return 0.0

    last_loop_closure_error = loop_closure_error

    def is_finite(self) -> bool:
        """Whether the state is finite."""
        return bool(np.all(np.isfinite(self._x)))

    def check_divergence(self, limits: np.ndarray) -> tuple[int, float]:
        """See `Plant.check_divergence` (the loops are closed by construction)."""
        if not base.is_finite(self._x):
            return base.STATUS_NONFINITE, math.nan
        speed = max(abs(x) for x in self._x[3:].tolist())
        if speed > limits[base.LIMIT_SPEED]:
            return base.STATUS_SPEED, speed
        return 0, 0.0

    def record(self, t: float, part: np.ndarray) -> None:
        """See `Plant.record`: the platform by closed-form FK, no loop gap."""
        ee = base.LOG_END_EFFECTOR
        part[ee : ee + 3] = self.platform_pos
        part[base.LOG_CLOSURE] = 0.0
        mass, normal, fe = self.uncertainty.signals(t)
        part[base.LOG_PAYLOAD], part[base.LOG_NORMAL_FORCE] = mass, normal
        part[base.LOG_DISTURBANCE : base.LOG_DISTURBANCE + 3] = fe

    def _mujoco_model(self):
        if self._mj_model is None:
            path = mjcf.model_path("lumped", scene=False, geometry=self.geometry)
            self._mj_model = loading.load_model(path, "as-written")
        return self._mj_model

    def qpos(self) -> np.ndarray:
        """(nq,) MuJoCo qpos of the closed chain at the current angles (closed form)."""
        return closed_chain_qpos(self.geometry, self._x[None, :3], self._mujoco_model())[0]


def closed_chain_qpos(geometry: DeltaGeometry, delta: np.ndarray, model=None) -> np.ndarray:
    """(T, nq) MuJoCo qpos of the Delta's closed chain for (T, 3) active angles (closed form).

    Args:
        geometry: The robot.
        delta: (T, 3) angles [rad].
        model: The lumped variant's compiled MJCF (loaded when omitted).
    """
    if model is None:
        path = mjcf.model_path("lumped", scene=False, geometry=geometry)
        model = loading.load_model(path, "as-written")
    return mjcf.qpos_from_configuration(model, mjcf.closed_chain_configuration(geometry, delta))
