"""``DeltaArcTrack-v0``: track a scenario's path, one action held over a few control ticks."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from delta_arc import _validate as v
from delta_arc.control import Controller
from delta_arc.errors import ConfigError, SimulationDiverged
from delta_arc.gym.held import ACTIONS, held_controller
from delta_arc.sim.runlog import RunLog
from delta_arc.sim.runner import Stepper, build_controller, build_nominal
from delta_arc.sim.scenario import Scenario
from delta_arc.sim.scenario import load as load_scenario


class DeltaArcTrackEnv(gymnasium.Env):
    """The scenario's robot tracking its path; the agent's action is held over each step.

    One `step` holds the action over ``action_period_ticks`` control ticks of the scenario's
    own loop (compiled for a MuJoCo plant; the same plant, uncertainty, sensing and actuation
    stages, seeds and divergence checks as ``delta-arc simulate``). Sizes follow the robot:
    ``n`` is its number of actuated joints (3 for the Delta).

    - **Action** ``Box(-limit, limit, (n,), float32)`` [N m], clipped to the box. ``"torque"``:
      the motor command itself (``limit`` = ``torque_limit``). ``"residual"``: added to the
      base controller's torque (``limit`` = ``residual_limit``).
    - **Observation** ``Box(-inf, inf, (1 + 5 n,), float64)``: what the controller sees at the
      tick the action starts, in the controller protocol's layout (`OBS_FIELDS`): t [s], the
      measured angles [rad] and rates [rad/s] (after the sensing stage: noise, encoder,
      rate estimate, delay), the reference angles, rates and accelerations.
    - **Reward**: the mean over the step's ticks of ``-(error_weight |delta - delta_d|^2 +
      effort_weight |tau|^2)`` (true angles, commanded torque); ``-divergence_penalty`` for
      the step that diverges.
    - **Terminated** when the run diverges (non-finite state, joint speed, loop closure,
      torque past ``run.max_torque``, the state leaving the workspace; ``info["divergence"]``
      says which, with its time). **Truncated** at the scenario's duration.
    - ``reset(seed=s)`` reseeds the stages' noise with ``s`` (as ``--set run.seed=s`` does);
      without a seed the first episode uses ``run.seed`` and later ones a seed drawn from
      the environment's generator.

    Args:
        scenario: A shipped scenario name, a TOML path or a `Scenario`.
        action: ``"torque"`` or ``"residual"``.
        action_period_ticks: Control ticks per step (>= 1).
        overrides: Scenario overrides, ``{"run.duration": 2.0, ...}`` (as ``--set``).
        base_controller: The residual's base controller (default: the scenario's, ARC for
            the paper scenario).
        error_weight: Weight of the squared joint error [1/rad^2].
        effort_weight: Weight of the squared torque [1/(N m)^2].
        divergence_penalty: Subtracted from the reward of the step that diverges.
        torque_limit: The torque action's bound [N m] (default: ``actuation.torque_limit``,
            else 30).
        residual_limit: The residual action's bound [N m].
        initial_delta_std: Standard deviation of a random offset on each initial angle [rad],
            drawn from the environment's generator at each reset (0: the scenario's state).
        keep_log: Keep every tick's row for `log` (the run's `RunLog`).

    Raises:
        ConfigError: For an unknown action, a period or weight out of range.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        scenario: str | Path | Scenario = "paper",
        action: str = "residual",
        action_period_ticks: int = 8,
        overrides: dict[str, Any] | None = None,
        base_controller: Controller | None = None,
        error_weight: float = 100.0,
        effort_weight: float = 1.0e-3,
        divergence_penalty: float = 1.0e4,
        torque_limit: float | None = None,
        residual_limit: float = 2.0,
        initial_delta_std: float = 0.0,
        keep_log: bool = False,
    ) -> None:
        v.one_of("action", action, ACTIONS)
        if isinstance(action_period_ticks, bool) or not isinstance(action_period_ticks, int):
            raise ConfigError("action_period_ticks", action_period_ticks, "a whole number >= 1")
        v.positive("action_period_ticks", action_period_ticks)
        self.error_weight = v.non_negative("error_weight", error_weight)
        self.effort_weight = v.non_negative("effort_weight", effort_weight)
        self.divergence_penalty = v.non_negative("divergence_penalty", divergence_penalty)
        self.initial_delta_std = v.non_negative("initial_delta_std", initial_delta_std)
        sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.scenario = sc.with_overrides(overrides) if overrides else sc
        self.period, self.keep_log = action_period_ticks, keep_log
        geometry = self.scenario.robot()
        robot = self.scenario.mechanism()  # None: the Delta
        self.n = 3 if robot is None else int(robot.n_actuated)
        base = None
        if action == "residual":
            base = base_controller or build_controller(
                self.scenario, build_nominal(self.scenario, geometry)
            )
        self.controller = held_controller(action, self.n, base)
        self.stepper = Stepper(self.scenario, controller=self.controller, record_qpos=keep_log)
        run = self.stepper.run
        self._delta, self._tau = slice(*run.layout["delta"]), slice(*run.layout["tau"])
        signals = list(run.signals)
        self._rho = (
            run.layout["signals"][0] + signals.index("rho_hat") if "rho_hat" in signals else None
        )
        if action == "torque":
            default = self.scenario.actuation.torque_limit or 30.0
            limit = v.positive("torque_limit", default if torque_limit is None else torque_limit)
        else:
            limit = v.positive("residual_limit", residual_limit)
        self.action_space = spaces.Box(-limit, limit, (self.n,), np.float32)
        self._limit = float(np.float32(limit))  # the box's bound as the agent samples it
        self.observation_space = spaces.Box(-np.inf, np.inf, (1 + 5 * self.n,), np.float64)
        self._blocks: list[RunLog] = []
        self._episodes = 0

    # --- the Gymnasium API -----------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts an episode at the scenario's initial state (see the class docstring)."""
        super().reset(seed=seed)
        if seed is not None:
            noise_seed = int(seed)
        elif self._episodes == 0:
            noise_seed = self.scenario.run.seed
        else:
            noise_seed = int(self.np_random.integers(2**31))
        initial = self.scenario.initial.delta
        delta = np.array(initial, dtype=float) if initial else self.stepper.run._home()
        if self.initial_delta_std > 0:
            delta += self.initial_delta_std * self.np_random.standard_normal(self.n)
        self.stepper.reset(seed=noise_seed, delta=delta)
        self._episodes += 1
        self._blocks = []
        return self.stepper.observation(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Holds ``action`` over the next ``action_period_ticks`` ticks."""
        stepper = self.stepper
        if stepper.done:
            raise ConfigError("step()", "after the episode ended", "reset() first")
        held = np.clip(np.asarray(action, dtype=float).reshape(self.n), -self._limit, self._limit)
        self.controller.hold(stepper.controller_state, held)
        try:
            rows, ref = stepper.advance(self.period)
        except SimulationDiverged as exc:
            obs = np.nan_to_num(stepper.observation(), nan=0.0, posinf=0.0, neginf=0.0)
            info = self._info()
            info["divergence"] = str(exc)
            return obs, -self.divergence_penalty, True, False, info
        error = rows[:, self._delta] - ref.delta
        tau = rows[:, self._tau]
        cost = self.error_weight * np.sum(error * error) + self.effort_weight * np.sum(tau * tau)
        reward = -float(cost) / len(rows)
        if self.keep_log:
            self._blocks.append(stepper.block_log(rows.copy(), ref))
        truncated = stepper.done
        if truncated:
            stepper.close()
        return stepper.observation(), reward, False, truncated, self._info(rows)

    def log(self) -> RunLog:
        """The episode's log so far, as `delta_arc.run` stores it (needs ``keep_log=True``).

        Raises:
            ConfigError: If the environment does not keep the log.
        """
        if not self.keep_log:
            raise ConfigError("log()", "keep_log=False", "DeltaArcTrack-v0 with keep_log=True")
        run = self.stepper.run
        log = RunLog.concatenate(self._blocks, run.nq, run.meta)
        return log.every(run.log_every)

    # --- helpers ---------------------------------------------------------------------------------

    def _info(self, rows: np.ndarray | None = None) -> dict[str, Any]:
        """Time and tick the next step starts at; the step's last rho_hat (if the law has one)."""
        stepper = self.stepper
        info: dict[str, Any] = {"t": stepper.tick * stepper.run.dt, "tick": stepper.tick}
        if rows is not None and len(rows) and self._rho is not None:
            if math.isfinite(rows[-1, self._rho]):
                info["rho_hat"] = float(rows[-1, self._rho])
        return info


__all__ = ["DeltaArcTrackEnv"]
