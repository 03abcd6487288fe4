"""The paper's helix (section 5.2): p_d(t) = [r cos wt, r sin wt, -(depth + descent t)]."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from delta_arc import _validate as v
from delta_arc.trajectory.base import Trajectory


@dataclass(frozen=True)
class Helix(Trajectory):
    """The paper's path: ``p_d = [r cos(w t), r sin(w t), -(depth + descent t)]`` (section 5.1).

    The default descent is the paper's 0.02 / pi m/s; its sign (the depth grows) is the
    paper-notes reading of an ambiguous extraction.

    Attributes:
        radius: r [m].
        omega: w [rad/s].
        depth: Depth below the base at t = 0 [m] (positive down).
        descent: Rate at which the depth grows [m/s].
    """

    radius: float = 0.1
    omega: float = 1.0
    depth: float = 0.4
    descent: float = 0.02 / math.pi

    def __post_init__(self) -> None:
        v.non_negative("trajectory.radius", self.radius)
        v.finite("trajectory.omega", self.omega)
        v.positive("trajectory.depth", self.depth)
        v.finite("trajectory.descent", self.descent)

    def platform(self, t):
        """See `Trajectory.platform`."""
        t = np.asarray(t, dtype=float)
        r, w = self.radius, self.omega
        c, s = np.cos(w * t), np.sin(w * t)
        zeros = np.zeros_like(t)
        p = np.column_stack([r * c, r * s, -(self.depth + self.descent * t)])
        p_dot = np.column_stack([-r * w * s, r * w * c, np.full_like(t, -self.descent)])
        p_ddot = np.column_stack([-r * w * w * c, -r * w * w * s, zeros])
        return p, p_dot, p_ddot
