"""Benchmark the Gymnasium environment: env steps per second with 1 and 2 environments, the
share of a step spent in MuJoCo's mj_step, and the reference policies on random parts.

Run: python benchmarks/gym_env.py [--steps N] [--parts N] [--seed S]

Prints: steps/s of one environment driven by the paper's reference policy; steps/s of two
environments in `gymnasium.make_vec(..., vectorization_mode="async")` (two processes: on a
2-core machine about twice one); the share of one environment's step time inside mj_step
(cProfile); and per reference policy on `--parts` random parts at random placements (paper
profile): closed share, mean return, worst rms error [mm], worst peak force [oz], mean steps.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import gymnasium
import numpy as np

import forcetrace.envs as fe


def steps_per_second(steps: int) -> float:
    """Steps/s of one env on the square under the reference policy (episodes restarted)."""
    env = gymnasium.make(fe.ENV_ID, shape="square")
    observation, _ = env.reset(seed=0)
    policy = fe.reference_policy(env)
    start = time.perf_counter()
    for _ in range(steps):
        observation, _, terminated, truncated, _ = env.step(policy(observation))
        if terminated or truncated:
            observation, _ = env.reset()
            policy = fe.reference_policy(env)
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def vector_steps_per_second(steps: int, n: int) -> float:
    """Env steps/s (summed over the n envs) of n async envs under a fixed small action."""
    envs = gymnasium.make_vec(fe.ENV_ID, num_envs=n, vectorization_mode="async", shape="square")
    envs.reset(seed=list(range(n)))
    action = np.tile(np.array([0.0, -0.3], dtype=np.float32), (n, 1))
    start = time.perf_counter()
    for _ in range(steps):
        envs.step(action)
    rate = n * steps / (time.perf_counter() - start)
    envs.close()
    return rate


def mj_step_share(steps: int) -> float:
    """Share of one env's step time spent inside mujoco.mj_step (cProfile, cumulative)."""
    env = gymnasium.make(fe.ENV_ID, shape="square")
    observation, _ = env.reset(seed=0)
    policy = fe.reference_policy(env)
    profile = cProfile.Profile()
    profile.enable()
    for _ in range(steps):
        observation, _, terminated, truncated, _ = env.step(policy(observation))
        if terminated or truncated:
            break
    profile.disable()
    env.close()
    stats = pstats.Stats(profile)
    total = sum(entry[3] for entry in stats.stats.values() if entry[3] > 0) or 1.0
    step_total = next((v[3] for k, v in stats.stats.items() if k[2] == "step" and "contour_trace" in k[0]), total)
    mj = sum(v[2] for k, v in stats.stats.items() if "mj_step" in k[2])
    return mj / step_total


def policy_table(parts: int, seed: int) -> None:
    """The reference policies on random parts (paper profile): closed share and worst figures."""
    print(f"{'policy':9s} {'closed':>7s} {'return':>8s} {'rms max':>8s} {'peak max':>9s} {'steps':>6s}")
    for name in fe.POLICIES:
        closed, returns, rms, peaks, steps = 0, [], [], [], []
        for i in range(parts):
            env = fe.ContourTraceEnv()
            observation, _ = env.reset(seed=seed + i)
            policy, total = fe.reference_policy(env, algorithm=name), 0.0
            while True:
                observation, reward, terminated, truncated, info = env.step(policy(observation))
                total += reward
                if terminated or truncated:
                    break
            closed += bool(info["closed"])
            returns.append(total)
            rms.append(info["rms_error_mm"] or float("inf"))
            peaks.append(info["max_force_oz"])
            steps.append(info["steps"])
            env.close()
        print(f"{name:9s} {closed:>3d}/{parts:<3d} {np.mean(returns):8.1f} {max(rms):8.3f} "
              f"{max(peaks):9.1f} {np.mean(steps):6.0f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600, help="steps per rate measurement")
    parser.add_argument("--parts", type=int, default=6, help="random parts per reference policy")
    parser.add_argument("--seed", type=int, default=1000, help="first part's seed")
    args = parser.parse_args()
    one = steps_per_second(args.steps)
    two = vector_steps_per_second(args.steps // 2, 2)
    print(f"1 env: {one:.0f} steps/s; 2 async envs: {two:.0f} steps/s ({two / one:.2f}x)")
    print(f"share of a step in mj_step: {100 * mj_step_share(args.steps):.0f} %")
    policy_table(args.parts, args.seed)


if __name__ == "__main__":
    main()
