"""Train a PPO policy on forcetrace/ContourTrace-v0 with stable-baselines3 and plot its curve.

Needs the gym extra and stable-baselines3 (not part of forcetrace's dependencies):

    pip install 'forcetrace[gym]' stable-baselines3
    python examples/train_ppo.py --steps 20000 --out ppo_curve.png

A short run on one part (the square, paper profile): the curve shows the mean episode return
per rollout against environment steps, with the paper's reference policy's return on the same
part as a line for comparison. Episodes are capped at --episode-steps so that a learner that
wanders is truncated (and parked) rather than left running.
"""

from __future__ import annotations

import argparse

import gymnasium
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import forcetrace.envs as fe  # noqa: E402


def reference_return(shape: str, episode_steps: int) -> float:
    """The paper's reference policy's return on `shape` (seed 0)."""
    env = gymnasium.make(fe.ENV_ID, shape=shape, max_steps=episode_steps)
    observation, _ = env.reset(seed=0)
    policy, total = fe.reference_policy(env), 0.0
    while True:
        observation, reward, terminated, truncated, _ = env.step(policy(observation))
        total += float(reward)
        if terminated or truncated:
            env.close()
            return total


def main() -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000, help="environment steps to train")
    parser.add_argument("--episode-steps", type=int, default=400, help="steps before truncation")
    parser.add_argument("--shape", default="square")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="ppo_curve.png")
    args = parser.parse_args()

    env = Monitor(gymnasium.make(fe.ENV_ID, shape=args.shape, max_steps=args.episode_steps))
    model = PPO("MlpPolicy", env, n_steps=512, batch_size=128, seed=args.seed, verbose=0)
    model.learn(total_timesteps=args.steps)
    returns = np.array(env.get_episode_rewards())
    lengths = np.cumsum(env.get_episode_lengths())
    reference = reference_return(args.shape, args.episode_steps)

    figure, axes = plt.subplots(figsize=(6, 3.5))
    axes.plot(lengths, returns, ".", alpha=0.4, label="PPO episodes")
    if len(returns) >= 5:
        window = np.convolve(returns, np.ones(5) / 5, mode="valid")
        axes.plot(lengths[4:], window, label="PPO, mean of 5")
    axes.axhline(reference, color="k", linestyle="--", label="paper reference policy")
    axes.set_xlabel("environment steps")
    axes.set_ylabel("episode return")
    axes.set_title(f"PPO on forcetrace/ContourTrace-v0 ({args.shape}, paper profile)")
    axes.legend(loc="lower right")
    figure.tight_layout()
    figure.savefig(args.out, dpi=120)
    best = float(returns.max()) if len(returns) else float("nan")
    print(f"{len(returns)} episodes in {args.steps} steps; best return {best:.1f}, last-5 mean "
          f"{returns[-5:].mean():.1f}; reference policy {reference:.1f}; curve in {args.out}")


if __name__ == "__main__":
    main()
