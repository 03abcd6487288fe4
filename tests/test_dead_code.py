"""No dead code: vulture finds nothing unused in the package, its tests, scripts and examples."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_vulture_finds_no_unused_code():
    # Paths and whitelist in pyproject.toml [tool.vulture]; confidence 0: every finding counts.
    done = subprocess.run(
        [sys.executable, "-m", "vulture"], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stdout + done.stderr
