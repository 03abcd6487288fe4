"""Prints microseconds per (M, C, G) of the Pinocchio reduced model of each shipped robot.

For each robot: Pinocchio in Python (`PinocchioNominal.terms`) and its compiled twin (the kernel
the compiled loop calls, timed in a compiled loop, so without Python's call overhead), the
twin's largest relative gap from Pinocchio, and the number of Newton-completed joints. The
Delta appears twice: its fast path (closed-form completion) and read as any robot would be
(Newton on its six loops). The machine is shared: compare rows of one run, not raw figures.

Usage:
    python scripts/bench_reduced_models.py [--repeat N]
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numba
import numpy as np

from delta_arc.dynamics.nominal import PinocchioNominal
from delta_arc.robot import DeltaRobot, Robot

MODELS = Path(__file__).resolve().parents[1] / "models"


@numba.njit(cache=True)
def _loop(terms, qs, rates, fparams, iparams, mass, cor, grav, repeat):  # pragma: no cover
    status = 0
    for _ in range(repeat):
        for k in range(qs.shape[0]):
            status |= terms(qs[k], rates[k], fparams, iparams, mass, cor, grav)
    return status


def _best(fn, rounds: int = 5) -> float:
    best = math.inf
    for _ in range(rounds):  # best of: the least disturbed by other load
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=200)
    args = parser.parse_args()
    cases = [
        ("delta (closed form)", DeltaRobot("distributed"), 0.3),
        ("delta (as any robot)", Robot.from_mjcf(MODELS / "delta.xml"), 0.3),
        ("five-bar", Robot.from_mjcf(MODELS / "five_bar.xml"), 0.3),
        ("stewart (6-UPS)", Robot.from_mjcf(MODELS / "stewart.xml"), 0.02),
    ]
    print(
        f"{'robot':>22} {'n':>2} {'nv':>3} {'pinocchio us':>13} {'twin us':>8} {'max rel gap':>12}"
    )
    for name, robot, spread in cases:
        model = PinocchioNominal(robot)
        rng = np.random.default_rng(0)
        n = robot.n_actuated
        qs = robot.home + rng.uniform(-spread, spread, (50, n))
        rates = rng.uniform(-1.0, 1.0, (50, n))
        py = _best(lambda: [model.terms(q, r) for q, r in zip(qs, rates, strict=True)], 3)  # noqa: B023
        form = model.compiled()
        out = np.empty((n, n)), np.empty((n, n)), np.empty(n)
        args_ = (form.terms, qs, rates, form.fparams, form.iparams, *out)
        if _loop(*args_, 1):
            raise SystemExit(f"{name}: the twin refused a sampled state")
        twin = _best(lambda: _loop(*args_, args.repeat))  # noqa: B023
        gap = max(
            float(np.abs(a - b).max() / np.abs(b).max())
            for q, r in zip(qs[:10], rates[:10], strict=True)
            for a, b in zip(model.terms_compiled(q, r), model.terms(q, r), strict=True)
        )
        print(
            f"{name:>22} {n:2d} {robot.model.nv:3d} {py / len(qs) * 1e6:13.1f} "
            f"{twin / (args.repeat * len(qs)) * 1e6:8.2f} {gap:12.1e}"
        )


if __name__ == "__main__":
    main()
