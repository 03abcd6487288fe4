"""The nominal-model protocol: M, C, G of eq. 3 in the active joints, and their compiled form.

A nominal model is what a controller believes the robot is. Subclass `NominalModel` and
implement `NominalModel.terms`; to run in the compiled loop, also return a `CompiledNominal` from
`NominalModel.compiled`: a numba-compiled function with the signature ::

    terms(delta, delta_dot, fparams, iparams, mass, coriolis, gravity) -> int

that writes M (3, 3), C (3, 3) and G (3,) into the given arrays and returns 0, or a non-zero
status for a configuration it cannot evaluate (`NominalModel.status_error` turns it into an
exception; the kinematics codes of `delta_arc.robot.kinematics` are understood by default).
``fparams`` (float64) and ``iparams`` (int64) are the model's own read-only arrays. The built-in
`LumpedNominal` and `PinocchioNominal` use exactly this protocol.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from delta_arc.errors import ConfigError, ConfigurationOutsideWorkspace, ModelError, ShapeError
from delta_arc.robot.geometry import DeltaGeometry, vec3


@dataclass(frozen=True)
class CompiledNominal:
    """A nominal model's compiled form (see the module docstring for ``terms``' signature).

    Attributes:
        terms: The numba-compiled function.
        fparams: (n,) float64 parameters, read-only.
        iparams: (m,) int64 parameters, read-only (may be empty).
    """

    terms: Any
    fparams: np.ndarray
    iparams: np.ndarray

    def __post_init__(self) -> None:
        from delta_arc._jit import is_compiled

        if not is_compiled(self.terms):
            raise ConfigError(
                "CompiledNominal.terms", self.terms, "a numba-compiled function (@numba.njit)"
            )
        for name, dtype in (("fparams", np.float64), ("iparams", np.int64)):
            arr = np.ascontiguousarray(getattr(self, name), dtype=dtype)
            if arr.ndim != 1:
                raise ShapeError(f"CompiledNominal.{name}", arr.shape, "(n,)")
            arr = arr if arr.size else np.zeros(1, dtype)  # numba wants a typed, non-empty array
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def evaluate(self, delta: np.ndarray, delta_dot: np.ndarray) -> tuple[int, DynamicsTerms]:
        """Runs the kernel once: ``(status, terms)``."""
        n = len(delta)
        mass, cor, grav = np.empty((n, n)), np.empty((n, n)), np.empty(n)
        status = int(self.terms(delta, delta_dot, self.fparams, self.iparams, mass, cor, grav))
        return status, DynamicsTerms(mass, cor, grav)


class DynamicsTerms(NamedTuple):
    """M, C, G at one configuration.

    Attributes:
        mass_matrix: (3, 3) M [kg m^2].
        coriolis: (3, 3) C [kg m^2 / s], with C delta_dot the Coriolis/centrifugal torque.
        gravity: (3,) G [N m].
    """

    mass_matrix: np.ndarray
    coriolis: np.ndarray
    gravity: np.ndarray


class NominalModel(ABC):
    """A nominal model of eq. 3 in the active joint angles.

    Attributes:
        geometry: The robot's dimensions and masses.
        platform_mass: The platform (payload) mass mo the model assumes [kg].
    """

    geometry: DeltaGeometry
    platform_mass: float

    @property
    @abstractmethod
    def name(self) -> str:
        """Short identifier, e.g. ``"pinocchio-lumped"``."""

    def compiled(self) -> CompiledNominal | None:
        """This model's compiled form, or ``None`` (then runs use the Python loop)."""
        return None

    def status_error(self, status: int, delta) -> ConfigurationOutsideWorkspace:
        """The exception for a non-zero status of the compiled ``terms`` at ``delta``.

        Codes of the kinematics range (`delta_arc.status`) are the Delta's closed forms'; any
        other code (a user's model returns codes of ``status.USER_MODEL``) is reported as this
        model's, never as a kinematics failure.
        """
        from delta_arc import status as codes

        if status in codes.KINEMATICS and getattr(self, "geometry", None) is not None:
            return self.geometry.scalar().error(status, delta)
        return ConfigurationOutsideWorkspace(
            delta, f"nominal model {self.name!r} returned status {status} "
            f"(the {codes.component(status)} range of delta_arc.status)",
        )  # fmt: skip

    def terms(self, delta, delta_dot) -> DynamicsTerms:
        """M, C and G at one configuration.

        Args:
            delta: (3,) active joint angles [rad].
            delta_dot: (3,) active joint rates [rad/s].

        Returns:
            The three terms.

        Raises:
            ShapeError: For inputs not of shape (3,).
            ConfigurationOutsideWorkspace: For angles outside the joint range, too close to a
                singularity, or with no assembly.
        """
        form = self.compiled()
        if form is None:
            raise ModelError(
                type(self).__name__,
                "a NominalModel implements terms(delta, delta_dot) or compiled(); it has neither",
            )
        d, dd = vec3("delta", delta), vec3("delta_dot", delta_dot)
        status, terms = form.evaluate(d, dd)
        if status:
            raise self.status_error(status, d)
        return terms

    def mass_matrix(self, delta) -> np.ndarray:
        """(3, 3) M(delta) [kg m^2]."""
        return self.terms(delta, np.zeros(np.shape(delta))).mass_matrix

    def coriolis(self, delta, delta_dot) -> np.ndarray:
        """(3, 3) C(delta, delta_dot) [kg m^2 / s]."""
        return self.terms(delta, delta_dot).coriolis

    def gravity(self, delta) -> np.ndarray:
        """(3,) G(delta) [N m]."""
        return self.terms(delta, np.zeros(np.shape(delta))).gravity

    def bias(self, delta, delta_dot) -> np.ndarray:
        """(3,) h = C delta_dot + G [N m]."""
        t = self.terms(delta, delta_dot)
        return t.coriolis @ np.asarray(delta_dot, dtype=float) + t.gravity

    def inverse_dynamics(self, delta, delta_dot, delta_ddot) -> np.ndarray:
        """(3,) tau = M delta_ddot + C delta_dot + G [N m] (no friction or disturbance)."""
        t = self.terms(delta, delta_dot)
        rate = np.asarray(delta_dot, dtype=float)
        return t.mass_matrix @ vec3("delta_ddot", delta_ddot) + t.coriolis @ rate + t.gravity

    def inertia_bound(self, configurations: Iterable) -> float:
        """kappa0 = max |M(delta)|_2 over the given configurations [kg m^2] (Assumption 2)."""
        norms = [np.linalg.norm(self.mass_matrix(d), 2) for d in configurations]
        if not norms:
            raise ConfigError("configurations", "empty", "at least one (3,) delta to bound M over")
        return float(max(norms))


def kappa0_estimates(
    model: NominalModel | None = None, samples: int = 20000, seed: int = 0
) -> dict[str, float]:
    """The bound kappa0 >= |M|_2 (Assumption 2) over the paper's path and the workspace.

    Args:
        model: Nominal model (the paper's lumped one by default).
        samples: Random points drawn in the box [-0.2, 0.2]^2 x [-0.5, -0.25] m; the reachable
            ones are kept.
        seed: Seed of the draw.

    Returns:
        ``{"path": ..., "workspace": ...}`` [kg m^2]; the paper takes 0.1.
    """
    from delta_arc.dynamics.nominal.lumped import LumpedNominal
    from delta_arc.trajectory import Helix

    model = model or LumpedNominal()
    g = model.geometry
    path = Helix().joints(np.linspace(0.0, 10.0, 1001), g).delta
    rng = np.random.default_rng(seed)
    box = np.column_stack(
        [
            rng.uniform(-0.2, 0.2, samples),
            rng.uniform(-0.2, 0.2, samples),
            rng.uniform(-0.5, -0.25, samples),
        ]
    )
    reachable = g.inverse_kinematics(box[g.is_reachable(box)])
    if isinstance(model, LumpedNominal):  # batched: the whole workspace in one call
        mass = model.terms_batch(reachable, np.zeros_like(reachable)).mass_matrix
        workspace = float(np.linalg.norm(mass, 2, axis=(-2, -1)).max())
    else:
        workspace = model.inertia_bound(reachable)
    return {"path": model.inertia_bound(path), "workspace": workspace}
