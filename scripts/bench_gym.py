"""Speed of DeltaArcTrack-v0: environment steps per second, and one step's overhead.

On the paper scenario (4 kHz control, 8 kHz physics, the Pinocchio twin), pinned to one core,
``action_period_ticks=8`` by default: steps per second of ``env.step`` through
``gymnasium.make`` (with its checker and order wrappers) and of the bare environment, each for
the ``residual`` (ARC + a zero action) and the ``torque`` action (a PD law in Python as the
policy, its time not counted); then, from the same steps, the time
spent in the compiled ticks themselves (the engine's block calls) and the rest: the overhead
of one step (Python, the observation, the reward) beside the ticks it runs. Best of
``--repeats`` episodes of ``--seconds`` simulated seconds each. The machine may be shared:
compare figures of one run only.

Usage:
    python scripts/bench_gym.py [--seconds 2] [--period 8] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np


def pd_torque(obs: np.ndarray) -> np.ndarray:
    """A PD law on the observation plus a constant (keeps the torque action's arms on path)."""
    r, r_dot = obs[1:4] - obs[7:10], obs[4:7] - obs[10:13]
    return (3.5 - 60.0 * r - 3.0 * r_dot).astype(np.float32)


def zero_action(obs: np.ndarray) -> np.ndarray:
    """No residual: ARC alone."""
    return np.zeros(3, np.float32)


def episode(env, policy) -> tuple[int, float, float]:
    """Steps one episode; returns (steps, seconds in env.step, seconds in the compiled ticks)."""
    stepper = env.unwrapped.stepper
    obs, _ = env.reset(seed=0)
    engine = stepper.engine
    inner = [0.0]
    block = engine.block

    def timed_block(*args):
        t0 = time.perf_counter()
        try:
            return block(*args)
        finally:
            inner[0] += time.perf_counter() - t0

    engine.block = timed_block
    steps, wall, done = 0, 0.0, False
    while not done:
        action = policy(obs)
        t0 = time.perf_counter()
        obs, _, terminated, truncated, _ = env.step(action)
        wall += time.perf_counter() - t0
        done = terminated or truncated
        steps += 1
    del engine.block
    return steps, wall, inner[0]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per episode")
    parser.add_argument("--period", type=int, default=8, help="action_period_ticks")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    import gymnasium

    import delta_arc.gym  # noqa: F401  (registers the environment)

    overrides = {"run.duration": args.seconds}
    print(f"paper scenario, {args.seconds:g} s episodes, action_period_ticks={args.period}, "
          "one core")  # fmt: skip
    for action in ("residual", "torque"):
        made = gymnasium.make(
            "DeltaArcTrack-v0", action=action, action_period_ticks=args.period, overrides=overrides
        )
        policy = zero_action if action == "residual" else pd_torque
        for label, env in (("gymnasium.make", made), ("bare env", made.unwrapped)):
            best = min((episode(env, policy) for _ in range(args.repeats)), key=lambda r: r[1])
            steps, wall, inner = best
            per_step = wall / steps * 1e6
            ticks = inner / steps * 1e6
            print(
                f"{action:8s} {label:15s} {steps / wall:8.0f} steps/s  {per_step:7.1f} us/step:"
                f" compiled ticks {ticks:7.1f} us, overhead {per_step - ticks:6.1f} us"
                f" ({(per_step - ticks) / per_step:4.0%}); {steps} steps"
            )
        made.close()


if __name__ == "__main__":
    main()
