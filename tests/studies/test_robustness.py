"""The robustness study: exact bisection, its outputs, the same margins on every executor."""

import json
import math

import pytest

from delta_arc import cli
from delta_arc.errors import InputFileError
from delta_arc.studies import robustness as rb

TINY = rb.RobustnessSettings(
    duration=1.1,
    steps=3,
    max_delay_ticks=4,
    delay_rates_hz=(4000.0, 8000.0),
    noise_grid=(1e-6, 1e-1),
    encoder_bits=(20, 4),
    max_substeps=2,
    noise_curve=(1e-4,),
)
CASES = [
    rb.ControllerCase("ARC gamma=6.78", {"controller.kind": "arc", "controller.gamma": 6.78}, 6.78),
    rb.ControllerCase("PD", {"controller.kind": "pd"}),
]


@pytest.mark.parametrize("threshold", [-1, 0, 3, 9, 15])
def test_bisection_finds_the_last_value_that_tracks_exactly(threshold):
    search = rb._Search(0, "delay", tuple(range(16)), steps=5)
    while (k := search.next()) is not None:
        search.update(k, search.grid[k] <= threshold, 0.0)
    assert len(search.tried) <= 5
    assert search.lo == threshold
    assert search.exact == (threshold < 15)  # tracking to the grid's end is only a bound


def test_bisection_out_of_steps_reports_a_proven_bound_not_exact():
    search = rb._Search(0, "delay", tuple(range(64)), steps=2)
    while (k := search.next()) is not None:
        search.update(k, search.grid[k] <= 40, 0.0)
    assert not search.exact and search.grid[search.lo] <= 40


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("robustness")
    return rb.robustness(out, TINY, executor="serial", cases=CASES)


def test_study_writes_report_margins_and_figures(study):
    out = study.out_dir
    for name in ("report.md", "margins.json"):
        assert (out / name).is_file()
    for fig in ("margin_vs_gamma", "error_vs_noise"):
        assert (out / f"{fig}.png").stat().st_size > 0
        assert (out / f"{fig}.pdf").stat().st_size > 0
    data = json.loads((out / "margins.json").read_text())
    assert data["criterion"] == rb.criterion_text(TINY)
    assert [c["controller"] for c in data["controllers"]] == [c.label for c in CASES]
    report = (out / "report.md").read_text()
    assert "## Criterion" in report and "| PD |" in report and "## What they mean" in report


def test_pd_survives_delays_that_the_high_gain_arc_does_not(study):
    arc, pd = (m["margins"] for m in study.margins)
    assert arc["delay_ticks"] == 0  # one tick at 4 kHz already sends gamma 6.78 unstable
    assert pd["delay_ticks"] == TINY.max_delay_ticks
    # ... at 8 kHz the search reaches the same time, twice the ticks
    assert max(ticks for ticks, _, _ in pd["delay"][1]["tried"]) > TINY.max_delay_ticks
    assert study.margins[0]["exact"]["delay"]  # closed: 0 tracks, 1 tick fails
    assert not study.margins[1]["exact"]["delay"]  # PD tracks to the grid's end: a bound
    for m in study.margins:
        assert math.isfinite(m["ideal_max_error_rad_after_1s"])
        assert m["threshold_rad"] == pytest.approx(
            TINY.error_factor * m["ideal_max_error_rad_after_1s"] + TINY.error_floor
        )
    assert pd["encoder_bits"] in TINY.encoder_bits


def test_delay_margin_is_measured_at_each_rate_in_milliseconds(study):
    arc = study.margins[0]
    at_4k, at_8k = arc["margins"]["delay"]
    assert [at_4k["control_rate_hz"], at_8k["control_rate_hz"]] == list(TINY.delay_rates_hz)
    # gamma 6.78: one tick of 4 kHz (0.25 ms) fails, one tick of 8 kHz (0.125 ms) tracks
    assert at_4k["ticks"] == 0 and at_4k["exact"]
    assert at_8k["ticks"] >= 1 and at_8k["ms"] == pytest.approx(at_8k["ticks"] * 0.125)
    tried = {ticks: ok for ticks, ok, _ in at_8k["tried"]}
    assert all(ok == (ticks <= at_8k["ticks"]) for ticks, ok in tried.items())
    by_rate = arc["ideal_max_error_rad_after_1s_by_rate"]  # each rate its own ideal run
    assert [r["control_rate_hz"] for r in by_rate] == list(TINY.delay_rates_hz)
    assert by_rate[0]["max_error_rad_after_1s"] == arc["ideal_max_error_rad_after_1s"]
    assert math.isfinite(by_rate[1]["max_error_rad_after_1s"])
    table = rb.margins_table(study.margins)
    assert "| delay at 4 kHz [ms] | delay at 8 kHz [ms] |" in table
    assert f"| < 0.25 | {at_8k['ms']:.3g} |" in table


def test_a_rate_gets_a_physics_step_that_divides_its_period():
    assert rb.rate_overrides(4000.0, 8000.0)["run.physics_dt"] == 1 / 8000  # the scenario's
    assert rb.rate_overrides(5000.0, 8000.0)["run.physics_dt"] == pytest.approx(1e-4)
    assert rb.rate_overrides(40000 / 9, 8000.0)["run.physics_dt"] == pytest.approx(1.125e-4)
    assert rb.rate_overrides(8000.0, 8000.0)["run.physics_dt"] == 1 / 8000


def test_dask_executor_gives_the_serial_margins(study, tmp_path):
    pytest.importorskip("distributed")
    other = rb.robustness(tmp_path, TINY, executor="dask", max_workers=2, cases=CASES)
    assert [m["margins"] for m in other.margins] == [m["margins"] for m in study.margins]


def test_default_cases_are_the_issues_controllers():
    cases = rb.default_cases()
    assert [c.gamma for c in cases[:5]] == list(rb.GAMMAS)
    kinds = [c.overrides["controller.kind"] for c in cases]
    assert kinds[5:7] == ["nominal", "pd"] and kinds[7].endswith("sliding_mode.py:SlidingMode")


def test_missing_sliding_mode_file_is_one_line_before_any_run(tmp_path, capsys):
    with pytest.raises(InputFileError, match="sliding-mode"):
        rb.default_cases(tmp_path / "nope.py")
    status = cli.main(
        ["study", "robustness", "--quick", "--out", str(tmp_path / "o"), "--sliding-mode",
         str(tmp_path / "nope.py")]
    )  # fmt: skip
    assert status == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
