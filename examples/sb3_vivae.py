"""Use ViVAE-Road-v0 with stable-baselines3 directly (no hyper_trainers involved).

``python examples/sb3_vivae.py --timesteps 20000`` checks the env with SB3's checker, gives
its flat observation (the 3 x 5 sensor grid read out row by row) to an MLP policy, trains PPO on
a few vectorised copies and reports the
deterministic policy's fitness (average speed as a fraction of the top speed). ``hyper-train
--algo ppo`` does the same with a run folder, regular evaluations and replay.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.env_util import make_vec_env

import vivae_gym  # noqa: F401 (registers ViVAE-Road-v0)


def make() -> gym.Env:
    return gym.make("ViVAE-Road-v0")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)  # a small MLP: more threads only contend
    check_env(make())
    envs = make_vec_env(make, n_envs=4, seed=args.seed)
    model = PPO("MlpPolicy", envs, n_steps=512, seed=args.seed, device="cpu", verbose=0)
    model.learn(total_timesteps=args.timesteps)
    env = make()
    obs, info = env.reset(seed=args.seed)
    done = False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    print(f"PPO after {args.timesteps} steps: fitness {info['average_speed']:.4f}")


if __name__ == "__main__":
    main()
