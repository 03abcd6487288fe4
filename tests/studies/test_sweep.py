import csv
import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from delta_arc.cli import main
from delta_arc.errors import ConfigError, DeltaArcError, UnknownNameError
from delta_arc.studies import sweep

# ~0.02 s of wall time per point: 0.03 s simulated at 4 kHz with two physics steps per tick.
FAST = {"run.duration": 0.03, "run.control_rate_hz": 4000, "run.physics_dt": 0.00025}
FAST_CLI = [arg for key, value in FAST.items() for arg in ("--set", f"{key}={value}")]
GRID_2X2 = {"uncertainty.dm": [0.0, 0.8], "uncertainty.dfe": [0.0, 0.8]}


def without_wall_clock(table):
    """Rows without the columns that depend on the machine's load (see WALL_CLOCK_COLUMNS)."""
    return [{k: v for k, v in row.items() if k not in sweep.WALL_CLOCK_COLUMNS} for row in table]


def csv_rows(path):
    with open(path, newline="") as f:
        return without_wall_clock(list(csv.DictReader(f)))


@pytest.fixture(scope="module")
def tiny_spec():
    return sweep.SweepSpec(set=FAST, grid=GRID_2X2)


@pytest.fixture(scope="module")
def serial_result(tiny_spec, tmp_path_factory):
    return sweep.run_sweep(tiny_spec, tmp_path_factory.mktemp("serial"), executor="serial")


# --- the spec ------------------------------------------------------------------------------------


def test_grid_expands_to_the_cartesian_product_last_key_fastest(tiny_spec):
    points = tiny_spec.expand()
    assert len(tiny_spec) == len(points) == 4
    assert [tuple(p.values.values()) for p in points] == [
        (0.0, 0.0),
        (0.0, 0.8),
        (0.8, 0.0),
        (0.8, 0.8),
    ]
    assert [p.point_id[:5] for p in points] == ["0000-", "0001-", "0002-", "0003-"]
    assert all(p.scenario.run.duration == 0.03 for p in points)
    assert points[2].scenario.uncertainty.dm == 0.8 and points[2].scenario.uncertainty.dfe == 0.0


def test_point_id_is_stable_and_changes_with_the_scenario(tiny_spec):
    ids = [p.point_id for p in tiny_spec.expand()]
    assert ids == [p.point_id for p in sweep.SweepSpec(set=FAST, grid=GRID_2X2).expand()]
    longer = tiny_spec.extended(set={"run.duration": 0.05})
    assert not set(ids) & {p.point_id for p in longer.expand()}


def test_points_are_crossed_with_the_grid():
    spec = sweep.SweepSpec(
        set=FAST,
        grid={"uncertainty.dm": [0.0, 0.8]},
        points=[{"controller.gamma": 1.87}, {"controller.gamma": 27.14}],
    )
    assert spec.swept_keys == ("uncertainty.dm", "controller.gamma")
    values = [tuple(p.values.values()) for p in spec.expand()]
    assert values == [(0.0, 1.87), (0.8, 1.87), (0.0, 27.14), (0.8, 27.14)]


def test_invalid_grid_key_is_refused_with_the_valid_keys():
    with pytest.raises(UnknownNameError) as info:
        sweep.SweepSpec(grid={"uncertainty.dmm": [0.0, 0.8]})
    assert info.value.name == "uncertainty.dmm"
    assert "uncertainty.dm" in info.value.valid and "uncertainty.dfe" in info.value.valid
    with pytest.raises(UnknownNameError, match="valid: "):
        sweep.SweepSpec(grid={"nosection.x": [1]})
    with pytest.raises(UnknownNameError, match="controller.gamma"):
        sweep.SweepSpec(points=[{"controller.gama": 1.0}])
    with pytest.raises(UnknownNameError, match="run.duration"):
        sweep.SweepSpec(set={"run.duraton": 1.0})


def test_cli_refuses_an_invalid_grid_key_in_one_line(tmp_path, capsys):
    code = main(["sweep", "--grid", "uncertainty.dmm=0,0.8", "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "uncertainty.dmm" in err and "uncertainty.dm," in err
    assert not (tmp_path / "s").exists()


def test_bad_value_fails_before_any_point_runs(tmp_path):
    spec = sweep.SweepSpec(set=FAST, grid={"uncertainty.dm": [0.0, -0.5]})
    with pytest.raises(ConfigError) as info:
        sweep.run_sweep(spec, tmp_path / "s", executor="serial")
    assert info.value.field == "uncertainty.dm" and info.value.value == -0.5
    assert not (tmp_path / "s").exists()
    rate = sweep.SweepSpec(set=FAST, grid={"run.control_rate_hz": [4000, 3000]})
    with pytest.raises(ConfigError, match="run.control_rate_hz"):
        rate.expand()


def test_ill_formed_grids_and_points_are_refused():
    with pytest.raises(ConfigError, match="non-empty list"):
        sweep.SweepSpec(grid={"uncertainty.dm": 0.8})
    with pytest.raises(ConfigError, match="non-empty list"):
        sweep.SweepSpec(grid={"uncertainty.dm": []})
    with pytest.raises(ConfigError, match="both"):
        sweep.SweepSpec(grid={"uncertainty.dm": [0.0]}, points=[{"uncertainty.dm": 0.8}])
    same = sweep.SweepSpec(points=[{"controller.gamma": 2}, {"controller.gamma": 2.0}])
    with pytest.raises(ConfigError, match="same scenario"):
        same.expand()


def test_spec_file_with_a_relative_base_and_dotted_keys(tmp_path):
    (tmp_path / "base.toml").write_text('[controller]\nkind = "nominal"\n')
    (tmp_path / "spec.toml").write_text(
        'base = "base.toml"\n'
        "[set]\n"
        "run.duration = 0.5\n"  # TOML's bare dotted key: a nested table
        "[grid]\n"
        '"uncertainty.dm" = [0, 0.4]\n'
        "[[points]]\n"
        '"controller.a" = 3.0\n'
        "[outputs]\n"
        "save_logs = true\n"
    )
    spec = sweep.load_spec(tmp_path / "spec.toml")
    assert spec.name == "spec" and spec.save_logs and not spec.figures
    points = spec.expand()
    assert [p.values["uncertainty.dm"] for p in points] == [0.0, 0.4]
    assert all(p.scenario.controller.kind == "nominal" for p in points)
    assert all(p.scenario.run.duration == 0.5 for p in points)
    (tmp_path / "bad.toml").write_text('[grid]\n"uncertainty.dm" = [0]\n[plot]\nx = 1\n')
    with pytest.raises(UnknownNameError, match="grid, points, outputs"):
        sweep.load_spec(tmp_path / "bad.toml")


def test_shipped_specs_expand_to_the_papers_points():
    assert {"figure6", "table2_gammas"} <= set(sweep.shipped_specs())
    figure6 = sweep.load_spec("figure6").expand()
    assert len(figure6) == 25 and len({p.point_id for p in figure6}) == 25
    assert {p.values["uncertainty.dm"] for p in figure6} == {0.0, 0.2, 0.4, 0.6, 0.8}
    gammas = [p.scenario.controller.gamma for p in sweep.load_spec("table2_gammas").expand()]
    assert gammas == [1.87, 3.51, 6.78, 12.54, 27.14]
    with pytest.raises(UnknownNameError, match="figure6"):
        sweep.load_spec("figure99")


def test_grid_option_values_split_on_top_level_commas():
    assert sweep.parse_grid_option("uncertainty.dm=0,0.4,0.8") == ("uncertainty.dm", [0, 0.4, 0.8])
    assert sweep.parse_grid_option("controller.kind=arc,pd") == ("controller.kind", ["arc", "pd"])
    key, values = sweep.parse_grid_option("initial.delta=[0.3,0.3,0.3], [0.4,0.4,0.4]")
    assert key == "initial.delta" and values == [[0.3, 0.3, 0.3], [0.4, 0.4, 0.4]]
    with pytest.raises(ConfigError, match="grid="):
        sweep.parse_grid_option("uncertainty.dm")


# --- running -------------------------------------------------------------------------------------


def test_same_sweep_gives_identical_tables_on_every_executor(tiny_spec, serial_result, tmp_path):
    process = sweep.run_sweep(tiny_spec, tmp_path / "process", executor="process", max_workers=2)
    dask = sweep.run_sweep(tiny_spec, tmp_path / "dask", executor="dask", max_workers=2)
    reference = without_wall_clock(serial_result.table)
    assert [row["status"] for row in reference] == ["ok"] * 4
    assert [row["point_id"] for row in reference] == sorted(row["point_id"] for row in reference)
    rho = [row["max_rho_hat"] for row in reference]
    assert len(set(rho)) == 4 and all(math.isfinite(x) for x in rho)  # four distinct runs
    for result in (process, dask):
        assert result.columns == serial_result.columns
        assert without_wall_clock(result.table) == reference
        assert csv_rows(result.paths["csv"]) == csv_rows(serial_result.paths["csv"])
        parquet = pq.read_table(result.paths["parquet"]).drop_columns(sweep.WALL_CLOCK_COLUMNS)
        assert parquet.to_pylist() == reference


def test_table_has_the_swept_values_status_and_every_metric(serial_result):
    assert serial_result.columns[:5] == (
        "point_id",
        "uncertainty.dm",
        "uncertainty.dfe",
        "status",
        "error",
    )
    for metric in ("max_rho_hat", "max_joint_error_rad", "diverged", *sweep.WALL_CLOCK_COLUMNS):
        assert metric in serial_result.columns
    assert serial_result.counts() == {"ok": 4, "diverged": 0, "failed": 0, "interrupted": 0}
    np.testing.assert_array_equal(serial_result.column("uncertainty.dm"), [0.0, 0.0, 0.8, 0.8])
    assert np.isnan(serial_result.column("rms_joint_error_rad_after_1s")).all()  # none after 1 s
    for row in serial_result.table:
        summary = json.loads(
            (serial_result.out_dir / "points" / row["point_id"] / "summary.json").read_text()
        )
        assert summary["max_rho_hat"] == row["max_rho_hat"]


def test_grid_pivots_a_metric_over_two_swept_keys(serial_result):
    xs, ys, z = serial_result.grid("max_rho_hat", x="uncertainty.dm", y="uncertainty.dfe")
    np.testing.assert_array_equal(xs, [0.0, 0.8])
    np.testing.assert_array_equal(ys, [0.0, 0.8])
    assert z.shape == (2, 2)
    for row in serial_result.table:
        j = list(ys).index(row["uncertainty.dfe"])
        i = list(xs).index(row["uncertainty.dm"])
        assert z[j, i] == row["max_rho_hat"]
    with pytest.raises(ConfigError, match="uncertainty.dfe"):
        serial_result.grid("max_rho_hat", x="uncertainty.dm", y="status")
    _, _, only = serial_result.grid(
        "max_rho_hat", x="uncertainty.dm", y="status", where={"uncertainty.dfe": 0.8}
    )
    np.testing.assert_array_equal(only[0], z[1])


def test_resume_runs_only_the_missing_points(tiny_spec, serial_result, tmp_path):
    out = tmp_path / "resume"
    first = sweep.run_sweep(tiny_spec, out, executor="serial")
    missing = first.table[2]["point_id"]
    (out / "points" / missing / "summary.json").unlink()
    kept = {
        row["point_id"]: (out / "points" / row["point_id"] / "summary.json").stat().st_mtime_ns
        for row in first.table
        if row["point_id"] != missing
    }
    resumed = sweep.run_sweep(tiny_spec, out, executor="serial", resume=True)
    assert resumed.ran == (missing,)
    assert set(resumed.skipped) == set(kept)
    for point_id, mtime in kept.items():
        assert (out / "points" / point_id / "summary.json").stat().st_mtime_ns == mtime
    assert without_wall_clock(resumed.table) == without_wall_clock(serial_result.table)
    again = sweep.run_sweep(tiny_spec, out, executor="serial", resume=True)
    assert again.ran == () and len(again.table) == 4


def _contents(directory):
    return {
        str(p.relative_to(directory)): p.read_bytes() if p.is_file() else None
        for p in sorted(directory.rglob("*"))
    }


def test_a_second_sweep_into_a_directory_in_use_is_refused_and_changes_nothing(tiny_spec, tmp_path):
    out = tmp_path / "busy"
    sweep.run_sweep(tiny_spec, out, executor="serial")
    before = _contents(out)
    with sweep._DirectoryLock(out) as held:  # as another sweep holds it while it runs
        held.acquire()
        for resume in (False, True):
            with pytest.raises(DeltaArcError, match="another sweep is running there"):
                sweep.run_sweep(tiny_spec, out, executor="serial", resume=resume)
    assert _contents(out) == before
    again = sweep.run_sweep(tiny_spec, out, executor="serial", resume=True)  # released
    assert again.ran == () and len(again.table) == 4


def test_two_sweeps_racing_into_a_fresh_directory_leave_one_complete_sweep(
    tiny_spec, tmp_path, monkeypatch
):
    out = tmp_path / "fresh"
    original = sweep._make_dir
    other = sweep._DirectoryLock(out)

    def the_other_sweep_gets_there_first(path):
        original(path)
        other.acquire()  # between this sweep's mkdir and its lock

    monkeypatch.setattr(sweep, "_make_dir", the_other_sweep_gets_there_first)
    with pytest.raises(DeltaArcError, match="another sweep is running there"):
        sweep.run_sweep(tiny_spec, out, executor="serial")
    assert list(out.iterdir()) == []  # refused before it wrote anything
    other.release()
    monkeypatch.setattr(sweep, "_make_dir", original)
    assert len(sweep.run_sweep(tiny_spec, out, executor="serial").table) == 4


def test_failing_point_is_recorded_and_the_sweep_goes_on(tmp_path):
    # A radius of 1 m passes the scenario's checks, but the runner refuses the unreachable path.
    spec = sweep.SweepSpec(set=FAST, grid={"trajectory.radius": [0.1, 1.0, 0.05]})
    result = sweep.run_sweep(spec, tmp_path / "s", executor="serial")
    assert [row["status"] for row in result.table] == ["ok", "failed", "ok"]
    failed = result.table[1]
    assert failed["error"].startswith("UnreachablePath") and failed["max_rho_hat"] is None
    point_dir = tmp_path / "s" / "points" / failed["point_id"]
    assert "Traceback" in json.loads((point_dir / "failed.json").read_text())["traceback"]
    assert not (point_dir / "summary.json").exists()
    with pytest.raises(DeltaArcError, match="no log"):
        result.log(failed)
    retried = sweep.run_sweep(spec, tmp_path / "s", executor="serial", resume=True)
    assert retried.ran == (failed["point_id"],)  # a failed point is not done


def test_worker_exception_is_recorded_as_failed(tmp_path, monkeypatch):
    calls = []

    def flaky(scenario, keep_log=False):
        calls.append(scenario["uncertainty"]["dm"])
        if scenario["uncertainty"]["dm"] == 0.4:
            raise RuntimeError("boom")
        return original(scenario, keep_log)

    original = sweep.run_point
    monkeypatch.setattr(sweep, "run_point", flaky)
    spec = sweep.SweepSpec(set=FAST, grid={"uncertainty.dm": [0.0, 0.4, 0.8]})
    result = sweep.run_sweep(spec, tmp_path / "s", executor="serial")
    assert calls == [0.0, 0.4, 0.8]
    assert [row["status"] for row in result.table] == ["ok", "failed", "ok"]
    assert result.table[1]["error"] == "RuntimeError: boom"


def test_cli_sweep_grid_writes_csv_and_parquet_and_records_divergence(tmp_path, capsys):
    out = tmp_path / "cli"
    # At 1 kHz the paper's gains chatter: the torque passes run.max_torque within ~15 ms.
    code = main(
        [
            "sweep",
            "--grid",
            "run.control_rate_hz=4000,1000",
            "--grid",
            "uncertainty.dfe=0,0.8",
            "--set",
            "run.duration=0.05",
            "--set",
            "run.physics_dt=0.00025",
            "--executor",
            "serial",
            "--out",
            str(out),
        ]
    )
    captured = capsys.readouterr()
    assert code == 0  # diverged points ran: their status is data
    assert "2 ok, 2 diverged, 0 failed" in captured.out and "results.parquet" in captured.out
    rows = list(csv.DictReader(open(out / "results.csv", newline="")))
    assert [r["run.control_rate_hz"] for r in rows] == ["4000.0", "4000.0", "1000.0", "1000.0"]
    assert [r["status"] for r in rows] == ["ok", "ok", "diverged", "diverged"]
    assert all("torque" in r["divergence_reason"] for r in rows[2:])
    table = pq.read_table(out / "results.parquet")
    assert table.column("status").to_pylist() == ["ok", "ok", "diverged", "diverged"]
    assert table.column("max_rho_hat").type == "double"
    for row in rows[2:]:  # a diverged point is done: resume does not rerun it
        assert (out / "points" / row["point_id"] / "summary.json").is_file()


def test_cli_exit_status_is_1_when_a_point_failed(tmp_path, capsys):
    code = main(
        [
            "sweep",
            "--grid",
            "trajectory.radius=0.1,1.0",
            *FAST_CLI,
            "--executor",
            "serial",
            "--quiet",
            "--out",
            str(tmp_path / "s"),
        ]
    )
    assert code == 1
    assert "1 points failed" in capsys.readouterr().err


def test_save_logs_and_figures_come_back_from_the_workers(tmp_path):
    from delta_arc.sim.runlog import RunLog

    spec = sweep.SweepSpec(
        set=FAST,
        grid={"uncertainty.dm": [0.0, 0.8]},
        save_logs=True,
        figures=True,
    )
    result = sweep.run_sweep(spec, tmp_path / "s", executor="process", max_workers=2)
    for row in result.table:
        point_dir = tmp_path / "s" / "points" / row["point_id"]
        log = result.log(row)
        assert log.size == 120 and log.meta["summary"]["max_rho_hat"] == row["max_rho_hat"]
        assert RunLog.load(point_dir / "log.npz").size == 120
        assert (point_dir / "errors.png").stat().st_size > 5000
    (tmp_path / "s" / "points" / result.table[0]["point_id"] / "log.npz").unlink()
    resumed = sweep.run_sweep(spec, tmp_path / "s", executor="serial", resume=True)
    assert resumed.ran == (result.table[0]["point_id"],)  # a point lacking its log is not done


def test_ctrl_c_keeps_the_finished_points_and_exits_130(tmp_path, monkeypatch, capsys):
    original = sweep.run_point

    def interrupted_at_the_second_point(scenario, keep_log=False):
        if scenario["uncertainty"]["dm"] == 0.4:
            raise KeyboardInterrupt
        return original(scenario, keep_log)

    monkeypatch.setattr(sweep, "run_point", interrupted_at_the_second_point)
    spec = sweep.SweepSpec(set=FAST, grid={"uncertainty.dm": [0.0, 0.4, 0.8]})
    result = sweep.run_sweep(spec, tmp_path / "s", executor="serial")
    assert result.interrupted and len(result.table) == 1 and len(result.not_run) == 2
    assert [row is not None for row in result.rows_in_spec_order()] == [True, False, False]
    assert len(csv_rows(result.paths["csv"])) == 1
    argv = ["sweep", "--grid", "uncertainty.dm=0,0.4,0.8", *FAST_CLI, "--executor", "serial"]
    assert main([*argv, "--quiet", "--out", str(tmp_path / "cli")]) == 130
    assert "interrupted" in capsys.readouterr().err
    monkeypatch.setattr(sweep, "run_point", original)
    resumed = sweep.run_sweep(spec, tmp_path / "cli", executor="serial", resume=True)
    assert len(resumed.ran) == 2 and resumed.counts()["ok"] == 3
