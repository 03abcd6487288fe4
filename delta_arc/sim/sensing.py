"""The sensing stage: what the controller sees of the plant's joints (``[sensing]``).

Between the plant and the controller, every control tick, in both loops and through the same
compiled kernel `sense`:

1. the true joint angles plus white noise (``angle_noise_std``, standard normals drawn per
   block by `Sensing.draw` from ``run.seed``, so both loops see the same numbers);
2. rounded to the encoder's resolution 2 pi / ``encoder_counts_per_rev`` (0 = off);
3. the rates: the true ones (``"measured"``), the finite difference of the measured angles over
   one control period (``"finite_difference"``; zero at the first tick), or that difference
   through a first-order low-pass at ``velocity_cutoff_hz`` (``"filtered"``, discretised
   exactly: ``v += (1 - exp(-2 pi fc dt)) (fd - v)``);
4. delayed by ``delay_ticks`` whole control periods: at tick k the controller sees the
   measurement of tick k - D (before the first D measurements exist, the first one).

With every setting off (the default) the measurement is the true state, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from delta_arc._jit import kernel
from delta_arc.sim.scenario import SensingSettings

#: Layout of the parameter array.
SENSE_PARAM_FIELDS = ("active", "noise_std", "quantum", "velocity", "alpha", "delay", "dt")
VELOCITY_CODES = {"measured": 0, "finite_difference": 1, "filtered": 2}
#: State before the delay ring: previous measured angles (3), filtered rates (3), ticks seen.
_RING = 7


@kernel
def sense(delta, rate, noise, sp, ss, delta_m, rate_m):  # pragma: no cover - compiled
    """One tick of the sensor: the measured angles and rates the controller sees.

    Args:
        delta: (3,) true joint angles [rad].
        rate: (3,) true joint rates [rad/s].
        noise: (3,) standard normal draws for this tick.
        sp: The parameter array (`SENSE_PARAM_FIELDS`).
        ss: The state array (`Sensing.initial_state`), updated.
        delta_m: (3,) out: the measured angles [rad].
        rate_m: (3,) out: the measured rates [rad/s].
    """
    if sp[0] == 0.0:  # the ideal sensor: the exact state, bit for bit
        for j in range(3):
            delta_m[j], rate_m[j] = delta[j], rate[j]
        return
    std, quantum, velocity, alpha, dt = sp[1], sp[2], sp[3], sp[4], sp[6]
    delay = int(sp[5])
    first = ss[6] == 0.0
    for j in range(3):
        a = delta[j]
        if std > 0.0:
            a += std * noise[j]
        if quantum > 0.0:
            a = math.floor(a / quantum + 0.5) * quantum
        if velocity == 0.0:
            v = rate[j]
        else:
            v = 0.0 if first else (a - ss[j]) / dt
            if velocity == 2.0:
                v = ss[3 + j] + alpha * (v - ss[3 + j])
                ss[3 + j] = v
        ss[j] = a
        delta_m[j], rate_m[j] = a, v
    if delay > 0:
        count = int(ss[6])
        if first:  # until D measurements exist the controller sees the first one
            for s in range(delay):
                for j in range(3):
                    ss[_RING + 6 * s + j] = delta_m[j]
                    ss[_RING + 6 * s + 3 + j] = rate_m[j]
        slot = _RING + 6 * (count % delay)
        for j in range(3):
            a, v = ss[slot + j], ss[slot + 3 + j]
            ss[slot + j], ss[slot + 3 + j] = delta_m[j], rate_m[j]
            delta_m[j], rate_m[j] = a, v
    ss[6] += 1.0


class Sensing:
    """The sensing stage of one run: parameters, state and the seeded noise.

    Args:
        settings: The ``[sensing]`` section.
        control_dt: The control period [s].
        seed: ``run.seed`` (the noise stream is its own: other draws of the seed are unchanged).
    """

    def __init__(self, settings: SensingSettings, control_dt: float, seed: int) -> None:
        self.settings = settings
        self.control_dt = float(control_dt)
        self.seed = int(seed)
        fc = settings.velocity_cutoff_hz
        params = np.array(
            [
                0.0 if settings.ideal else 1.0,
                settings.angle_noise_std,
                2 * math.pi / settings.encoder_counts_per_rev
                if settings.encoder_counts_per_rev
                else 0.0,
                float(VELOCITY_CODES[settings.velocity]),
                1.0 - math.exp(-2 * math.pi * fc * self.control_dt),
                float(settings.delay_ticks),
                self.control_dt,
            ]
        )
        params.setflags(write=False)
        self.params = params
        self.state = self.initial_state()
        self._noise = np.zeros((0, 3))
        self.reset()

    @property
    def ideal(self) -> bool:
        """Whether the controller sees the exact state."""
        return self.settings.ideal

    def initial_state(self) -> np.ndarray:
        """The (7 + 6 D,) state array at t0 (nothing measured yet)."""
        return np.zeros(_RING + 6 * self.settings.delay_ticks)

    def reset(self) -> None:
        """Restores the initial state and restarts the noise stream."""
        self.state = self.initial_state()
        self._rng = np.random.default_rng([self.seed, 1])

    def draw(self, n: int) -> np.ndarray:
        """(n, 3) standard normal draws for the next n ticks (zeros, undrawn, without noise)."""
        if self.settings.angle_noise_std > 0:
            return self._rng.standard_normal((n, 3))
        if self._noise.shape[0] < n:
            self._noise = np.zeros((n, 3))
        return self._noise[:n]

    def measure(self, delta: np.ndarray, rate: np.ndarray, noise: np.ndarray):
        """One tick in Python (the same kernel the compiled loop calls).

        Returns:
            ((3,) measured angles [rad], (3,) measured rates [rad/s]).
        """
        delta_m, rate_m = np.empty(3), np.empty(3)
        sense(delta, rate, noise, self.params, self.state, delta_m, rate_m)
        return delta_m, rate_m


__all__ = ["SENSE_PARAM_FIELDS", "VELOCITY_CODES", "Sensing", "sense"]
