"""A user's controller, named by its file, sweeps on every executor like a built-in."""

import math
from pathlib import Path

import pytest

from delta_arc.studies import sweep

ROOT = Path(__file__).resolve().parents[2]
SLIDING_MODE = f"{ROOT / 'examples' / 'sliding_mode.py'}:SlidingMode"


@pytest.mark.parametrize("executor", ["serial", "process", "dask"])
def test_a_users_controller_sweeps_on_every_executor(tmp_path, executor):
    spec = sweep.SweepSpec(
        set={"controller.kind": SLIDING_MODE, "run.duration": 0.05},
        grid={"controller.k": [6.0, 12.0]},
    )
    # One worker: the process or Dask worker imports the user's file by name all the same (what
    # is checked); test_sweep compares the executors' tables with two workers each.
    result = sweep.run_sweep(spec, tmp_path / executor, executor=executor, max_workers=1)
    rows = result.table
    assert [row["status"] for row in rows] == ["ok", "ok"], rows
    assert [row["controller.k"] for row in rows] == [6.0, 12.0]
    torques = [row["max_abs_torque_nm"] for row in rows]
    assert all(math.isfinite(x) for x in torques) and torques[0] != torques[1]
