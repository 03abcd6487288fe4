"""The examples run as a user runs them."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_the_python_api_example_runs_and_writes_the_usual_artefacts(tmp_path):
    out = tmp_path / "own"
    command = [sys.executable, str(ROOT / "examples" / "own_controller.py"), "--out", str(out)]
    done = subprocess.run(
        [*command, "--duration", "1.2", "--no-video"], capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "ARC: loop compiled" in done.stdout and "sliding mode: loop compiled" in done.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["controller"] == "sliding_mode" and not summary["diverged"]
    for name in ("log.npz", "run.rrd", "errors.png", "torques.png", "path_3d.png"):
        assert (out / name).is_file(), name
