"""The actuation stage: ideal by default, the motor lag and torque noise as specified."""

import math

import numpy as np
import pytest

from delta_arc.errors import ConfigError
from delta_arc.sim import runner
from delta_arc.sim import scenario as sc
from delta_arc.sim.actuation import Actuation

DT = 1 / 4000


def apply_sequence(settings: sc.ActuationSettings, tau, noise=None):
    stage = Actuation(settings, DT, seed=0)
    noise = np.zeros_like(tau) if noise is None else noise
    return np.array([stage.apply(u, z) for u, z in zip(tau, noise, strict=True)])


def test_ideal_motor_applies_the_command_exactly():
    tau = np.random.default_rng(1).normal(size=(40, 3))
    np.testing.assert_array_equal(apply_sequence(sc.ActuationSettings(), tau), tau)


def test_motor_lag_is_the_mean_of_the_first_order_response_over_each_period():
    f = 50.0
    tau = np.zeros((400, 3))
    tau[0] = 1.0  # the motor starts at the first command ...
    tau[1:] = 2.0  # ... and then follows a step
    applied = apply_sequence(sc.ActuationSettings(bandwidth_hz=f), tau)
    assert applied[0, 0] == 1.0
    time_constant = 1 / (2 * math.pi * f)
    # the torque y(t) = 2 - exp(-t / T): its mean over period k is the applied value
    k = np.arange(1, 400)
    lo, hi = (k - 1) * DT, k * DT
    mean = 2 - time_constant * (np.exp(-lo / time_constant) - np.exp(-hi / time_constant)) / DT
    np.testing.assert_allclose(applied[1:, 0], mean, rtol=1e-12)
    assert applied[-1, 0] == pytest.approx(2.0, abs=1e-6)


def test_torque_noise_has_the_configured_spread():
    noise = np.random.default_rng(2).standard_normal((5000, 3))
    tau = np.full((5000, 3), 0.7)
    applied = apply_sequence(sc.ActuationSettings(torque_noise_std=0.1), tau, noise)
    np.testing.assert_allclose(applied - tau, 0.1 * noise, atol=1e-15)


def test_lagged_motor_in_the_loop_applies_a_smoothed_command():
    s = sc.load("paper").with_overrides({"run.duration": 0.05, "actuation.bandwidth_hz": 200.0})
    log = runner.run(s).log
    cmd, applied = log["tau"], log["tau_applied"]
    assert np.all(np.isfinite(applied)) and not np.array_equal(cmd, applied)
    # a first-order lag never overshoots: each applied torque lies within the commands so far
    assert np.all(np.abs(applied) <= np.maximum.accumulate(np.abs(cmd), axis=0) + 1e-12)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("actuation.bandwidth_hz", -10.0),
        ("actuation.bandwidth_hz", math.nan),
        ("actuation.torque_noise_std", -0.1),
        ("actuation.torque_noise_std", math.inf),
    ],
)
def test_bad_actuation_values_raise_naming_field_value_and_range(key, value):
    with pytest.raises(ConfigError, match=rf"{key}=.*>= 0"):
        sc.load("paper").with_overrides({key: value})


@pytest.mark.parametrize(
    ("setting", "field"),
    [
        ("sensing.delay_ticks=1.5", "sensing.delay_ticks"),
        ("sensing.angle_noise_std=-0.001", "sensing.angle_noise_std"),
        ("sensing.angle_noise_std=nan", "sensing.angle_noise_std"),
        ("actuation.bandwidth_hz=-5.0", "actuation.bandwidth_hz"),
    ],
)
def test_cli_refuses_bad_stage_settings_in_one_line_before_running(
    tmp_path, setting, field, cli_in_process
):
    argv = ["simulate", "--out", "run", "--set", setting, "--no-video", "--no-rrd",
            "--no-figures", "--quiet"]  # fmt: skip
    done = cli_in_process(argv, tmp_path, {"MUJOCO_GL": "egl"})  # as python -m delta_arc
    assert done.returncode != 0
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], done.stderr
    assert not (tmp_path / "run").exists()
