"""``delta-arc check-model``: the figures as JSON, the tuned file, and one-line refusals."""

import json
from pathlib import Path

import pytest

from delta_arc import cli
from delta_arc.dynamics import fidelity
from delta_arc.robot import Robot, loading

FIVE_BAR = Path(__file__).resolve().parents[2] / "models" / "five_bar.xml"


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    status = cli.main(["check-model", *argv])
    out = capsys.readouterr()
    return status, out.out, out.err


def test_json_has_exactly_the_documented_figures(capsys):
    status, out, _ = _run(capsys, str(FIVE_BAR), "--json")
    assert status == 0
    report = json.loads(out)
    assert report["mobility"] == 2
    assert report["loop_closure_error_m"] < 1e-12
    for key in ("as_written", "tuned"):
        assert set(report[key]) == {"acceleration_error_worst", "acceleration_error_median"}
    assert report["tuned"]["acceleration_error_worst"] < 1e-3


def test_write_tuned_gives_a_file_that_is_tuned_as_written(capsys, tmp_path):
    target = tmp_path / "five_bar_tuned.xml"
    status, out, _ = _run(capsys, str(FIVE_BAR), "--write-tuned", str(target))
    assert status == 0 and str(target) in out
    text = target.read_text()
    assert loading.INVWEIGHT_SCALE_NUMERIC in text and "MJCF cannot set it" in text
    assert "Elbows out" in text  # the user's own comments survive
    written = loading.load_model(target, "as-written")
    tuned = loading.load_model(FIVE_BAR, "tuned")
    for field in ("eq_solref", "eq_solimp", "body_invweight0", "body_mass"):
        assert (getattr(written, field) == getattr(tuned, field)).all(), field
    check = fidelity.check_model(target)
    assert check.to_dict()["as_written"] == check.to_dict()["tuned"]


def test_an_existing_output_is_refused_and_left_alone(capsys, tmp_path):
    target = tmp_path / "mine.xml"
    target.write_text("<mujoco/>")
    status, _, err = _run(capsys, str(FIVE_BAR), "--write-tuned", str(target))
    assert status == 2 and "exists" in err and err.count("\n") == 1
    assert target.read_text() == "<mujoco/>"


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["nothing.xml"], "no such file"),
        ([str(FIVE_BAR), "--actuated", "shoulder_left"], "mobility 2"),
        ([str(FIVE_BAR), "--actuated", "shoulder_left,knee"], "unknown actuated joint 'knee'"),
        ([str(FIVE_BAR), "--end-effector", "hand"], "unknown end-effector site 'hand'"),
        ([str(FIVE_BAR), "--samples", "10"], "--samples=10"),
    ],
)
def test_bad_input_is_one_line_and_a_non_zero_exit(capsys, argv, expected):
    status, out, err = _run(capsys, *argv)
    assert status == 2 and out == ""
    assert expected in err and err.count("\n") == 1 and err.startswith("delta-arc check-model:")


def test_robots_from_a_users_mjcf_default_to_the_tuned_settings():
    assert Robot.from_mjcf(FIVE_BAR).constraint_settings == "tuned"
