"""A tiny env registered without a time limit whose episodes never end (no ``max_episode_steps``,
never ``terminated`` or ``truncated``): what ``env.max_steps``'s default exists for."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class Endless(gym.Env):
    """Observation: the step count modulo 10, scaled to [0, 1); reward: the action (0 or 1)."""

    metadata = {"render_modes": []}

    def __init__(self, render_mode: str | None = None) -> None:
        self.render_mode = render_mode
        self.observation_space = spaces.Box(0.0, 1.0, (1,), np.float32)
        self.action_space = spaces.Discrete(2)
        self._t = 0

    def _obs(self) -> np.ndarray:
        return np.array([(self._t % 10) / 10], np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        return self._obs(), {}

    def step(self, action):
        self._t += 1
        return self._obs(), float(action), False, False, {}


if "Endless-v0" not in gym.registry:
    gym.register("Endless-v0", entry_point=Endless)
