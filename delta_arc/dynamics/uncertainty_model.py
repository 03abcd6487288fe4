"""The plant's uncertainty (the paper's section 5.2): a varying payload, friction, a disturbance.

Each uncertain quantity is a nominal part (what the controller knows) times ``1 + D * wave(t)``:

- payload mass    ``mo(t)   = mo_bar (1 + Dm  sin(t + phase_m))`` on one body
- normal force    ``Fn_i(t) = Fn_bar (1 + Dfn sin(t + phase_n))``
- disturbance     ``Fe_i(t) = Fe_bar_i (1 + Dfe cos(2 t + phase_e))``, one per actuated joint

The bounds Dm, Dfn, Dfe are the paper's figure 6-8 axes (0.8 in its scenario). With all bounds 0
the plant is the nominal one: it still has the nominal friction and the nominal disturbance, which
the controller's C1 cancels. Fe enters eq. 3 as a generalized force on the actuated joints (the
paper-notes reading); friction (eq. 4) acts on the active joints, sgn(0) = 0.

Any robot: the disturbance has one entry per actuated joint (its length is the robot's
``n_actuated``), the Stribeck law acts on each actuated joint, and the payload is the body named
``payload_body`` (``None``: the robot's own choice, the Delta's platform). `Uncertainty.none`
is a plant without any of it. The defaults are the Delta paper's values.

This module is numba-free, so loading a scenario (and parsing a command line) does not load the
compiler; the compiled kernels reading `uncertainty_params` live in
`delta_arc.dynamics.uncertainty`, which re-exports these names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from delta_arc import _validate as v
from delta_arc.errors import ConfigError


@dataclass(frozen=True)
class StribeckFriction:
    """Joint friction of eq. 4 with the paper's constants.

    ``Mf = [Fc + (Fs - Fc) exp(-(dq / dq_s)^2)] sgn(dq) ra + mu_v dq ra`` with ``Fc = mu_d Fn`` and
    ``Fs = mu_s Fn``.

    Attributes:
        mu_d: Coulomb coefficient [-].
        mu_s: Static coefficient [-].
        mu_v: Viscous coefficient [N s/rad] (multiplied by the friction arm ra).
        stribeck_velocity: delta_dot_s [rad/s].
        friction_arm: ra [m].
    """

    mu_d: float = 0.1
    mu_s: float = 0.2
    mu_v: float = 2.0
    stribeck_velocity: float = 0.1
    friction_arm: float = 0.04

    def __post_init__(self) -> None:
        v.non_negative("friction.mu_d", self.mu_d)
        v.non_negative("friction.mu_s", self.mu_s)
        v.non_negative("friction.mu_v", self.mu_v)
        v.positive("friction.stribeck_velocity", self.stribeck_velocity)
        v.non_negative("friction.friction_arm", self.friction_arm)

    def torque(self, delta_dot: np.ndarray, normal_force: np.ndarray | float) -> np.ndarray:
        """Friction torque Mf on each active joint [N m] (opposes motion when subtracted).

        Args:
            delta_dot: (..., 3) joint rates [rad/s].
            normal_force: Fn per joint [N], broadcastable to delta_dot.

        Returns:
            (..., 3) Mf [N m]; positive for positive rate.
        """
        dq = np.asarray(delta_dot, dtype=float)
        fn = np.asarray(normal_force, dtype=float)
        coulomb = self.mu_d * fn
        static = self.mu_s * fn
        stribeck = coulomb + (static - coulomb) * np.exp(-((dq / self.stribeck_velocity) ** 2))
        return (stribeck * np.sign(dq) + self.mu_v * dq) * self.friction_arm


@dataclass(frozen=True)
class Uncertainty:
    """The uncertain parts of the plant, each switchable, with its bound.

    Attributes:
        dm: Bound Dm on the relative platform-mass variation [-], in [0, 1).
        dfn: Bound Dfn on the relative normal-force variation [-], >= 0.
        dfe: Bound Dfe on the relative disturbance variation [-], >= 0.
        platform_mass: Nominal platform mass mo_bar [kg].
        normal_force: Nominal normal force Fn_bar [N].
        disturbance: Nominal disturbance Fe_bar per actuated joint [N m] (its length is n).
        friction_on: Whether the plant has joint friction at all (nominal part included).
        disturbance_on: Whether the plant has the disturbance at all (nominal part included).
        phase_m: Phase of the mass wave [rad].
        phase_n: Phase of the normal-force wave [rad].
        phase_e: Phase of the disturbance wave [rad].
        friction: The Stribeck law's constants (the same law on every actuated joint).
        payload_body: The body whose mass varies (``None``: the robot's payload body, the
            Delta's platform).
    """

    dm: float = 0.8
    dfn: float = 0.8
    dfe: float = 0.8
    platform_mass: float = 0.3
    normal_force: float = 15.0
    disturbance: tuple[float, ...] = (2.0, 4.0, 6.0)
    friction_on: bool = True
    disturbance_on: bool = True
    phase_m: float = 0.0
    phase_n: float = 0.0
    phase_e: float = 0.0
    friction: StribeckFriction = StribeckFriction()
    payload_body: str | None = None

    def __post_init__(self) -> None:
        dm = v.non_negative("uncertainty.dm", self.dm)
        if dm >= 1.0:
            raise ConfigError("uncertainty.dm", self.dm, "in [0, 1) so the mass stays positive")
        v.non_negative("uncertainty.dfn", self.dfn)
        v.non_negative("uncertainty.dfe", self.dfe)
        v.positive("uncertainty.platform_mass", self.platform_mass)
        v.non_negative("uncertainty.normal_force", self.normal_force)
        fe = np.asarray(self.disturbance, dtype=float)
        if fe.ndim != 1 or fe.size < 1:
            raise ConfigError(
                "uncertainty.disturbance", self.disturbance, "one number per actuated joint"
            )
        fe = v.vector("uncertainty.disturbance", fe, fe.size)
        object.__setattr__(self, "disturbance", tuple(float(x) for x in fe))
        if self.payload_body is not None and not (
            isinstance(self.payload_body, str) and self.payload_body
        ):
            raise ConfigError(
                "uncertainty.payload_body", self.payload_body, "the name of a body of the model"
            )
        for name in ("phase_m", "phase_n", "phase_e"):
            v.finite(f"uncertainty.{name}", getattr(self, name))

    @classmethod
    def off(cls, **overrides) -> Uncertainty:
        """The nominal plant: every bound 0 (nominal friction and disturbance still present)."""
        return cls(**{"dm": 0.0, "dfn": 0.0, "dfe": 0.0, **overrides})

    @classmethod
    def none(cls, n: int) -> Uncertainty:
        """No uncertainty at all on a robot of ``n`` actuated joints.

        No payload variation, no friction, no disturbance.
        """
        return cls(
            dm=0.0, dfn=0.0, dfe=0.0, disturbance=(0.0,) * int(n), friction_on=False,
            disturbance_on=False,
        )  # fmt: skip

    @property
    def n(self) -> int:
        """Number of actuated joints the disturbance is given for."""
        return len(self.disturbance)

    # --- time signals ----------------------------------------------------------------------------

    def mass_factor(self, t: float) -> float:
        """1 + Dm sin(t + phase_m) [-]."""
        return 1.0 + self.dm * math.sin(t + self.phase_m)

    def platform_mass_at(self, t: float) -> float:
        """mo(t) [kg]."""
        return self.platform_mass * self.mass_factor(t)

    def normal_force_at(self, t: float) -> float:
        """Fn_i(t), the same on each joint [N]; 0 when friction is off."""
        if not self.friction_on:
            return 0.0
        return self.normal_force * (1.0 + self.dfn * math.sin(t + self.phase_n))

    def disturbance_at(self, t: float) -> np.ndarray:
        """Fe(t) (n,) [N m]; zeros when the disturbance is off."""
        if not self.disturbance_on:
            return np.zeros(self.n)
        return np.asarray(self.disturbance) * (1.0 + self.dfe * math.cos(2.0 * t + self.phase_e))

    def joint_load(self, t: float, delta_dot: np.ndarray) -> np.ndarray:
        """Fe(t) + Mf(delta_dot, t): what eq. 3 adds to the left-hand side [N m], (n,)."""
        load = self.disturbance_at(t)
        if self.friction_on:
            load = load + self.friction.torque(delta_dot, self.normal_force_at(t))
        return load

    def joint_load_floats(self, t: float, rates) -> list[float]:
        """`joint_load` for one state in plain floats (the compiled kernel `joint_load`)."""
        from delta_arc.dynamics import uncertainty  # the compiled kernels (loads numba)

        out = np.empty(self.n)
        uncertainty.joint_load(float(t), v.vector("rates", rates, self.n), self.params, out)
        return out.tolist()

    def signals(self, t: float) -> tuple[float, float, np.ndarray]:
        """``(mo(t), Fn(t), Fe(t))`` through the compiled kernel the plants log them with."""
        from delta_arc.dynamics import uncertainty  # the compiled kernels (loads numba)

        out = np.empty(3 + self.n)
        uncertainty.uncertainty_signals(float(t), self.params, out[0:1], out[1:2], out[3:])
        return float(out[0]), float(out[1]), out[3:]

    @property
    def params(self) -> np.ndarray:
        """The `UNCERTAINTY_FIELDS` array of this uncertainty (read-only)."""
        arr = self.__dict__.get("_params")
        if arr is None:
            arr = uncertainty_params(self)
            arr.setflags(write=False)
            object.__setattr__(self, "_params", arr)
        return arr

    def nominal(self) -> Uncertainty:
        """The same plant with every bound set to 0: what the controller's model assumes."""
        return Uncertainty(
            dm=0.0,
            dfn=0.0,
            dfe=0.0,
            platform_mass=self.platform_mass,
            normal_force=self.normal_force,
            disturbance=self.disturbance,
            friction_on=self.friction_on,
            disturbance_on=self.disturbance_on,
            friction=self.friction,
            payload_body=self.payload_body,
        )


# --- the array the compiled kernels read ----------------------------------------------------------

#: Layout of the uncertainty array (`uncertainty_params`): these scalars, then Fe_bar (n,).
UNCERTAINTY_SCALARS = (
    "disturbance_on", "dfe", "phase_e",
    "friction_on", "normal_force", "dfn", "phase_n",
    "mu_d", "mu_s", "mu_v", "stribeck_velocity", "friction_arm",
    "dm", "platform_mass", "phase_m",
)  # fmt: skip
# Named offsets of the layout, for the kernels.
U_DISTURBANCE_ON, U_DFE, U_PHASE_E = 0, 1, 2
U_FRICTION_ON, U_NORMAL_FORCE, U_DFN, U_PHASE_N = 3, 4, 5, 6
U_MU_D, U_MU_S, U_MU_V, U_STRIBECK_VELOCITY, U_FRICTION_ARM = 7, 8, 9, 10, 11
U_DM, U_PLATFORM_MASS, U_PHASE_M = 12, 13, 14
U_FE = len(UNCERTAINTY_SCALARS)  # Fe_bar_0 .. Fe_bar_{n-1}


def uncertainty_fields(n: int) -> tuple[str, ...]:
    """The names of the array's entries for ``n`` actuated joints."""
    return UNCERTAINTY_SCALARS + tuple(f"fe{k}" for k in range(n))


#: The Delta's layout (three actuated joints).
UNCERTAINTY_FIELDS = uncertainty_fields(3)


def uncertainty_params(u) -> np.ndarray:
    """The `uncertainty_fields` array of an `Uncertainty`."""
    f = u.friction
    values = {
        "disturbance_on": float(u.disturbance_on), "dfe": u.dfe, "phase_e": u.phase_e,
        "friction_on": float(u.friction_on), "normal_force": u.normal_force, "dfn": u.dfn,
        "phase_n": u.phase_n, "mu_d": f.mu_d, "mu_s": f.mu_s, "mu_v": f.mu_v,
        "stribeck_velocity": f.stribeck_velocity, "friction_arm": f.friction_arm, "dm": u.dm,
        "platform_mass": u.platform_mass, "phase_m": u.phase_m,
    }  # fmt: skip
    return np.array([values[k] for k in UNCERTAINTY_SCALARS] + list(u.disturbance), dtype=float)
