"""Rerunning a run directory from its scenario.toml, and exporting logs and tables."""

import csv
import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from delta_arc.cli import main
from delta_arc.outputs import rerun as rr
from delta_arc.outputs.export import export, read_table
from delta_arc.outputs.run_dir import Outputs, simulate_to_directory
from delta_arc.sim import scenario as sc
from delta_arc.sim.runlog import RunLog

# 0.03 s at 4 kHz with two physics steps per tick: a few hundredths of a second per run.
FAST = {"run.duration": 0.03, "run.control_rate_hz": 4000, "run.physics_dt": 0.00025}
FAST_CLI = [arg for key, value in FAST.items() for arg in ("--set", f"{key}={value}")]
QUIET = ["--no-video", "--no-rrd", "--no-figures", "--quiet"]
NO_ARTEFACTS = Outputs(figures=False, rrd=False)


@pytest.fixture(scope="module")
def arc_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("arc") / "run"
    simulate_to_directory(sc.load("paper").with_overrides(FAST), out, NO_ARTEFACTS)
    return out


@pytest.fixture(scope="module")
def pd_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("pd") / "run"
    scenario = sc.load("paper").with_overrides({**FAST, "controller.kind": "pd"})
    simulate_to_directory(scenario, out, NO_ARTEFACTS)
    return out


def test_every_run_directory_holds_its_resolved_scenario(arc_run):
    loaded = sc.load(arc_run / "scenario.toml")
    assert loaded == sc.load("paper").with_overrides(FAST)


def test_rerun_gives_the_same_log_bit_for_bit(arc_run, tmp_path):
    done = rr.rerun(arc_run, tmp_path / "again", NO_ARTEFACTS)
    before, after = RunLog.load(arc_run), RunLog.load(tmp_path / "again")
    assert before.size == after.size > 0
    for name in before.arrays:
        np.testing.assert_array_equal(after[name], before[name], err_msg=name)  # nan == nan
    assert done.differences == ()  # same machine, same versions


def test_rerun_applies_set_and_writes_the_changed_scenario(arc_run, tmp_path, capsys):
    out = tmp_path / "g3"
    code = main(["rerun", str(arc_run), "--out", str(out), "--set", "controller.gamma=3", *QUIET])
    assert code == 0
    assert sc.load(out / "scenario.toml").controller.gamma == 3.0
    assert json.loads((out / "summary.json").read_text())["gamma"] == 3.0


def test_rerun_reports_a_version_difference(arc_run, tmp_path, capsys):
    old = tmp_path / "old"
    old.mkdir()
    for name in ("scenario.toml", "log.npz"):
        (old / name).write_bytes((arc_run / name).read_bytes())
    summary = json.loads((arc_run / "summary.json").read_text())
    summary["provenance"]["libraries"]["numba"] = "0.1.0"
    (old / "summary.json").write_text(json.dumps(summary))
    assert main(["rerun", str(old), "--out", str(tmp_path / "new"), *QUIET]) == 0
    err = capsys.readouterr().err
    assert "versions differ from the original run (numba 0.1.0 -> " in err


def test_a_run_directory_without_scenario_toml_is_refused_in_one_line(arc_run, tmp_path, capsys):
    old = tmp_path / "old"
    old.mkdir()
    (old / "log.npz").write_bytes((arc_run / "log.npz").read_bytes())
    assert main(["rerun", str(old), "--out", str(tmp_path / "new")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "holds no scenario.toml" in err and "older" in err
    assert not (tmp_path / "new").exists()


def test_a_run_with_a_python_controller_object_is_not_rerun_as_its_scenario(tmp_path):
    from delta_arc.control import PDGravity
    from delta_arc.dynamics.nominal import LumpedNominal
    from delta_arc.errors import InputFileError

    scenario = sc.load("paper").with_overrides(FAST)
    out = tmp_path / "obj"
    controller = PDGravity(LumpedNominal(scenario.robot()))
    simulate_to_directory(scenario, out, NO_ARTEFACTS, controller=controller)
    with pytest.raises(InputFileError, match="passed as an object from Python"):
        rr.run_scenario(out)


def test_log_columns_carry_units_and_one_column_per_joint(arc_run):
    frame = RunLog.load(arc_run).to_pandas()
    log = RunLog.load(arc_run)
    assert len(frame) == log.size
    assert list(frame.columns[:4]) == ["t [s]", "delta_1 [rad]", "delta_2 [rad]", "delta_3 [rad]"]
    assert {"tau_3 [N m]", "rho_hat [-]", "platform_pos_z [m]"} <= set(frame.columns)
    np.testing.assert_array_equal(frame["tau_2 [N m]"].to_numpy(), log["tau"][:, 1])
    assert not any(c.startswith("qpos") for c in frame.columns)


def test_columns_follow_the_logs_own_widths():
    log = RunLog.allocate(4, nq=7, n=5)  # a five-joint robot
    log.arrays["delta"][:] = 0.0
    log.size = 4
    names = list(log.columns(qpos=True))
    assert [n for n in names if n.startswith("delta_") and n.endswith("[rad]")][:5] == [
        f"delta_{i} [rad]" for i in range(1, 6)
    ]
    assert "qpos_7" in names and "rho_hat [-]" not in names  # nan throughout: not logged


def test_a_non_adaptive_controllers_log_has_no_empty_signal_columns(pd_run):
    log = RunLog.load(pd_run)
    assert log.controller_signals() == []
    assert not any("rho_hat" in c or "gamma_bound" in c for c in log.columns())


def test_export_csv_and_parquet_read_back_exactly(arc_run, tmp_path):
    log = RunLog.load(arc_run)
    csv_path = export(arc_run, "csv", tmp_path / "log.csv")
    parquet_path = export(arc_run, out=tmp_path / "log.parquet")  # the format from the suffix
    with open(csv_path, newline="") as f:
        rows = list(csv.reader(f))
    header, values = rows[0], np.array(rows[1:], dtype=float)
    assert header == list(log.columns())
    np.testing.assert_array_equal(values[:, header.index("tau_1 [N m]")], log["tau"][:, 0])
    table = pq.read_table(parquet_path)
    assert table.column_names == header
    np.testing.assert_array_equal(table.column("delta_3 [rad]").to_numpy(), log["delta"][:, 2])
    assert json.loads(table.schema.metadata[b"delta_arc_meta"])["controller"] == "arc"


def test_export_refuses_an_existing_file_and_a_format_not_offered(arc_run, tmp_path, capsys):
    target = tmp_path / "x.csv"
    target.write_text("mine")
    assert main(["export", str(arc_run), "--out", str(target)]) == 2
    assert target.read_text() == "mine"
    assert "exists; pass --overwrite" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["export", str(arc_run), "--format", "xlsx"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "invalid choice: 'xlsx'" in err[0] and "parquet" in err[0]
    mismatch = ["--format", "csv", "--out", str(tmp_path / "a.parquet")]
    assert main(["export", str(arc_run), *mismatch]) == 2


def test_a_sweeps_table_exports_and_opens_the_same_way(tmp_path):
    from delta_arc.studies import sweep

    spec = sweep.SweepSpec(set=FAST, grid={"uncertainty.dm": [0.0, 0.8]})
    sweep.run_sweep(spec, tmp_path / "sw", executor="serial")
    frame = read_table(tmp_path / "sw")
    assert list(frame["uncertainty.dm"]) == [0.0, 0.8]
    path = export(tmp_path / "sw", "parquet", tmp_path / "table.parquet")
    assert pq.read_table(path).num_rows == 2
