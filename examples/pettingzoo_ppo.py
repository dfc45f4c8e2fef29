"""One PPO policy on every robot of a multi-robot scenario (PettingZoo + SuperSuit + SB3).

``python examples/pettingzoo_ppo.py --timesteps 50000`` trains stable-baselines3's PPO with
parameter sharing on ``vivae_gym.parallel_env(scenario="convoy")``: SuperSuit turns the
parallel env's four robots into four sub-envs of one vector env (``pettingzoo_env_to_vec_env_v1``)
and concatenates a few copies of it (``concat_vec_envs_v1``), so every robot's experience
trains the same network, as the authors evolved one network for every robot of a scenario. It
then drives all four robots with the deterministic policy for one episode and reports each
one's average speed and collisions, and their mean (the authors' fitness: averaged over the
robots). ``--short`` is a few-second smoke run. See ``docs/multi_robot.md``.
"""

from __future__ import annotations

import argparse

import numpy as np
import supersuit as ss
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.utils import set_random_seed

import vivae_gym
from vivae_gym.parallel import ViVAEParallelEnv


def make(steps: int) -> ViVAEParallelEnv:
    return vivae_gym.parallel_env(scenario="convoy", max_episode_steps=steps)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=50_000, help="robot-steps to train")
    parser.add_argument("--copies", type=int, default=2, help="arenas trained side by side")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--short", action="store_true", help="a tiny run (smoke test)")
    args = parser.parse_args()
    steps, n_steps, epochs = (100, 32, 1) if args.short else (1000, 256, 10)
    timesteps = 256 if args.short else args.timesteps
    torch.set_num_threads(1)  # a small MLP: more threads only contend
    set_random_seed(args.seed)

    envs = ss.pettingzoo_env_to_vec_env_v1(make(steps))  # robot j of the arena = sub-env j
    envs = ss.concat_vec_envs_v1(envs, args.copies, num_cpus=0, base_class="stable_baselines3")
    # SuperSuit 3.11's SB3 wrapper cannot forward SB3's seed() (its ConcatVecEnv has none), so
    # seed the arenas by resetting them once here and pass no seed to PPO, which seeded above.
    envs.venv.reset(seed=args.seed)
    model = PPO(
        "MlpPolicy", envs, n_steps=n_steps, batch_size=64, n_epochs=epochs, device="cpu", verbose=0
    )
    model.learn(total_timesteps=timesteps)
    envs.close()

    env = make(steps)
    observations, infos = env.reset(seed=args.seed)
    while env.agents:
        actions = {a: model.predict(observations[a], deterministic=True)[0] for a in env.agents}
        observations, _, _, _, step_infos = env.step(actions)
        infos.update(step_infos)
    speeds = [infos[a]["average_speed"] for a in env.possible_agents]
    for agent, speed in zip(env.possible_agents, speeds, strict=True):
        print(f"{agent}: average speed {speed:.4f}, collisions {infos[agent]['collisions']}")
    print(
        f"PPO (one policy, {env.max_num_agents} robots) after {timesteps} steps: "
        f"mean average speed {np.mean(speeds):.4f}"
    )


if __name__ == "__main__":
    main()
