"""The sensing stage: ideal by default (the stored log; both loops alike), each effect as set."""

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from delta_arc.errors import ConfigError
from delta_arc.sim import runner
from delta_arc.sim import scenario as sc
from delta_arc.sim.sensing import Sensing, sense

GOLDEN = Path(__file__).parent / "data" / "paper_lumped_400_ticks.npz"
GOLDEN_RTOL = 1e-7  # of a channel's largest magnitude (see the golden-log test)
GOLDEN_ATOL = 1e-11  # in the channel's units, for channels near zero (loop_closure_error)
DT = 1 / 4000


def paper(**overrides):
    # The closed-form nominal model, whose kernel both loops run (bit for bit), and the model of
    # the stored golden log (commit c906c3f: the paper scenario's default then).
    return sc.load("paper").with_overrides({"controller.nominal_model": "lumped", **overrides})


def measure_sequence(settings: sc.SensingSettings, delta, rate, noise=None):
    """The stage's (measured angles, rates) for (T, 3) true angles and rates."""
    stage = Sensing(settings, DT, seed=0)
    noise = np.zeros_like(delta) if noise is None else noise
    out = [stage.measure(d, r, z) for d, r, z in zip(delta, rate, noise, strict=True)]
    return np.array([o[0] for o in out]), np.array([o[1] for o in out])


# --- the default is today's ideal loop -----------------------------------------------------------


def test_default_scenario_log_is_the_stored_log_within_rounding_and_both_loops_bit_for_bit():
    # The stored log: the first 400 ticks of the paper scenario (closed-form nominal model), the
    # run the main branch hashed at c906c3f, written by `python scripts/golden_log.py --write`.
    # Bit for bit holds only on one machine: another CPU (MuJoCo's SIMD paths) or another MuJoCo
    # steps differently in the last bits, which the stiff loop closures amplify. Measured by
    # `python scripts/golden_log.py` against the stored log: NUMBA_CPU_NAME=generic 0 in every
    # channel; MuJoCo 4.1.0 at most 7.0e-9 N m in tau, 1.1e-10 rad/s in delta_dot, 3.3e-14 rad in
    # delta, 6.8e-14 m in loop_closure_error (2.8e-10 of a channel's largest magnitude at most).
    # The tolerance, GOLDEN_RTOL of the magnitude plus GOLDEN_ATOL, is over 100 x that and still
    # far below anything physical (an encoder count at 2^17 counts/rev is 4.8e-5 rad).
    with np.load(GOLDEN) as stored:
        golden = {name: stored[name] for name in stored.files if name != "recorded_on"}
        recorded_on = str(stored["recorded_on"])
    compiled, python = (
        runner.run(paper(**{"run.duration": 0.1, "run.loop": loop})).log
        for loop in ("compiled", "python")
    )
    assert compiled.size == python.size == 400
    where = f"stored on {recorded_on}, running mujoco {mujoco.__version__}"
    for name, expected in golden.items():
        np.testing.assert_array_equal(compiled[name], python[name], err_msg=name)
        scale = float(np.abs(expected).max())
        np.testing.assert_allclose(
            compiled[name], expected, rtol=0, atol=GOLDEN_RTOL * scale + GOLDEN_ATOL,
            err_msg=f"{name} ({where})",
        )  # fmt: skip
    for log in (compiled, python):
        np.testing.assert_array_equal(log["delta_meas"], log["delta"])
        np.testing.assert_array_equal(log["delta_dot_meas"], log["delta_dot"])
        np.testing.assert_array_equal(log["tau_applied"], log["tau"])


def test_the_golden_tolerance_sees_a_change_the_size_of_a_physical_effect():
    # The tolerance is no blanket: a 1 % change of one bound (dm 0.8 -> 0.808) breaks it.
    with np.load(GOLDEN) as stored:
        tau = stored["tau"]
    log = runner.run(paper(**{"run.duration": 0.1, "uncertainty.dm": 0.808})).log
    assert np.abs(log["tau"] - tau).max() > GOLDEN_RTOL * np.abs(tau).max() + GOLDEN_ATOL


def test_ideal_sensor_passes_the_state_through_unchanged():
    rng = np.random.default_rng(3)
    delta, rate = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    measured, rates = measure_sequence(sc.SensingSettings(), delta, rate, rng.normal(size=(50, 3)))
    np.testing.assert_array_equal(measured, delta)
    np.testing.assert_array_equal(rates, rate)


# --- each effect ---------------------------------------------------------------------------------


def test_encoder_rounds_angles_to_whole_counts():
    counts = 2**17
    delta = np.linspace(0.1, 0.9, 300)[:, None] * np.ones(3)
    measured, _ = measure_sequence(sc.SensingSettings(encoder_counts_per_rev=counts), delta, delta)
    quantum = 2 * math.pi / counts
    steps = measured / quantum
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    assert np.abs(measured - delta).max() <= quantum / 2 * (1 + 1e-9)


def test_angle_noise_has_the_configured_spread_and_is_seeded():
    std = 1e-3
    rng = np.random.default_rng(0)
    noise = rng.standard_normal((20000, 3))
    delta = np.full((20000, 3), 0.4)
    measured, _ = measure_sequence(sc.SensingSettings(angle_noise_std=std), delta, delta, noise)
    np.testing.assert_allclose(measured - delta, std * noise, rtol=1e-12, atol=1e-15)
    assert np.std(measured - delta) == pytest.approx(std, rel=0.02)
    a, b = (Sensing(sc.SensingSettings(angle_noise_std=std), DT, seed=s) for s in (5, 5))
    np.testing.assert_array_equal(a.draw(100), b.draw(100))
    other = Sensing(sc.SensingSettings(angle_noise_std=std), DT, seed=6)
    assert not np.array_equal(a.draw(100), other.draw(100))


def test_finite_difference_rate_is_the_angle_step_over_the_period():
    t = np.arange(200) * DT
    delta = 0.3 + 0.1 * np.sin(2 * math.pi * 2 * t)[:, None] * np.ones(3)
    settings = sc.SensingSettings(velocity="finite_difference")
    _, rates = measure_sequence(settings, delta, np.full_like(delta, 99.0))
    np.testing.assert_array_equal(rates[0], 0.0)  # no previous measurement at the first tick
    np.testing.assert_allclose(rates[1:], np.diff(delta, axis=0) / DT, rtol=1e-12)


def test_filtered_rate_follows_a_ramp_with_the_first_order_lag():
    fc = 100.0
    t = np.arange(2000) * DT
    speed = 0.5
    delta = (0.2 + speed * t)[:, None] * np.ones(3)
    settings = sc.SensingSettings(velocity="filtered", velocity_cutoff_hz=fc)
    _, rates = measure_sequence(settings, delta, delta)
    alpha = 1 - math.exp(-2 * math.pi * fc * DT)
    assert rates[1, 0] == pytest.approx(alpha * speed, rel=1e-9)  # one step of the low-pass
    assert rates[-1, 0] == pytest.approx(speed, rel=1e-9)  # settled: the true rate
    assert np.all(np.diff(rates[1:, 0]) >= -1e-12)  # monotone rise, no overshoot


@pytest.mark.parametrize("delay", [1, 3])
def test_delay_shows_the_measurement_of_d_ticks_before(delay):
    delta = np.arange(20.0)[:, None] * np.array([1.0, 2.0, 3.0]) * 1e-3
    rate = -delta
    settings = sc.SensingSettings(delay_ticks=delay)
    measured, rates = measure_sequence(settings, delta, rate)
    np.testing.assert_array_equal(measured[delay:], delta[:-delay])
    np.testing.assert_array_equal(rates[delay:], rate[:-delay])
    np.testing.assert_array_equal(measured[:delay], np.repeat(delta[:1], delay, axis=0))


def test_sense_kernel_is_compiled():
    from delta_arc._jit import is_compiled

    assert is_compiled(sense)


# --- in the loop ---------------------------------------------------------------------------------

REALISTIC = {
    "sensing.angle_noise_std": 2e-5,
    "sensing.encoder_counts_per_rev": 2**17,
    "sensing.velocity": "filtered",
    "sensing.velocity_cutoff_hz": 400.0,
    "sensing.delay_ticks": 2,
}


@pytest.mark.parametrize(
    "overrides",
    [
        REALISTIC,
        {"sensing.velocity": "finite_difference", "sensing.delay_ticks": 1},
        {**REALISTIC, "controller.kind": "pd", "actuation.bandwidth_hz": 300.0,
         "actuation.torque_noise_std": 0.05, "actuation.torque_limit": 20.0},
    ],
)  # fmt: skip
def test_compiled_loop_gives_the_python_loops_log_with_sensing_on(overrides):
    logs = [
        runner.run(paper(**{"run.duration": 0.05, "run.loop": loop, **overrides})).log
        for loop in ("compiled", "python")
    ]
    assert logs[0].size == logs[1].size > 0
    for name in logs[0].arrays:
        np.testing.assert_array_equal(logs[0][name], logs[1][name], err_msg=name)
    assert not np.array_equal(logs[0]["delta_meas"], logs[0]["delta"])


def test_same_seed_same_log_and_the_controller_saw_the_measurement():
    s = paper(**{"run.duration": 0.05, **REALISTIC})
    a, b = runner.run(s).log, runner.run(s).log
    np.testing.assert_array_equal(a["delta_meas"], b["delta_meas"])
    other = runner.run(s.with_overrides({"run.seed": 1})).log
    assert not np.array_equal(a["delta_meas"], other["delta_meas"])
    error = np.abs(a["delta_meas"][2:] - a["delta"][:-2])  # two ticks late, within noise + count
    assert error.max() < 2 * math.pi / 2**17 + 6 * 2e-5


# --- bad input -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("sensing.angle_noise_std", -1e-3, ">= 0"),
        ("sensing.angle_noise_std", math.nan, ">= 0"),
        ("sensing.delay_ticks", 1.5, "whole number"),
        ("sensing.delay_ticks", -1, "whole number"),
        ("sensing.encoder_counts_per_rev", 1000.5, "whole number"),
        ("sensing.velocity", "kalman", "finite_difference"),
        ("sensing.velocity_cutoff_hz", 0.0, "> 0"),
    ],
)
def test_bad_sensing_values_raise_naming_field_value_and_range(key, value, expected):
    with pytest.raises(ConfigError) as info:
        paper(**{key: value})
    message = str(info.value)
    assert key in message and expected in message and "\n" not in message


def test_rate_filter_cutoff_at_or_above_nyquist_is_refused_before_the_run():
    with pytest.raises(ConfigError, match=r"sensing.velocity_cutoff_hz.*< 500 Hz.*Nyquist"):
        paper(
            **{
                "run.control_rate_hz": 1000.0,
                "sensing.velocity": "filtered",
                "sensing.velocity_cutoff_hz": 500.0,
            }
        )
    with pytest.raises(ConfigError, match=r"velocity_cutoff_hz.*no effect.*'filtered'"):
        paper(**{"run.control_rate_hz": 1000.0, "sensing.velocity_cutoff_hz": 900.0})  # unused
