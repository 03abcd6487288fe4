"""The paper's Appendix-A model in closed form, compiled: the Pinocchio models' cross-check."""

from __future__ import annotations

import math

import numpy as np

from delta_arc import _validate as v
from delta_arc._jit import kernel
from delta_arc.dynamics.nominal.base import CompiledNominal, DynamicsTerms, NominalModel
from delta_arc.robot.geometry import GRAVITY, DeltaGeometry, vec3
from delta_arc.robot.kinematics import GEOMETRY_FIELDS, STATUS_OK, jacobians


class LumpedNominal(NominalModel):
    """The paper's Appendix-A model.

    ``M = (ma/3 + mp/2) la^2 I + (mo + 3/2 mp) J^T J``, ``C = (mo + 3/2 mp) J^T J_dot``,
    ``G_i = -(ma/2 + mp/2) g la cos(delta_i) + [J^T (mo + 3/2 mp) (0, 0, g)]_i``: the gradient of
    the potential energy of that mass distribution (signs lost in the extracted text restored).

    Args:
        geometry: Dimensions and masses; the paper's when omitted.
        platform_mass: Payload mo [kg]; ``geometry.mo`` when omitted.
        gravity: g [m/s^2].
    """

    def __init__(
        self,
        geometry: DeltaGeometry | None = None,
        platform_mass: float | None = None,
        gravity: float = GRAVITY,
    ) -> None:
        self.geometry = geometry or DeltaGeometry()
        g = self.geometry
        mo = g.mo if platform_mass is None else platform_mass
        self.platform_mass = v.positive("platform_mass", mo)
        self.gravity_accel = v.positive("gravity", gravity)
        self._arm_inertia = (g.ma / 3 + g.mp / 2) * g.la**2
        self._arm_gravity = (g.ma / 2 + g.mp / 2) * self.gravity_accel * g.la
        self._kernel = g.scalar()

    @property
    def name(self) -> str:
        """``"lumped"``."""
        return "lumped"

    def _moving_mass(self, platform_mass: float | None) -> float:
        mo = self.platform_mass if platform_mass is None else platform_mass
        return mo + 1.5 * self.geometry.mp

    def terms(self, delta, delta_dot, platform_mass: float | None = None) -> DynamicsTerms:
        """M, C, G at one configuration (see `NominalModel.terms`).

        Args:
            delta: (3,) active joint angles [rad].
            delta_dot: (3,) active joint rates [rad/s].
            platform_mass: Payload to use instead of the model's (the ``ode`` plant's mo(t)).
        """
        d, dd = vec3("delta", delta), vec3("delta_dot", delta_dot)
        mass, cor, grav = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
        lump = v.read_only(self.params(platform_mass))  # as lumped_model_terms passes it
        status = lumped_terms(d, dd, self._kernel.params, lump, mass, cor, grav)
        if status:
            raise self._kernel.error(status, d)
        return DynamicsTerms(mass, cor, grav)

    def params(self, platform_mass: float | None = None) -> np.ndarray:
        """The kernel's ``lump`` array: arm inertia, arm gravity, moving mass, g."""
        m = self._moving_mass(platform_mass)
        return np.array([self._arm_inertia, self._arm_gravity, m, self.gravity_accel])

    def compiled(self) -> CompiledNominal:
        """`lumped_model_terms` on [geometry params, lump params] (see `CompiledNominal`)."""
        fparams = np.concatenate([self._kernel.params, self.params()])
        return CompiledNominal(lumped_model_terms, fparams, np.zeros(1, np.int64))

    def terms_batch(self, delta, delta_dot, platform_mass=None) -> DynamicsTerms:
        """M, C, G for a batch of configurations (numpy, shapes (..., 3, 3) and (..., 3)).

        Args:
            delta: (..., 3) active joint angles [rad].
            delta_dot: (..., 3) active joint rates [rad/s].
            platform_mass: Payload, scalar or (...) [kg]; the model's when omitted.
        """
        g = self.geometry
        d = np.asarray(delta, dtype=float)
        jac, jac_dot = g.jacobian_and_rate(d, np.asarray(delta_dot, dtype=float))
        mo = self.platform_mass if platform_mass is None else np.asarray(platform_mass, float)
        m = np.asarray(mo + 1.5 * g.mp)[..., None, None]
        jt = np.swapaxes(jac, -1, -2)
        mass = self._arm_inertia * np.eye(3) + m * (jt @ jac)
        cor = m * (jt @ jac_dot)
        grav = -self._arm_gravity * np.cos(d) + m[..., 0] * self.gravity_accel * jac[..., 2, :]
        return DynamicsTerms(mass, cor, grav)


@kernel
def lumped_terms(delta, rate, geo, lump, mass, cor, grav):  # pragma: no cover - compiled
    """Appendix-A M, C, G into the given arrays; a status code (workspace checked).

    ``lump = [arm_inertia, arm_gravity, moving_mass, gravity_accel]``.
    """
    p, rows = np.empty(3), np.empty((3, 3))
    jac, jac_dot = np.empty((3, 3)), np.empty((3, 3))
    status = jacobians(delta, rate, geo, True, p, rows, jac, jac_dot)
    if status != STATUS_OK:
        return status
    a, ag, m = lump[0], lump[1], lump[2]
    mg = m * lump[3]
    for i in range(3):
        for j in range(3):
            mass[i, j] = m * (jac[0, i] * jac[0, j] + jac[1, i] * jac[1, j] + jac[2, i] * jac[2, j])
            cor[i, j] = m * (
                jac[0, i] * jac_dot[0, j] + jac[1, i] * jac_dot[1, j] + jac[2, i] * jac_dot[2, j]
            )
        mass[i, i] += a
        grav[i] = -ag * math.cos(delta[i]) + mg * jac[2, i]
    return STATUS_OK


_NGEO = len(GEOMETRY_FIELDS)


@kernel
def lumped_model_terms(delta, rate, fparams, iparams, mass, cor, grav):  # pragma: no cover
    """`lumped_terms` in the `CompiledNominal` signature: ``fparams = [geometry, lump]``."""
    return lumped_terms(delta, rate, fparams[:_NGEO], fparams[_NGEO:], mass, cor, grav)
