"""The paper's uncertainty (section 5.2): varying platform mass, Stribeck friction, disturbance.

Each uncertain quantity is a nominal part (what the controller knows) times ``1 + D * wave(t)``:

- platform mass   ``mo(t)   = mo_bar (1 + Dm  sin(t + phase_m))``
- normal force    ``Fn_i(t) = Fn_bar (1 + Dfn sin(t + phase_n))``
- disturbance     ``Fe_i(t) = Fe_bar_i (1 + Dfe cos(2 t + phase_e))``

The bounds Dm, Dfn, Dfe are the paper's figure 6-8 axes (0.8 in its scenario). With all bounds 0
the plant is the nominal one: it still has the nominal friction and the nominal disturbance, which
the controller's C1 cancels. Fe enters eq. 3 as a generalized force on the actuated joints (the
paper-notes reading); friction (eq. 4) acts on the active joints, sgn(0) = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from delta_arc import _validate as v
from delta_arc._jit import kernel
from delta_arc.errors import ConfigError
from delta_arc.robot.geometry import vec3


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
        disturbance: Nominal disturbance Fe_bar per arm [N m].
        friction_on: Whether the plant has joint friction at all (nominal part included).
        disturbance_on: Whether the plant has the disturbance at all (nominal part included).
        phase_m: Phase of the mass wave [rad].
        phase_n: Phase of the normal-force wave [rad].
        phase_e: Phase of the disturbance wave [rad].
        friction: The Stribeck law's constants.
    """

    dm: float = 0.8
    dfn: float = 0.8
    dfe: float = 0.8
    platform_mass: float = 0.3
    normal_force: float = 15.0
    disturbance: tuple[float, float, float] = (2.0, 4.0, 6.0)
    friction_on: bool = True
    disturbance_on: bool = True
    phase_m: float = 0.0
    phase_n: float = 0.0
    phase_e: float = 0.0
    friction: StribeckFriction = StribeckFriction()

    def __post_init__(self) -> None:
        dm = v.non_negative("uncertainty.dm", self.dm)
        if dm >= 1.0:
            raise ConfigError("uncertainty.dm", self.dm, "in [0, 1) so the mass stays positive")
        v.non_negative("uncertainty.dfn", self.dfn)
        v.non_negative("uncertainty.dfe", self.dfe)
        v.positive("uncertainty.platform_mass", self.platform_mass)
        v.non_negative("uncertainty.normal_force", self.normal_force)
        object.__setattr__(
            self, "disturbance", tuple(v.vector("uncertainty.disturbance", self.disturbance))
        )
        for name in ("phase_m", "phase_n", "phase_e"):
            v.finite(f"uncertainty.{name}", getattr(self, name))

    @classmethod
    def off(cls, **overrides) -> Uncertainty:
        """The nominal plant: every bound 0 (nominal friction and disturbance still present)."""
        return cls(**{"dm": 0.0, "dfn": 0.0, "dfe": 0.0, **overrides})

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
        """Fe(t) (3,) [N m]; zeros when the disturbance is off."""
        if not self.disturbance_on:
            return np.zeros(3)
        return np.asarray(self.disturbance) * (1.0 + self.dfe * math.cos(2.0 * t + self.phase_e))

    def joint_load(self, t: float, delta_dot: np.ndarray) -> np.ndarray:
        """Fe(t) + Mf(delta_dot, t): what eq. 3 adds to the left-hand side [N m], (3,)."""
        load = self.disturbance_at(t)
        if self.friction_on:
            load = load + self.friction.torque(delta_dot, self.normal_force_at(t))
        return load

    def joint_load_floats(self, t: float, rates) -> list[float]:
        """`joint_load` for one state in plain floats (the compiled kernel `joint_load`)."""
        out = np.empty(3)
        joint_load(float(t), vec3("rates", rates), self.params, out)
        return out.tolist()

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
        )


# --- compiled kernels -----------------------------------------------------------------------------

#: Layout of the uncertainty array (`uncertainty_params`).
UNCERTAINTY_FIELDS = (
    "disturbance_on", "dfe", "phase_e", "fe0", "fe1", "fe2",
    "friction_on", "normal_force", "dfn", "phase_n",
    "mu_d", "mu_s", "mu_v", "stribeck_velocity", "friction_arm",
    "dm", "platform_mass", "phase_m",
)  # fmt: skip


def uncertainty_params(u) -> np.ndarray:
    """The `UNCERTAINTY_FIELDS` array of an `Uncertainty`."""
    f = u.friction
    return np.array(
        [
            float(u.disturbance_on),
            u.dfe,
            u.phase_e,
            *u.disturbance,
            float(u.friction_on),
            u.normal_force,
            u.dfn,
            u.phase_n,
            f.mu_d,
            f.mu_s,
            f.mu_v,
            f.stribeck_velocity,
            f.friction_arm,
            u.dm,
            u.platform_mass,
            u.phase_m,
        ],
        dtype=float,
    )


@kernel
def joint_load(t, rates, u, out):  # pragma: no cover - compiled
    """Fe(t) + Mf(delta_dot, t) on the active joints into ``out`` (3,) [N m]."""
    if u[0] != 0.0:
        scale = 1.0 + u[1] * math.cos(2.0 * t + u[2])
        for k in range(3):
            out[k] = u[3 + k] * scale
    else:
        for k in range(3):
            out[k] = 0.0
    if u[6] != 0.0:
        fn = u[7] * (1.0 + u[8] * math.sin(t + u[9]))
        coulomb, static = u[10] * fn, u[11] * fn
        inv_vs = 1.0 / u[13]
        for k in range(3):
            rate = rates[k]
            if rate != 0.0:
                x = rate * inv_vs
                level = coulomb + (static - coulomb) * math.exp(-x * x)
                out[k] += (math.copysign(level, rate) + u[12] * rate) * u[14]


@kernel
def apply_uncertainty(
    t, qvel, dadr, u, platform, mass0, inertia0, body_mass, body_inertia, qfrc_applied
):  # pragma: no cover - compiled
    """One physics step's uncertainty on a MuJoCo model/data: mo(t) and -(Fe + Mf) on the joints.

    The platform body's mass becomes ``mass0 + mo_bar (1 + Dm sin(t + phase_m) - 1)`` with its
    inertia scaled alike (only when Dm != 0); ``qfrc_applied`` at the active dofs gets the load.
    """
    if u[15] != 0.0:
        mass = mass0 + u[16] * ((1.0 + u[15] * math.sin(t + u[17])) - 1.0)
        body_mass[platform] = mass
        for j in range(3):
            body_inertia[platform, j] = inertia0[j] * (mass / mass0)
    rates = np.empty(3)
    for k in range(3):
        rates[k] = qvel[dadr[k]]
    load = np.empty(3)
    joint_load(t, rates, u, load)
    for k in range(3):
        qfrc_applied[dadr[k]] = -load[k]
