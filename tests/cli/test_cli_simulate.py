import json

import numpy as np

from delta_arc.cli import EXIT_DIVERGED, main
from delta_arc.outputs import recording
from delta_arc.sim import runner
from delta_arc.sim.runlog import RunLog

FAST = ["--set", "run.control_rate_hz=4000", "--set", "run.physics_dt=0.00025"]
SUMMARY_KEYS = set(runner.SUMMARY_KEYS)
LOG_ARRAYS = {
    "t",
    "delta",
    "delta_dot",
    "delta_d",
    "delta_d_dot",
    "delta_d_ddot",
    "tau",
    "rho_hat",
    "platform_pos",
    "platform_pos_d",
    "loop_closure_error",
}


def test_simulate_writes_summary_log_figures_and_recording(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["simulate", "--out", str(out), "--duration", "0.1", "--no-video", *FAST])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary["diverged"] is False and summary["final_time_s"] == 0.1
    log = RunLog.load(out / "log.npz")
    assert LOG_ARRAYS <= set(log.arrays) and log.size == 400
    for name in ("errors", "rho_hat", "torques", "path_3d"):
        assert (out / f"{name}.png").stat().st_size > 5000
    assert (out / "run.rrd").stat().st_size > 1000
    assert "max_rho_hat" in capsys.readouterr().out


def test_shortcut_options_and_set_reach_the_scenario(tmp_path):
    out = tmp_path / "run"
    code = main(
        [
            "simulate",
            "--out",
            str(out),
            "--duration",
            "0.05",
            "--controller",
            "arc",
            "--plant",
            "mujoco-lumped",
            "--no-video",
            "--no-rrd",
            "--no-figures",
            "--quiet",
            "--set",
            "controller.gamma=12.54",
            *FAST,
        ]
    )
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["controller"], summary["plant"], summary["gamma"]) == (
        "arc",
        "mujoco-lumped",
        12.54,
    )
    assert not (out / "run.rrd").exists()


def test_unknown_key_exits_2_with_one_line_naming_the_valid_keys(tmp_path, capsys):
    code = main(["simulate", "--out", str(tmp_path / "x"), "--set", "controller.gama=3"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "controller.gama" in err and "controller.gamma" in err


def test_diverging_run_exits_non_zero_and_keeps_its_outputs(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(
        [
            "simulate",
            "--out",
            str(out),
            "--duration",
            "1",
            "--control-rate",
            "1000",
            "--no-video",
            "--quiet",
        ]
    )
    assert code == EXIT_DIVERGED
    assert "diverged at t=" in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["diverged"] is True and summary["diverged_at_s"] > 0
    log = RunLog.load(out / "log.npz")
    assert 0 < log.size and np.all(np.isfinite(log["delta"]))
    info = recording.read_recording(out / "run.rrd")  # the partial run's recording reads back
    assert info.entity("plots/torque/tau").rows == log.size


def test_interrupted_run_exits_130_and_leaves_a_readable_recording(tmp_path, monkeypatch):
    from delta_arc.dynamics.plants.mujoco import MujocoPlant

    calls = {"n": 0}
    original = MujocoPlant.step

    def step(plant, n_steps=1):
        calls["n"] += 1
        if calls["n"] == 100:
            raise KeyboardInterrupt  # as Ctrl-C would, mid-run
        original(plant, n_steps)

    monkeypatch.setattr(MujocoPlant, "step", step)
    out = tmp_path / "run"
    args = ["--duration", "1", "--no-video", "--quiet", "--set", "run.loop=python", *FAST]
    code = main(["simulate", "--out", str(out), *args])  # python: the loop that calls step()
    assert code == 130
    assert RunLog.load(out / "log.npz").size == 100
    assert recording.read_recording(out / "run.rrd").entity("plots/torque/tau").rows == 100
