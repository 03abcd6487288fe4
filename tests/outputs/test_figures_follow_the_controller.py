"""Figures and the printed summary show what the controller logs, and nothing empty."""

from delta_arc.cli import main

FAST = ["--set", "run.duration=0.03", "--set", "run.physics_dt=0.00025"]


def test_a_pd_run_has_no_adaptive_figure_and_prints_no_nan(tmp_path, capsys):
    out = tmp_path / "pd"
    args = ["--controller", "pd", "--out", str(out), "--no-video", "--no-rrd", *FAST]
    code = main(["simulate", *args])
    assert code == 0
    printed = capsys.readouterr().out
    assert "nan" not in printed and "None" not in printed
    assert "gamma " not in printed and "max_rho_hat" not in printed
    assert "max_abs_torque_nm" in printed  # what PD does have is there
    figures = {p.name for p in out.glob("*.png")}
    assert figures == {"errors.png", "torques.png", "path_3d.png"}


def test_an_arc_run_draws_each_signal_it_logs(tmp_path, capsys):
    out = tmp_path / "arc"
    assert main(["simulate", "--out", str(out), "--no-video", "--no-rrd", *FAST]) == 0
    printed = capsys.readouterr().out
    assert "max_rho_hat" in printed and "nan" not in printed
    assert {"rho_hat.png", "gamma_bound.png"} <= {p.name for p in out.glob("*.png")}
