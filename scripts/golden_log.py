"""The stored golden log of the paper scenario: write it, or print how far this machine is from it.

The golden log is the first 400 ticks (0.1 s) of the paper scenario with the closed-form nominal
model: the run the main branch hashed at commit c906c3f (before the sensing and actuation stages
existed); ``--write`` says how many channels still equal those hashes here.
``tests/sim/test_sensing.py`` compares a fresh run with it within a tolerance; this script prints
the measured differences that tolerance rests on, per logged channel, for the MuJoCo, numba and
CPU it runs on.

Usage:
    python scripts/golden_log.py              # the largest differences from the stored log
    NUMBA_CPU_NAME=generic python scripts/golden_log.py   # numba compiling for a generic CPU
    python scripts/golden_log.py --write      # store this machine's log (checks the old hashes)
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
from pathlib import Path

import mujoco
import numba
import numpy as np

from delta_arc.sim import runner
from delta_arc.sim import scenario as sc

DATA = Path(__file__).resolve().parent.parent / "tests" / "sim" / "data"
GOLDEN = DATA / "paper_lumped_400_ticks.npz"
HASHES = DATA / "ideal_loop_main_c906c3f.json"  # the SHA-256 of each channel at c906c3f


def golden_scenario(loop: str) -> sc.Scenario:
    """The paper scenario of the golden log, 0.1 s, on the given loop."""
    overrides = {"controller.nominal_model": "lumped", "run.duration": 0.1, "run.loop": loop}
    return sc.load("paper").with_overrides(overrides)


def channels() -> list[str]:
    """The channels stored (those the c906c3f hashes cover)."""
    return sorted(json.loads(HASHES.read_text())["loops"]["compiled"])


def differences(log, golden) -> dict[str, tuple[float, float]]:
    """Per channel: the largest absolute difference and it relative to the channel's range."""
    out = {}
    for name in channels():
        a, b = np.asarray(log[name], float), golden[name]
        diff = float(np.abs(a - b).max())
        scale = float(np.abs(b).max()) or 1.0
        out[name] = (diff, diff / scale)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", action="store_true", help="store this machine's log")
    args = parser.parse_args()
    where = (
        f"mujoco {mujoco.__version__}, numba {numba.__version__}, "
        f"NUMBA_CPU_NAME={os.environ.get('NUMBA_CPU_NAME', '(host)')}"
    )
    logs = {loop: runner.run(golden_scenario(loop)).log for loop in ("compiled", "python")}
    if args.write:
        hashes = json.loads(HASHES.read_text())["loops"]
        for loop, log in logs.items():
            same = [
                hashlib.sha256(np.ascontiguousarray(log[name], "<f8").tobytes()).hexdigest()
                == hashes[loop][name]
                for name in channels()
            ]
            print(f"{loop} loop: {sum(same)} of {len(same)} channels equal the c906c3f hashes")
        for name in channels():
            np.testing.assert_array_equal(logs["python"][name], logs["compiled"][name])
        arrays = {name: logs["compiled"][name] for name in channels()}
        np.savez_compressed(GOLDEN, recorded_on=np.array(where), **arrays)
        print(f"wrote {GOLDEN} ({where})")
        return
    with np.load(GOLDEN) as f:
        golden = {name: f[name] for name in f.files}
    print(f"differences from {GOLDEN.name} (recorded on {golden['recorded_on']}) on {where}")
    print(f"{'channel':>20} {'loop':>9} {'max |diff|':>11} {'rel. range':>11}")
    for loop, log in logs.items():
        for name, (diff, rel) in differences(log, golden).items():
            print(f"{name:>20} {loop:>9} {diff:11.3g} {rel:11.3g}")


if __name__ == "__main__":
    main()
