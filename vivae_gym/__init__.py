"""vivae_gym: the ViVAE robot-driving simulator as a Gymnasium environment.

``import vivae_gym`` registers ``ViVAE-Road-v0`` (idempotently); from anywhere else,
``gymnasium.make("vivae_gym:ViVAE-Road-v0")`` imports this package first.
:func:`parallel_env` gives every robot of a scenario as a PettingZoo ``ParallelEnv``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from gymnasium.envs.registration import register, registry

from .config import ViVAEConfig
from .control import CONTROL_LAWS
from .env import ViVAEEnv
from .robot import RobotSpec
from .scenario import (
    NO_SURFACE,
    SURFACE_FRICTION,
    Obstacle,
    Pose,
    Puck,
    Scenario,
    ScenarioError,
    Surface,
    list_scenarios,
    load_scenario,
)
from .sensors import SENSOR_LAYOUTS
from .simulation import Simulation
from .vector_env import ViVAEVectorEnv

__version__ = "0.1.0"

ENV_ID = "ViVAE-Road-v0"

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="vivae_gym.env:ViVAEEnv",
        vector_entry_point="vivae_gym.vector_env:ViVAEVectorEnv",
        max_episode_steps=1000,
    )

if TYPE_CHECKING:
    from .parallel import ViVAEParallelEnv


def parallel_env(
    scenario: str | Path | Scenario = "road", render_mode: str | None = None, **kwargs: Any
) -> ViVAEParallelEnv:
    """Every robot of ``scenario`` as an agent of a PettingZoo ``ParallelEnv``
    (:class:`vivae_gym.parallel.ViVAEParallelEnv`; the ``multiagent`` extra installs pettingzoo).
    """
    try:
        from .parallel import ViVAEParallelEnv
    except ModuleNotFoundError as error:
        if error.name != "pettingzoo":
            raise
        raise ImportError(
            "vivae_gym.parallel_env needs pettingzoo: pip install 'vivae-hyper[multiagent]'"
        ) from None
    return ViVAEParallelEnv(scenario=scenario, render_mode=render_mode, **kwargs)


__all__ = [
    "CONTROL_LAWS",
    "ENV_ID",
    "NO_SURFACE",
    "SENSOR_LAYOUTS",
    "SURFACE_FRICTION",
    "Obstacle",
    "Pose",
    "Puck",
    "RobotSpec",
    "Scenario",
    "ScenarioError",
    "Simulation",
    "Surface",
    "ViVAEConfig",
    "ViVAEEnv",
    "ViVAEVectorEnv",
    "list_scenarios",
    "load_scenario",
    "parallel_env",
]
