"""Prints microseconds per evaluation of (M, C, G) for each nominal model, and the bound kappa0.

Each control tick evaluates the nominal model once, so this is the controller's main cost.
Targets (issue): PinocchioNominal <= 100 us, LumpedNominal <= 20 us on one core. Also the
compiled twin of the Pinocchio reduction (`PinocchioNominal.terms_compiled`, what the compiled
loop evaluates) and its largest difference from Pinocchio on these states.

Usage:
    python scripts/bench_nominal.py [--repeat N]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from delta_arc.dynamics.nominal import LumpedNominal, PinocchioNominal
from delta_arc.robot.geometry import DeltaGeometry


def per_call_us(terms, states, repeat: int) -> float:
    best = math.inf
    for _ in range(5):  # best of 5 rounds: the least disturbed by other load
        t0 = time.perf_counter()
        for _ in range(repeat):
            for delta, rate in states:
                terms(delta, rate)
        best = min(best, (time.perf_counter() - t0) / (repeat * len(states)))
    return best * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=200)
    args = parser.parse_args()
    geometry = DeltaGeometry()
    t = np.linspace(0.0, 10.0, 50)
    path = np.column_stack([0.1 * np.cos(t), 0.1 * np.sin(t), -(0.4 + 0.02 * t / math.pi)])
    rng = np.random.default_rng(0)
    states = [(d, rng.normal(size=3)) for d in geometry.inverse_kinematics(path)]
    models = [PinocchioNominal("lumped"), PinocchioNominal("distributed"), LumpedNominal()]
    print(f"{'model':>38} {'us per (M, C, G)':>17}")
    for model in models:
        print(f"{model.name:>38} {per_call_us(model.terms, states, args.repeat):17.1f}")
    for model in models[:2]:
        us = per_call_us(model.terms_compiled, states, args.repeat)
        gap = max(
            float(np.abs(a - b).max() / np.abs(b).max())
            for d, r in states
            for a, b in zip(model.terms_compiled(d, r), model.terms(d, r), strict=True)
        )
        print(f"{model.name + ' (compiled twin)':>38} {us:17.1f}   max rel. gap {gap:.1e}")
    samples = np.column_stack(
        [
            rng.uniform(-0.2, 0.2, 20000),
            rng.uniform(-0.2, 0.2, 20000),
            rng.uniform(-0.5, -0.25, 20000),
        ]
    )
    samples = samples[geometry.is_reachable(samples)]
    lumped = models[-1]
    dense_path = np.linspace(0.0, 10.0, 1001)
    path = np.column_stack(
        [0.1 * np.cos(dense_path), 0.1 * np.sin(dense_path), -(0.4 + 0.02 * dense_path / math.pi)]
    )
    kappa_path = lumped.inertia_bound(geometry.inverse_kinematics(path))
    batch = lumped.terms_batch(geometry.inverse_kinematics(samples), np.zeros((len(samples), 3)))
    kappa_ws = float(np.linalg.norm(batch.mass_matrix, 2, axis=(-2, -1)).max())
    print(
        f"kappa0 = max |M|: paper path {kappa_path:.4f}, "
        f"{len(samples)} workspace samples {kappa_ws:.4f} kg m^2 (paper takes 0.1)"
    )


if __name__ == "__main__":
    main()
