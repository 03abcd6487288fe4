"""Microseconds per evaluation of the compiled twins, timed inside a compiled loop.

What the compiled loop pays a tick for the nominal model, without Python's call overhead
(``scripts/bench_nominal.py`` times the same kernels through Python calls): the Delta's
Pinocchio default (``pin_model_terms``: closed-form completion, then the reduction) and the
generic twin (``robot_terms``: Newton on the loops from the keyframe, then the reduction) on the
five-bar and the Stewart platform, each over a path of 4000 states, the fastest of ``--repeats``.

Usage:
    python scripts/bench_twin.py [--repeats 15]
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np

import delta_arc as da
from delta_arc.robot.geometry import HOME_DELTA
from delta_arc.sim.runner import build_nominal

STATES = 4000


def loop_over(terms):
    """A compiled loop calling ``terms`` once per state, as the block does once per tick."""

    @numba.njit
    def loop(qs, rates, fparams, iparams):  # pragma: no cover - compiled
        n = qs.shape[1]
        mass, cor, grav = np.empty((n, n)), np.empty((n, n)), np.empty(n)
        total = 0.0
        for k in range(qs.shape[0]):
            terms(qs[k], rates[k], fparams, iparams, mass, cor, grav)
            total += mass[0, 0]
        return total

    return loop


def path(home: np.ndarray, amplitude: float) -> tuple[np.ndarray, np.ndarray]:
    """(STATES, n) positions around ``home`` and rates, each joint on its own phase."""
    n = len(home)
    phase = np.outer(np.arange(STATES) * 0.003, np.ones(n)) + np.arange(n)
    return home + amplitude * np.sin(phase), 0.5 * np.cos(phase)


def time_model(name: str, form, qs: np.ndarray, rates: np.ndarray, repeats: int) -> None:
    loop = loop_over(form.terms)
    loop(qs, rates, form.fparams, form.iparams)  # compiles (or loads) the loop
    best = min(_timed(loop, qs, rates, form) for _ in range(repeats))
    print(f"{name:>40}: {best / len(qs) * 1e6:6.2f} us per evaluation")


def _timed(loop, qs, rates, form) -> float:
    start = time.perf_counter()
    loop(qs, rates, form.fparams, form.iparams)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15, help="timed passes (the fastest)")
    args = parser.parse_args()
    delta = build_nominal(da.load_scenario("paper")).compiled()
    qs, rates = path(np.full(3, HOME_DELTA), 0.15)
    time_model("Delta, pinocchio-lumped (pin_model_terms)", delta, qs, rates, args.repeats)
    for name, amplitude in (("five_bar", 0.2), ("stewart", 0.01)):
        robot = da.load_scenario(name).robot_settings.build()
        form = da.PinocchioNominal(robot).compiled()
        qs, rates = path(np.asarray(robot.home, float), amplitude)
        time_model(f"{name} (robot_terms)", form, qs, rates, args.repeats)


if __name__ == "__main__":
    main()
