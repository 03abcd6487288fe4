"""delta-arc compare: every controller on the same scenario, one table, figures and report."""

import csv
from pathlib import Path

import pytest

from delta_arc.cli import main
from delta_arc.errors import UnknownNameError
from delta_arc.studies import compare as cmp

ROOT = Path(__file__).resolve().parents[2]
SLIDING_MODE = f"{ROOT / 'examples' / 'sliding_mode.py'}:SlidingMode"
# 0.03 s at 4 kHz with two physics steps per tick: a few hundredths of a second per run.
FAST = {"run.duration": 0.03, "run.control_rate_hz": 4000, "run.physics_dt": 0.00025}


@pytest.fixture(scope="module")
def comparison(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp") / "c"
    return cmp.compare(f"arc,pd,{SLIDING_MODE}", out, overrides=FAST, executor="serial")


def test_every_controller_runs_the_same_scenario_into_one_table(comparison):
    with open(comparison.paths["csv"], newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["controller"] for r in rows] == ["arc", "pd", "SlidingMode"]
    assert {r["status"] for r in rows} == {"ok"}
    assert len({r["final_time_s"] for r in rows}) == 1  # the same duration, rate and plant
    assert comparison.paths["parquet"].is_file()


def test_the_figures_overlay_the_runs_and_show_only_logged_signals(comparison):
    figures = comparison.out_dir / "figures"
    names = {p.stem for p in figures.glob("*.png")}
    # ARC logs rho_hat and gamma_bound; PD and the sliding mode log no signal of their own.
    assert names == {
        "joint_error", "cartesian_error", "torque", "signal_rho_hat", "signal_gamma_bound"
    }  # fmt: skip
    assert all((figures / f"{n}.pdf").is_file() for n in names)


def test_the_report_has_the_table_figures_and_each_runs_provenance(comparison):
    report = comparison.paths["report"].read_text()
    assert comparison.markdown() in report
    assert "![torque](figures/torque.png)" in report
    assert report.count("| 0 | `runs/points/") == 3  # a provenance row per run
    pd_row = next(line for line in comparison.markdown().splitlines() if line.startswith("| pd "))
    assert pd_row.split("|")[6].strip() == "-"  # no max rho_hat for a non-adaptive controller


def test_each_seed_runs_every_controller_and_a_divergence_is_marked_with_its_time(tmp_path):
    # A torque limit below ARC's first-tick torque: ARC diverges at once, PD does not.
    overrides = {**FAST, "run.max_torque": 22.0}
    result = cmp.compare("arc,pd", tmp_path / "d", overrides=overrides, seeds=2, executor="serial")
    assert sorted((r["controller"], r["seed"]) for r in result.table) == [
        ("arc", 0), ("arc", 1), ("pd", 0), ("pd", 1)
    ]  # fmt: skip
    arc = next(r for r in result.table if r["controller"] == "arc")
    assert arc["status"] == "diverged"
    report = result.paths["report"].read_text()
    assert f"- arc (seed 0): at {arc['diverged_at_s']:.3f} s" in report
    arc_row = next(line for line in result.markdown().splitlines() if line.startswith("| arc "))
    assert "0/2 seeds track; 2 diverged (at " in arc_row


def test_an_unknown_controller_is_one_line_listing_the_valid_ones(tmp_path, capsys):
    code = main(["compare", "--controllers", "arc,nosuch", "--out", str(tmp_path / "x")])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'nosuch'" in err and "arc, nominal, pd" in err
    assert not (tmp_path / "x").exists()
    with pytest.raises(UnknownNameError):
        cmp.parse_controllers("nosuch")


def test_an_existing_comparison_is_not_overwritten_without_being_asked(comparison, capsys):
    before = comparison.paths["report"].read_text()
    code = main(["compare", "--controllers", "arc", "--out", str(comparison.out_dir)])
    assert code == 2 and "--overwrite" in capsys.readouterr().err
    assert comparison.paths["report"].read_text() == before
