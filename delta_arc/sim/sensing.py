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

With every setting off (the default) the measurement is the true state, bit for bit. Each of the
robot's n actuated joints has its own sensor with these settings.
"""

from __future__ import annotations

import math

import numpy as np

from delta_arc._jit import kernel
from delta_arc._validate import writable
from delta_arc.sim.scenario import SensingSettings

#: Layout of the parameter array.
SENSE_PARAM_FIELDS = ("active", "noise_std", "quantum", "velocity", "alpha", "delay", "dt")
VELOCITY_CODES = {"measured": 0, "finite_difference": 1, "filtered": 2}
#: State: previous measured angles (n), filtered rates (n), ticks seen, then the delay ring of
#: D slots of (angles, rates) (2 n each). Named offsets for n joints: `state_offsets`.


@kernel
def state_offsets(n):  # pragma: no cover - compiled
    """``(previous angles, filtered rates, ticks seen, ring)`` offsets in the state array."""
    return 0, n, 2 * n, 2 * n + 1


@kernel
def sense(delta, rate, noise, sp, ss, delta_m, rate_m):  # pragma: no cover - compiled
    """One tick of the sensor: the measured angles and rates the controller sees.

    Args:
        delta: (n,) true joint angles [rad].
        rate: (n,) true joint rates [rad/s].
        noise: (n,) standard normal draws for this tick.
        sp: The parameter array (`SENSE_PARAM_FIELDS`).
        ss: The state array (`Sensing.initial_state`), updated.
        delta_m: (n,) out: the measured angles [rad].
        rate_m: (n,) out: the measured rates [rad/s].
    """
    n = delta.shape[0]
    if sp[0] == 0.0:  # the ideal sensor: the exact state, bit for bit
        for j in range(n):
            delta_m[j], rate_m[j] = delta[j], rate[j]
        return
    std, quantum, velocity, alpha, dt = sp[1], sp[2], sp[3], sp[4], sp[6]
    delay = int(sp[5])
    prev, filt, seen, ring = state_offsets(n)
    first = ss[seen] == 0.0
    for j in range(n):
        a = delta[j]
        if std > 0.0:
            a += std * noise[j]
        if quantum > 0.0:
            a = math.floor(a / quantum + 0.5) * quantum
        if velocity == 0.0:
            v = rate[j]
        else:
            v = 0.0 if first else (a - ss[prev + j]) / dt
            if velocity == 2.0:
                v = ss[filt + j] + alpha * (v - ss[filt + j])
                ss[filt + j] = v
        ss[prev + j] = a
        delta_m[j], rate_m[j] = a, v
    if delay > 0:
        count = int(ss[seen])
        if first:  # until D measurements exist the controller sees the first one
            for s in range(delay):
                for j in range(n):
                    ss[ring + 2 * n * s + j] = delta_m[j]
                    ss[ring + 2 * n * s + n + j] = rate_m[j]
        slot = ring + 2 * n * (count % delay)
        for j in range(n):
            a, v = ss[slot + j], ss[slot + n + j]
            ss[slot + j], ss[slot + n + j] = delta_m[j], rate_m[j]
            delta_m[j], rate_m[j] = a, v
    ss[seen] += 1.0


class Sensing:
    """The sensing stage of one run: parameters, state and the seeded noise.

    Args:
        settings: The ``[sensing]`` section.
        control_dt: The control period [s].
        seed: ``run.seed`` (the noise stream is its own: other draws of the seed are unchanged).
        n: Number of actuated joints (sensors).
    """

    def __init__(self, settings: SensingSettings, control_dt: float, seed: int, n: int = 3) -> None:
        self.settings = settings
        self.n = int(n)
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
        self._noise = np.zeros((0, self.n))
        self.reset()

    @property
    def ideal(self) -> bool:
        """Whether the controller sees the exact state."""
        return self.settings.ideal

    def initial_state(self) -> np.ndarray:
        """The (2 n + 1 + 2 n D,) state array at t0 (nothing measured yet)."""
        return np.zeros(2 * self.n + 1 + 2 * self.n * self.settings.delay_ticks)

    def reset(self) -> None:
        """Restores the initial state and restarts the noise stream."""
        self.state = self.initial_state()
        self._rng = np.random.default_rng([self.seed, 1])

    def draw(self, ticks: int) -> np.ndarray:
        """(ticks, n) standard normal draws for the next ticks (zeros, undrawn, without noise)."""
        if self.settings.angle_noise_std > 0:
            return self._rng.standard_normal((ticks, self.n))
        if self._noise.shape[0] < ticks:
            self._noise = np.zeros((ticks, self.n))
        return self._noise[:ticks]

    def measure(self, delta: np.ndarray, rate: np.ndarray, noise: np.ndarray):
        """One tick in Python (the same kernel the compiled loop calls).

        Returns:
            ((n,) measured angles [rad], (n,) measured rates [rad/s]).
        """
        delta_m, rate_m = np.empty(self.n), np.empty(self.n)
        delta, rate = writable(delta), writable(rate)  # the compiled loop's argument types
        sense(delta, rate, noise, self.params, self.state, delta_m, rate_m)
        return delta_m, rate_m


__all__ = ["SENSE_PARAM_FIELDS", "VELOCITY_CODES", "Sensing", "sense"]
