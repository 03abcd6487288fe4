"""A fixed set point: regulation instead of tracking."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from delta_arc import _validate as v
from delta_arc.trajectory.base import Trajectory


@dataclass(frozen=True)
class FixedPoint(Trajectory):
    """Hold the platform at one point.

    Attributes:
        point: (3,) platform position [m].
    """

    point: tuple[float, float, float] = (0.0, 0.0, -0.4)

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", tuple(v.vector("trajectory.point", self.point)))

    def platform(self, t):
        """See `Trajectory.platform`."""
        n = np.size(t)
        p = np.tile(np.asarray(self.point), (n, 1))
        return p, np.zeros((n, 3)), np.zeros((n, 3))
