"""examples/gym_random_search.py runs as a user runs it and improves on nothing it did not run."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("gymnasium")

ROOT = Path(__file__).resolve().parents[2]


def test_the_random_search_example_runs_beside_arc():
    command = [sys.executable, str(ROOT / "examples" / "gym_random_search.py")]
    args = ["--iterations", "2", "--directions", "1", "--seconds", "0.1"]
    done = subprocess.run([*command, *args], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    rows = re.findall(r"^(?:ARC alone|iteration +\d+) +return +(-?[\d.]+)", done.stdout, re.M)
    returns = [float(x) for x in rows]
    assert len(returns) == 3  # ARC alone, then each iteration
    best = re.search(r"best: .*return (-?[\d.]+) against ARC's (-?[\d.]+)", done.stdout)
    assert best is not None
    assert float(best[1]) == max(returns) and float(best[2]) == returns[0]
