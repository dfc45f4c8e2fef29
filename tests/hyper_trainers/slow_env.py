"""A tiny env whose steps sleep, so a test can kill a worker while a generation runs.

Observation: sin(phase + t); reward 1 when the action matches the sign of the observation.
Episodes always last ``max_episode_steps`` (50) steps, and the phase comes from the reset seed.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class SlowSine(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, delay: float = 0.01):
        self.delay = delay
        self.observation_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.action_space = spaces.Discrete(2)
        self._t = 0
        self._phase = 0.0

    def _obs(self) -> np.ndarray:
        return np.array([np.sin(self._phase + 0.3 * self._t)], np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        self._phase = float(self.np_random.uniform(0, 2 * np.pi))
        return self._obs(), {}

    def step(self, action):
        time.sleep(self.delay)
        reward = float(int(action) == int(self._obs()[0] > 0))
        self._t += 1
        return self._obs(), reward, False, False, {"t": self._t}


if "SlowSine-v0" not in gym.registry:
    gym.register("SlowSine-v0", entry_point=SlowSine, max_episode_steps=50)
