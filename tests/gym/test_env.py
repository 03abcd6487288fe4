"""DeltaArcTrack-v0: the scenario's loop stepped by an agent, checked against `delta_arc.run`."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import delta_arc as da  # noqa: E402
import delta_arc.gym  # noqa: E402, F401  (registers the environment)
from delta_arc.errors import ConfigError  # noqa: E402
from delta_arc.gym import DeltaArcTrackEnv  # noqa: E402

# The closed-form nominal model: the Python loop and the compiled loop run the same kernels, so
# a replaying Python controller (Python loop) and the environment (compiled loop) agree bit for
# bit. 0.3 s: 1200 ticks at 4 kHz.
SHORT = {"run.duration": 0.3, "controller.nominal_model": "lumped"}


def make(**kwargs) -> DeltaArcTrackEnv:
    overrides = {**SHORT, **kwargs.pop("overrides", {})}
    return gymnasium.make("DeltaArcTrack-v0", overrides=overrides, **kwargs).unwrapped


class Replay(da.Controller):
    """Replays actions, one per ``period`` ticks: the torque, or added to a base controller's."""

    name = "replay"

    def __init__(self, actions: np.ndarray, period: int, base: da.Controller | None = None):
        if base is not None:
            self.signals = tuple(base.signals)  # logged under the base law's names
        super().__init__(base.model if base is not None else None)
        self.actions, self.period, self.base = actions, period, base
        self.reset()

    def reset(self) -> None:
        super().reset()
        self.k = 0
        if self.base is not None:
            self.base.reset()

    def compute(self, observation, dt):
        action = self.actions[self.k // self.period]
        self.k += 1
        if self.base is None:
            return action.copy()
        tau = self.base.step(observation, dt)
        self.signal_values = self.base.signal_values.copy()
        return tau + action


def run_actions(env: DeltaArcTrackEnv, actions: np.ndarray, seed: int | None = None):
    obs, _ = env.reset(seed=seed)
    rewards, done = [], False
    for a in actions:
        assert not done
        obs, reward, terminated, truncated, _ = env.step(a)
        rewards.append(reward)
        done = terminated or truncated
    return obs, np.array(rewards), done


@pytest.mark.parametrize("action", ["torque", "residual"])
def test_fixed_actions_give_the_log_of_a_run_replaying_them(action):
    env = make(action=action, action_period_ticks=8, keep_log=True)
    steps = -(-env.stepper.ticks // 8)  # 150, the last one full
    actions = np.random.default_rng(3).uniform(-0.5, 0.5, (steps, 3))
    if action == "torque":  # open loop: ARC's torques every 8 ticks keep the arms near the path
        actions += da.run(env.scenario, record_qpos=False).log["tau"][::8]
    actions = actions.astype(np.float32)
    _, rewards, done = run_actions(env, actions)
    assert done
    log = env.log()

    scenario = env.scenario.with_overrides({"run.loop": "python"})
    base = None
    if action == "residual":
        base = da.build_controller(scenario, da.build_nominal(scenario))
    replayed = da.run(scenario, controller=Replay(actions.astype(float), 8, base))
    assert replayed.summary["loop"] == "python" and not replayed.summary["diverged"]
    assert log.size == replayed.log.size == 1200
    for name in replayed.log.arrays:
        np.testing.assert_array_equal(log[name], replayed.log[name], err_msg=name)
    # the reward is the documented one, from the same rows
    cost = 100.0 * np.sum(log.r**2, axis=1) + 1e-3 * np.sum(log["tau"] ** 2, axis=1)
    np.testing.assert_allclose(rewards, -cost.reshape(steps, 8).mean(axis=1), rtol=1e-12)


def test_the_observation_is_what_the_controller_sees_at_the_step_start():
    # with sensor noise, an encoder and a filtered rate, the peeked observation equals the row
    # the next tick measures
    noisy = {"sensing.angle_noise_std": 1e-3, "sensing.encoder_counts_per_rev": 4096,
             "sensing.velocity": "filtered", "sensing.velocity_cutoff_hz": 200.0}  # fmt: skip
    env = make(action="torque", overrides=noisy, keep_log=True)
    observations = [env.reset(seed=5)[0]]
    for _ in range(10):
        observations.append(env.step(np.full(3, 4.0, np.float32))[0])
    log = env.log()
    for k, obs in enumerate(observations[:-1]):
        row = 8 * k
        assert env.observation_space.contains(obs)
        assert obs[0] == log["t"][row]
        np.testing.assert_array_equal(obs[1:4], log["delta_meas"][row])
        np.testing.assert_array_equal(obs[4:7], log["delta_dot_meas"][row])
        np.testing.assert_array_equal(obs[7:10], log["delta_d"][row])
        np.testing.assert_array_equal(obs[10:13], log["delta_d_dot"][row])
        np.testing.assert_array_equal(obs[13:16], log["delta_d_ddot"][row])


def test_passes_gymnasiums_env_checker():
    from gymnasium.utils.env_checker import check_env

    for action in ("torque", "residual"):
        check_env(make(action=action), skip_render_check=True)


def test_reset_with_a_seed_is_deterministic_and_the_seed_drives_the_noise():
    env = make(overrides={"sensing.angle_noise_std": 1e-3}, initial_delta_std=0.01)
    actions = np.zeros((20, 3), np.float32)

    first, again, other = (run_actions(env, actions, seed) for seed in (7, 7, 8))
    np.testing.assert_array_equal(first[0], again[0])
    np.testing.assert_array_equal(first[1], again[1])
    assert not np.array_equal(first[0], other[0])


def test_the_default_seed_is_the_scenarios_as_simulate_uses_it():
    noisy = {"sensing.angle_noise_std": 1e-3, "run.seed": 11}
    env = make(action="residual", overrides=noisy, keep_log=True)
    env.reset()
    for _ in range(20):
        env.step(np.zeros(3, np.float32))
    ref = da.run(env.scenario.with_overrides({"run.duration": 20 * 8 / 4000.0}))
    np.testing.assert_array_equal(env.log()["delta_meas"], ref.log["delta_meas"])


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_runs_in_vector_environments(mode):
    envs = gymnasium.make_vec(
        "DeltaArcTrack-v0", num_envs=2, vectorization_mode=mode,
        overrides={**SHORT, "run.duration": 0.05}, action_period_ticks=20,
    )  # fmt: skip
    try:
        obs, _ = envs.reset(seed=[1, 2])
        assert obs.shape == (2, 16)
        truncated = np.zeros(2, bool)
        for _ in range(10):  # 200 ticks: the episode's length
            obs, reward, terminated, truncated, _ = envs.step(np.zeros((2, 3), np.float32))
            assert np.all(np.isfinite(reward)) and not terminated.any()
        assert truncated.all()
    finally:
        envs.close()


def test_a_divergence_terminates_with_its_reason():
    env = make(action="torque", overrides={"run.max_torque": 5.0})
    env.reset()
    obs, reward, terminated, truncated, info = env.step(np.full(3, 6.0, np.float32))
    assert terminated and not truncated
    assert reward == -env.divergence_penalty
    assert "run.max_torque=5" in info["divergence"]
    assert np.all(np.isfinite(obs))
    with pytest.raises(ConfigError, match="reset"):
        env.step(np.zeros(3, np.float32))


def test_actions_outside_the_box_are_clipped():
    env = make(action="torque", torque_limit=3.0, keep_log=True)
    env.reset()
    env.step(np.full(3, 100.0, np.float32))
    assert np.all(env.log()["tau"] == 3.0)


def test_bad_arguments_are_refused_with_the_field():
    with pytest.raises(ConfigError, match="action"):
        make(action="velocity")
    with pytest.raises(ConfigError, match="action_period_ticks"):
        make(action_period_ticks=0)
    with pytest.raises(ConfigError, match="keep_log"):
        make().log()


def test_without_gymnasium_the_import_names_the_extra():
    code = "import sys; sys.modules['gymnasium'] = None; import delta_arc.gym"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode != 0
    last = out.stderr.strip().splitlines()[-1]
    assert "pip install 'delta_arc[gym]'" in last
