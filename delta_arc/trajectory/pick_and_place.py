"""A pick-and-place cycle: lift, move and lower with smooth (quintic) legs, then dwell."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from delta_arc import _validate as v
from delta_arc.errors import ConfigError
from delta_arc.trajectory.base import Trajectory


@dataclass(frozen=True)
class PickAndPlace(Trajectory):
    """A typical Delta task: pick at A, lift, carry over, lower to B, and back, periodically.

    Each leg (lift, carry, lower, pause) follows a quintic time scaling, so position, velocity
    and acceleration are continuous; one cycle goes A -> B -> A.

    Attributes:
        pick: (3,) pick point A [m].
        place: (3,) place point B [m].
        lift: Height of the carry above the higher of A and B [m].
        leg_time: Duration of each lift / carry / lower leg [s].
        dwell: Pause at A and at B [s].
    """

    pick: tuple[float, float, float] = (-0.1, 0.0, -0.45)
    place: tuple[float, float, float] = (0.1, 0.05, -0.45)
    lift: float = 0.05
    leg_time: float = 0.4
    dwell: float = 0.2
    _waypoints: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        a = v.vector("trajectory.pick", self.pick)
        b = v.vector("trajectory.place", self.place)
        object.__setattr__(self, "pick", tuple(a))
        object.__setattr__(self, "place", tuple(b))
        v.positive("trajectory.lift", self.lift)
        v.positive("trajectory.leg_time", self.leg_time)
        v.non_negative("trajectory.dwell", self.dwell)
        if np.allclose(a, b):
            raise ConfigError("trajectory.place", self.place, "a point other than the pick point")
        top = max(a[2], b[2]) + self.lift
        up_a, up_b = np.array([a[0], a[1], top]), np.array([b[0], b[1], top])
        # Legs of one cycle: (start, end, duration); a dwell is a leg that stays put.
        legs = [
            (a, a, self.dwell),
            (a, up_a, self.leg_time),
            (up_a, up_b, self.leg_time),
            (up_b, b, self.leg_time),
            (b, b, self.dwell),
            (b, up_b, self.leg_time),
            (up_b, up_a, self.leg_time),
            (up_a, a, self.leg_time),
        ]
        object.__setattr__(self, "_waypoints", legs)

    @property
    def period(self) -> float:
        """Duration of one A -> B -> A cycle [s]."""
        return 2 * self.dwell + 6 * self.leg_time

    def platform(self, t):
        """See `Trajectory.platform`."""
        t = np.asarray(t, dtype=float) % self.period
        p, p_dot, p_ddot = (np.zeros((t.size, 3)) for _ in range(3))
        legs = [leg for leg in self._waypoints if leg[2] > 0.0]
        starts = np.cumsum([0.0] + [duration for *_, duration in legs])
        # The leg of each time; a time the modulo leaves just past the last start's rounded
        # sum belongs to the last leg, at its end (tau clipped to 1).
        which = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(legs) - 1)
        for i, (a, b, duration) in enumerate(legs):
            mask = which == i
            tau = np.minimum((t[mask] - starts[i]) / duration, 1.0)
            s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
            ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration
            dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / duration**2
            delta = b - a
            p[mask] = a + s[:, None] * delta
            p_dot[mask] = ds[:, None] * delta
            p_ddot[mask] = dds[:, None] * delta
        return p, p_dot, p_ddot
