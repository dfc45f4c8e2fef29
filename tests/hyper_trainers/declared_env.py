"""A tiny env declaring whatever behaviour descriptors it is built with (``declared``) and
reporting the info keys ``reported`` (each the step count): the cases a run refuses."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class Declared(gym.Env):
    metadata = {"render_modes": []}

    def __init__(
        self,
        declared: dict[str, Any] | None = None,
        reported: tuple[str, ...] = (),
        render_mode: str | None = None,
    ) -> None:
        self.render_mode = render_mode
        self.descriptors = declared or {}
        self.reported = tuple(reported)
        self.observation_space = spaces.Box(0.0, 1.0, (1,), np.float32)
        self.action_space = spaces.Discrete(2)
        self._t = 0

    def _info(self) -> dict[str, float]:
        return {key: float(self._t) for key in self.reported}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        return np.zeros(1, np.float32), self._info()

    def step(self, action):
        self._t += 1
        return np.zeros(1, np.float32), float(action), False, self._t >= 5, self._info()


def make(**kwargs: Any) -> Declared:
    return Declared(**kwargs)


if "Declared-v0" not in gym.registry:
    gym.register("Declared-v0", entry_point=make)
