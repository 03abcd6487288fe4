"""A run directory's in-memory log: bounded for the figures, whole on disk."""

from __future__ import annotations

import io

import numpy as np

import delta_arc as da
from delta_arc.outputs import run_dir
from delta_arc.outputs.progress import Progress
from delta_arc.sim.runlog import RunLog


def test_a_long_log_is_kept_decimated_for_the_figures_and_whole_on_disk(tmp_path, monkeypatch):
    scenario = da.load_scenario("paper").with_overrides(
        {"run.duration": 0.5, "run.control_rate_hz": 4000.0, "run.physics_dt": 0.00025}
    )
    rows = scenario.run.logged_rows()
    # Room for a fifth of the log: the figures get every 5th row.
    monkeypatch.setattr(run_dir, "KEEP_LOG_BYTES", run_dir._row_bytes(scenario) * rows / 5)
    stream = io.StringIO()
    display = Progress("simulate", run_dir.simulate_phases(da.Outputs(rrd=False, video=False)),
                       live=False, stream=stream)  # fmt: skip
    result, written = da.simulate_to_directory(
        scenario, tmp_path / "run", da.Outputs(rrd=False, video=False), display
    )
    assert result.log.meta["kept_every"] == 5
    assert len(result.log) == -(-rows // 5)
    assert "one logged row in 5" in stream.getvalue()
    on_disk = RunLog.load(written["log"])
    assert len(on_disk) == rows
    np.testing.assert_array_equal(result.log["tau"], on_disk["tau"][::5])
    for name in ("errors", "rho_hat", "torques", "path_3d"):
        assert written[name].stat().st_size > 1000


def test_a_log_that_fits_is_kept_whole(tmp_path):
    scenario = da.load_scenario("paper").with_overrides({"run.duration": 0.05})
    assert run_dir.kept_rows(scenario) >= scenario.run.logged_rows()
    result, written = da.simulate_to_directory(
        scenario, tmp_path / "run", da.Outputs(rrd=False, video=False)
    )
    assert "kept_every" not in result.log.meta
    assert len(result.log) == len(RunLog.load(written["log"])) == scenario.run.logged_rows()


def test_without_figures_or_video_no_log_is_kept(tmp_path):
    scenario = da.load_scenario("paper").with_overrides({"run.duration": 0.05})
    outputs = da.Outputs(rrd=False, video=False, figures=False)
    result, written = da.simulate_to_directory(scenario, tmp_path / "run", outputs)
    assert len(result.log) == 0
    assert len(RunLog.load(written["log"])) == scenario.run.logged_rows()
