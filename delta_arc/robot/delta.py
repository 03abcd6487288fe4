"""The Delta robot as a `Robot`: its MJCF, with the closed forms as fast paths of the methods."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from delta_arc import _validate as v
from delta_arc.errors import UnassemblableConfiguration, UnreachablePoint
from delta_arc.robot import mjcf
from delta_arc.robot.base import Robot
from delta_arc.robot.geometry import DeltaGeometry


class DeltaRobot(Robot):
    """The paper's Delta (or another `DeltaGeometry`), from its generated MJCF.

    The generic methods of `Robot` hold, with closed forms behind them: `complete` assembles the
    chain from `mjcf.closed_chain_configuration`, `fk` / `fk_jacobian` / `ik` are the
    geometry's (`DeltaGeometry.forward_kinematics`, ``jacobian``, ``inverse_kinematics``). The
    Delta's model files carry their tuned settings, so they load as written.

    Args:
        variant: ``"distributed"`` (the true plant's masses) or ``"lumped"`` (the paper's).
        geometry: The robot's dimensions (the paper's by default).
        path: An explicit model file of that geometry instead of the committed one.
    """

    def __init__(
        self,
        variant: str = "distributed",
        geometry: DeltaGeometry | None = None,
        path: str | Path | None = None,
    ) -> None:
        self.variant = v.one_of("variant", variant, mjcf.VARIANTS)
        self.geometry = geometry or DeltaGeometry()
        path = Path(path) if path is not None else mjcf.model_path(variant, False, self.geometry)
        super().__init__(
            path,
            actuated=mjcf.ACTIVE_JOINTS,
            end_effector=mjcf.PLATFORM_SITE,
            keyframe=mjcf.HOME_KEY,
            constraint_settings="as-written",
            name=f"delta-{self.variant}",
        )

    def complete(self, q_act, qpos_guess: np.ndarray | None = None) -> np.ndarray:
        """The closed chain at active angles ``q_act`` (3,), in closed form (no Newton)."""
        delta = self._actuated_vector("q_act", q_act)
        config = mjcf.closed_chain_configuration(self.geometry, delta)
        return mjcf.qpos_from_configuration(self.model, config)

    def fk(self, q_act) -> np.ndarray:
        """(3,) platform centre at ``q_act`` [m] (closed form)."""
        return self.geometry.forward_kinematics(self._actuated_vector("q_act", q_act))

    def fk_jacobian(self, q_act) -> np.ndarray:
        """(3, 3) J with p_dot = J delta_dot (closed form)."""
        return self.geometry.jacobian(self._actuated_vector("q_act", q_act))

    def ik(self, point, q_guess=None) -> np.ndarray:
        """(3,) active angles that put the platform at ``point`` [m] (closed form).

        Raises:
            UnreachablePoint: Outside the workspace.
        """
        try:
            return self.geometry.inverse_kinematics(np.asarray(point, dtype=float))
        except UnassemblableConfiguration as exc:  # pragma: no cover - the geometry raises its own
            raise UnreachablePoint(point, exc.reason) from None
