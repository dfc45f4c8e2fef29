"""Behaviour descriptors for any Gymnasium env: CartPole's mean cart position and pole angle.

A wrapper adds each descriptor to the info as the mean so far over the episode's observations
and declares the descriptors with their ranges (its ``descriptors`` trait), so that a run can
collect them with ``env.descriptors``, as ViVAE's own (``docs/quality_diversity.md``).
``python examples/cartpole_descriptors.py --out runs/cartpole-qd --generations 3`` registers the
wrapped env and trains on it; metrics.csv gets the generation's best's descriptors as
``best_desc_mean_cart_position`` and ``best_desc_mean_pole_angle``.
"""

from __future__ import annotations

import argparse
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.classic_control import CartPoleEnv

#: the wrapped env's id; ``cartpole_descriptors:CartPoleDescriptors-v1`` imports this module first
ENV_ID = "CartPoleDescriptors-v1"


class CartPoleDescriptors(gym.Wrapper):
    """CartPole reporting ``info["mean_cart_position"]`` (m) and ``info["mean_pole_angle"]``
    (rad): the means over the episode's observations so far, the reset's included. Their
    ranges are CartPole's termination thresholds (the episode ends beyond them)."""

    descriptors = {"mean_cart_position": (-2.4, 2.4), "mean_pole_angle": (-0.2095, 0.2095)}

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._sums = np.zeros(2)
        self._count = 0

    def _with_means(self, observation: np.ndarray, info: dict[str, Any]) -> dict[str, Any]:
        self._sums += (float(observation[0]), float(observation[2]))
        self._count += 1
        position, angle = (self._sums / self._count).tolist()
        return {**info, "mean_cart_position": position, "mean_pole_angle": angle}

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        observation, info = self.env.reset(**kwargs)
        self._sums[:] = 0.0
        self._count = 0
        return observation, self._with_means(observation, info)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        return (
            observation,
            float(reward),
            terminated,
            truncated,
            self._with_means(observation, info),
        )


def make(**kwargs: Any) -> gym.Env:
    """The wrapped env (``kwargs``: CartPole's, e.g. ``render_mode``)."""
    return CartPoleDescriptors(CartPoleEnv(**kwargs))


if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point=make, max_episode_steps=500)


def main() -> None:
    from hyper_trainers import TrainConfig, train

    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--out", default="runs/cartpole-qd")
    parser.add_argument("--generations", type=int, default=3)
    args = parser.parse_args()
    config = TrainConfig.from_dict(
        {
            "env": {
                "id": f"cartpole_descriptors:{ENV_ID}",
                "descriptors": ["mean_cart_position", "mean_pole_angle"],
            },
            "algorithm": {"name": "cmaes", "pop_size": 8},
            "generations": args.generations,
            "seed": 1,
        }
    )
    result = train(config, out=args.out, say=print)
    print(f"best {result.best_fitness:.1f}; run folder {result.out}")


if __name__ == "__main__":
    main()
