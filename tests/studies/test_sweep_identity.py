import json

import pytest

from delta_arc.errors import NotConfirmed, OutputError, SweepMismatch
from delta_arc.studies import sweep

FAST = {"run.duration": 0.01, "run.physics_dt": 0.00025}


def spec(values=(0.0, 0.4)):
    return sweep.SweepSpec(set=FAST, grid={"uncertainty.dm": list(values)})


def test_point_ids_carry_the_full_sha256_of_the_scenario():
    points = spec().expand()
    assert all(len(p.point_id.split("-")[1]) == 64 for p in points)
    assert sweep.scenario_hash(points[0].scenario) in points[0].point_id


def test_the_spec_hash_is_what_runs_not_how_it_is_written():
    assert sweep.spec_hash(spec((0, 0.4))) == sweep.spec_hash(spec((0.0, 0.4)))
    assert sweep.spec_hash(spec((0.0, 0.4))) != sweep.spec_hash(spec((0.0, 0.5)))


def test_resume_with_another_spec_is_refused_and_touches_nothing(tmp_path):
    out = tmp_path / "s"
    sweep.run_sweep(spec(), out, executor="serial")
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(SweepMismatch, match="holds sweep"):
        sweep.run_sweep(spec((0.0, 0.4, 0.8)), out, executor="serial", resume=True)
    with pytest.raises(SweepMismatch):
        sweep.run_sweep(spec((0.0,)), out, executor="serial")
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    again = sweep.run_sweep(spec((0.0,)), out, executor="serial", overwrite=True)
    assert len(again.table) == 1 and len(list((out / "points").iterdir())) == 1
    recorded = json.loads((out / "spec.json").read_text())
    assert recorded["spec_hash"] == sweep.spec_hash(spec((0.0,)))


def test_nothing_is_written_when_the_executor_cannot_start(tmp_path, monkeypatch):
    def no_cluster(*args):
        raise OutputError("tcp://nowhere", "cannot connect")

    monkeypatch.setattr(sweep, "_make_executor", no_cluster)
    with pytest.raises(OutputError):
        sweep.run_sweep(spec(), tmp_path / "s", executor="serial")
    assert not (tmp_path / "s").exists()


def test_a_point_with_an_incomplete_summary_runs_again(tmp_path):
    out = tmp_path / "s"
    first = sweep.run_sweep(spec(), out, executor="serial")
    point = first.table[0]["point_id"]
    (out / "points" / point / "summary.json").write_text('{"diverged": false}')
    resumed = sweep.run_sweep(spec(), out, executor="serial", resume=True)
    assert resumed.ran == (point,)


def test_a_large_sweep_is_planned_without_expanding_and_can_be_refused(tmp_path):
    big = sweep.SweepSpec(
        grid={"uncertainty.dm": [k / 1000 for k in range(100)], "uncertainty.dfe": [0.0] * 1}
    ).extended(grid={"uncertainty.dfe": [k / 1000 for k in range(100)]})
    plan = sweep.plan_sweep(big, 2)
    assert plan.points == 10_000 and plan.is_large and plan.seconds > 3600
    with pytest.raises(NotConfirmed):
        sweep.run_sweep(spec(), tmp_path / "s", executor="serial", confirm=lambda plan: False)
    assert not (tmp_path / "s").exists()
