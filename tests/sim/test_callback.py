"""The controller in MuJoCo's control callback: a plain mj_step loop runs simulate's trajectory."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import mujoco
import numba
import numpy as np
import pytest

import delta_arc as da
from delta_arc.errors import ConfigError

# 0.2 s of the paper scenario: 800 ticks, 1600 physics steps, the uncertainty at full bounds.
SHORT = {"run.duration": 0.2}


def paper(**overrides):
    return da.load_scenario("paper").with_overrides({**SHORT, **overrides})


def user_loop(cb: da.ControlCallback, ticks: int) -> np.ndarray:
    """A user's own loop: nothing but mj_step, the callback installed; angles at each tick."""
    m, d = cb.model, cb.data
    angles = np.empty((ticks, cb.n))
    with cb:
        for k in range(ticks):
            angles[k] = cb.actuated_positions(d)
            for _ in range(cb.substeps):
                mujoco.mj_step(m, d)
    return angles


@pytest.fixture(autouse=True)
def no_callback_left():
    yield
    mujoco.set_mjcb_control(None)


@pytest.mark.parametrize(
    "overrides",
    [
        {},  # the paper's ARC, Pinocchio twin, the distributed plant
        {"sensing.angle_noise_std": 1e-4, "sensing.velocity": "filtered",
         "sensing.velocity_cutoff_hz": 300.0, "sensing.delay_ticks": 2,
         "actuation.bandwidth_hz": 200.0, "actuation.torque_noise_std": 0.05,
         "actuation.torque_limit": 8.0, "run.seed": 4},
    ],
)  # fmt: skip
def test_a_plain_mj_step_loop_gives_simulates_trajectory_bit_for_bit(overrides):
    scenario = paper(**overrides)
    ref = da.run(scenario).log
    cb = da.ControlCallback.from_scenario(scenario)
    assert cb.compiled
    np.testing.assert_array_equal(cb.data.qpos, ref["qpos"][0])  # the initial state
    angles = user_loop(cb, len(ref))
    np.testing.assert_array_equal(angles, ref["delta"])
    assert cb.ticks == len(ref) and cb.divergence is None
    np.testing.assert_array_equal(cb.torque, ref["tau_applied"][-1])


# A new process installs the paper's compiled callback and steps it; reports what it ran.
PROBE = """
import json, mujoco
import delta_arc as da
cb = da.ControlCallback.from_scenario(
    da.load_scenario("paper").with_overrides({"run.duration": 0.01})
)
with cb:
    for _ in range(8):
        mujoco.mj_step(cb.model, cb.data)
print(json.dumps({"compiled": cb.compiled, "ticks": cb.ticks, "qpos": cb.data.qpos.tolist()}))
"""


def test_the_compiled_callback_is_loaded_from_the_disk_cache_in_a_new_process():
    """The cfunc is composed like the compiled loop: a later process loads it, compiles nothing."""
    env = {**os.environ, "NUMBA_DEBUG_CACHE": "1"}
    runs = []
    for _ in range(2):
        out = subprocess.run(
            [sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=600
        )
        assert out.returncode == 0, out.stderr
        lines = out.stdout.strip().splitlines()
        runs.append((json.loads(lines[-1]), [x for x in lines if x.startswith("[cache]")]))
    (first, _), (second, log) = runs
    assert second == first and second["compiled"] and second["ticks"] == 4
    callback = [x for x in log if "composed" in x and ".callback-" in x]
    assert any("data loaded" in x for x in callback), log
    assert not [x for x in log if "saved" in x], log  # nothing compiled in the second process


class PythonPD(da.Controller):
    """A PD law in plain Python (no compiled form): the Python callback."""

    name = "python_pd"

    def compute(self, observation, dt):
        r = observation.delta - observation.delta_d
        r_dot = observation.delta_dot - observation.delta_d_dot
        return -40.0 * r - 2.0 * r_dot


def test_a_python_controller_runs_through_a_python_callback_like_the_python_loop():
    scenario = paper(**{"run.duration": 0.05})
    ref = da.run(scenario, controller=PythonPD()).log
    cb = da.ControlCallback.from_scenario(scenario, controller=PythonPD())
    assert not cb.compiled
    np.testing.assert_array_equal(user_loop(cb, len(ref)), ref["delta"])


@numba.njit
def pd_that_returns(obs, mass, cor, grav, params, state, dt, tau, signals):
    n = tau.shape[0]
    t, q, q_dot, q_d, q_d_dot, q_d_ddot = da.observation(obs, n)
    for i in range(n):
        tau[i] = grav[i] - 40.0 * (q[i] - q_d[i]) - 2.0 * (q_dot[i] - q_d_dot[i])
    return tau[0]  # nothing reads it


class ReturningPD(da.KernelController):
    name = "returning_pd"
    kernel = pd_that_returns


def test_a_compiled_step_that_returns_a_value_runs_through_the_python_callback():
    # The compiled callback calls a step that returns nothing; the compiled loop any step.
    scenario = paper(**{"run.duration": 0.05, "controller.nominal_model": "lumped"})
    ref = da.run(scenario, controller=ReturningPD(da.build_nominal(scenario)))
    assert ref.summary["loop"] == "compiled"
    cb = da.ControlCallback.from_scenario(
        scenario, controller=ReturningPD(da.build_nominal(scenario))
    )
    assert not cb.compiled
    np.testing.assert_array_equal(user_loop(cb, len(ref.log)), ref.log["delta"])


def test_repeated_mj_forward_calls_do_not_tick_and_time_runs_by_d_time():
    scenario = paper(**{"uncertainty.dm": 0.0})  # mass constant: mj_forward changes nothing
    ref = da.run(scenario).log
    cb = da.ControlCallback.from_scenario(scenario)
    m, d = cb.model, cb.data
    with cb:
        for _ in range(len(ref)):
            for _ in range(cb.substeps):
                mujoco.mj_forward(m, d)  # a viewer or a user reading the state
                mujoco.mj_forward(m, d)
                mujoco.mj_step(m, d)
    assert cb.ticks == len(ref)
    assert cb.control_time == ref["t"][-1]


def test_the_zero_order_hold_keeps_ctrl_between_ticks():
    cb = da.ControlCallback.from_scenario(paper(**{"run.control_rate_hz": 1000.0}))
    assert cb.substeps == 8
    m, d = cb.model, cb.data
    seen = []
    with cb:
        for _ in range(32):
            mujoco.mj_step(m, d)
            seen.append(d.ctrl.copy())
    seen = np.array(seen)
    for k in range(0, 32, 8):
        assert np.all(seen[k : k + 8] == seen[k])  # held over the period
    assert not np.array_equal(seen[0], seen[8])  # a new torque each tick


def test_time_going_back_restarts_the_controller():
    cb = da.ControlCallback.from_scenario(paper())
    first = user_loop(cb, 100)
    cb.reset()
    again = user_loop(cb, 100)
    np.testing.assert_array_equal(first, again)
    mujoco.mj_resetData(cb.model, cb.data)  # e.g. the viewer's reset: time back to 0
    with cb:
        mujoco.mj_step(cb.model, cb.data)
    assert cb.ticks == 1


def test_install_refuses_a_second_callback_and_uninstall_restores_the_previous_one():
    cb = da.ControlCallback.from_scenario(paper())
    other = da.ControlCallback.from_scenario(paper())
    with cb:
        assert cb.installed and mujoco.get_mjcb_control() is not None
        with pytest.raises(ConfigError, match="one control callback per process"):
            other.install()
    assert mujoco.get_mjcb_control() is None and not cb.installed

    def foreign(m, d):
        pass

    mujoco.set_mjcb_control(foreign)
    with pytest.raises(ConfigError, match="another callback is installed"):
        cb.install()
    with cb.install(replace=True):
        assert mujoco.get_mjcb_control() is not foreign
    assert mujoco.get_mjcb_control() is foreign


def test_a_divergence_is_reported_with_its_time_and_reason():
    scenario = paper(**{"run.max_torque": 5.0})
    summary = da.run(scenario).summary  # the runner's report of the same run
    cb = da.ControlCallback.from_scenario(scenario)
    user_loop(cb, 20)
    div = cb.divergence
    assert div is not None and summary["diverged"]
    assert div.time == summary["diverged_at_s"]
    assert div.reason == summary["divergence_reason"]
    assert "run.max_torque=5" in div.reason


def test_bad_input_is_one_clear_line():
    with pytest.raises(ConfigError, match="run.plant.*mujoco") as exc:
        da.ControlCallback.from_scenario(paper(**{"run.plant": "ode"}))
    assert "\n" not in str(exc.value)
    scenario = paper()
    cb = da.ControlCallback.from_scenario(scenario)
    with pytest.raises(ConfigError, match="rate_hz.*physics rate 8000 Hz") as exc:
        da.ControlCallback(cb.controller, cb.plant, 3000.0)
    assert "e.g. 8000, 4000, 2000, 1000, 800 Hz" in str(exc.value)
    with pytest.raises(ConfigError, match="plant"):
        da.ControlCallback(cb.controller, da.build_plant(paper(**{"run.plant": "ode"}),
                                                        da.Uncertainty()), 4000.0)  # fmt: skip


def test_the_bare_constructor_holds_the_platform_where_it_is():
    scenario = paper()
    base = da.ControlCallback.from_scenario(scenario)
    cb = da.ControlCallback(base.controller, base.plant, 4000.0)
    start = cb.plant.platform_pos.copy()
    user_loop(cb, 4000)  # 1 s
    assert cb.divergence is None
    assert np.linalg.norm(cb.plant.platform_pos - start) < 5e-3
