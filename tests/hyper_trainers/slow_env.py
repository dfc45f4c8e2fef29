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


class SlowSineVector(gym.vector.VectorEnv):
    """A native vector version seeded like Gymnasium's (copy i from seed s + i), with next-step
    autoreset: stands in for ViVAE's batched env in tests of the native path."""

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, delay: float = 0.0, max_episode_steps: int = 50):
        self.num_envs = num_envs
        self.envs = [SlowSine(delay=0.0) for _ in range(num_envs)]
        self.delay = delay
        self.max_episode_steps = max_episode_steps
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self.observation_space = gym.vector.utils.batch_space(
            self.single_observation_space, num_envs
        )
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self._steps = np.zeros(num_envs, int)
        self._done = np.zeros(num_envs, bool)

    def reset(self, *, seed=None, options=None):
        obs = [e.reset(seed=None if seed is None else seed + i)[0] for i, e in enumerate(self.envs)]
        self._steps[:] = 0
        self._done[:] = False
        return np.stack(obs), {}

    def step(self, actions):
        time.sleep(self.delay)
        obs, rewards = [], []
        for i, (env, action) in enumerate(zip(self.envs, actions, strict=True)):
            if self._done[i]:
                o, _ = env.reset()
                self._steps[i] = 0
                obs.append(o)
                rewards.append(0.0)
                continue
            o, r, _, _, _ = env.step(action)
            self._steps[i] += 1
            obs.append(o)
            rewards.append(r)
        truncated = self._steps >= self.max_episode_steps
        self._done = truncated.copy()
        info = {"t": self._steps.astype(float), "_t": np.ones(self.num_envs, bool)}
        zeros = np.zeros(self.num_envs, bool)
        return np.stack(obs), np.asarray(rewards), zeros, truncated, info


if "SlowSine-v0" not in gym.registry:
    gym.register(
        "SlowSine-v0",
        entry_point=SlowSine,
        vector_entry_point=SlowSineVector,
        max_episode_steps=50,
    )
