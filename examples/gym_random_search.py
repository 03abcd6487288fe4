"""A linear residual policy on top of ARC, improved by random search, beside ARC alone.

The environment is ``DeltaArcTrack-v0`` with ``action="residual"``: each step holds a torque
added to ARC's over 8 control ticks (2 ms). The policy is linear in the tracking error and its
rate, ``a = W [r; r_dot]`` (W is 3 x 6, zero at the start: ARC alone), and basic random search
(Mania et al. 2018, "Simple random search provides a competitive approach to reinforcement
learning", V1) improves W: each iteration evaluates W +- nu * delta for a few random directions
delta and moves W along the directions that raised the return. Nothing heavy: a few short
episodes per iteration, one core. Returns are on the same episode (seed 0) for every policy.

Usage:
    python examples/gym_random_search.py [--iterations 5] [--directions 4] [--seconds 1]
"""

from __future__ import annotations

import argparse

import gymnasium
import numpy as np

import delta_arc.gym  # noqa: F401  (registers DeltaArcTrack-v0)


def features(obs: np.ndarray) -> np.ndarray:
    """[r, r_dot] from the observation (t, delta, delta_dot, delta_d, delta_d_dot, ...)."""
    n = (len(obs) - 1) // 5
    delta, rate = obs[1 : 1 + n], obs[1 + n : 1 + 2 * n]
    desired, desired_rate = obs[1 + 2 * n : 1 + 3 * n], obs[1 + 3 * n : 1 + 4 * n]
    return np.concatenate([delta - desired, rate - desired_rate])


def episode_return(env, weights: np.ndarray) -> tuple[float, float]:
    """(return, RMS joint error [rad]) of one episode of the linear policy."""
    obs, _ = env.reset(seed=0)
    total, squares, steps, done = 0.0, 0.0, 0, False
    while not done:
        action = np.clip(weights @ features(obs), env.action_space.low, env.action_space.high)
        obs, reward, terminated, truncated, _ = env.step(action.astype(np.float32))
        r = features(obs)[: weights.shape[0]]
        total, squares, steps = total + reward, squares + float(r @ r), steps + 1
        done = terminated or truncated
    return total, float(np.sqrt(squares / (steps * weights.shape[0])))


def random_search(env, iterations: int, directions: int, step: float, noise: float, seed: int):
    """Basic random search from W = 0; yields (iteration, W, return, rms error)."""
    rng = np.random.default_rng(seed)
    n = env.action_space.shape[0]
    weights = np.zeros((n, 2 * n))
    for k in range(iterations):
        deltas = rng.standard_normal((directions, *weights.shape))
        plus = np.array([episode_return(env, weights + noise * d)[0] for d in deltas])
        minus = np.array([episode_return(env, weights - noise * d)[0] for d in deltas])
        spread = np.std(np.concatenate([plus, minus])) or 1.0
        weights = weights + step / (directions * spread) * np.tensordot(plus - minus, deltas, 1)
        yield (k + 1, weights, *episode_return(env, weights))


def main(argv: list[str] | None = None) -> None:
    """Runs ARC alone, then the random search's iterations, and prints their returns."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=5)
    parser.add_argument("--directions", type=int, default=4)
    parser.add_argument("--seconds", type=float, default=1.0, help="simulated seconds per episode")
    parser.add_argument("--step", type=float, default=0.5, help="random search's step size")
    parser.add_argument("--noise", type=float, default=2.0, help="exploration scale [N m/rad]")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    env = gymnasium.make(
        "DeltaArcTrack-v0", scenario="paper", action="residual", action_period_ticks=8,
        overrides={"run.duration": args.seconds},
    )  # fmt: skip
    arc_return, arc_rms = episode_return(env, np.zeros((3, 6)))
    print(f"ARC alone          return {arc_return:10.2f}   RMS joint error {arc_rms:.3e} rad")
    best = (arc_return, arc_rms, 0)
    for k, _, ret, rms in random_search(
        env, args.iterations, args.directions, args.step, args.noise, args.seed
    ):
        print(f"iteration {k:2d}       return {ret:10.2f}   RMS joint error {rms:.3e} rad")
        if ret > best[0]:
            best = (ret, rms, k)
    ret, rms, k = best
    verdict = f"iteration {k}" if k else "ARC alone (no iteration improved on it)"
    print(f"best: {verdict}, return {ret:.2f} against ARC's {arc_return:.2f}")
    env.close()


if __name__ == "__main__":
    main()
