"""The config every kind of run shares: its env section and its loggers (the evolution run's
whole config is :mod:`hyper_trainers.evolution.config`, PPO's :mod:`hyper_trainers.baselines.ppo`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from hyper_trainers.core.bounds import MAX_EPISODE_STEPS, MAX_EPISODES, at_most
from hyper_trainers.core.callbacks import LOGGERS
from hyper_trainers.core.typed_config import ConfigError


def check_logger_names(names: tuple[str, ...]) -> None:
    """``log``: known logger names, each once (their packages are checked when a run opens)."""
    unknown = [name for name in names if name not in LOGGERS]
    if unknown:
        raise ConfigError(f"log: unknown logger '{unknown[0]}'; choose from {', '.join(LOGGERS)}")
    if len(set(names)) != len(names):
        raise ConfigError(f"log: a logger named twice in {list(names)}")


def at_least(key: str, value: int | None, low: int) -> None:
    if value is not None and value < low:
        raise ConfigError(f"{key} must be at least {low}, got {value}")


@dataclass(frozen=True)
class EnvConfig:
    """Attributes:
    id: Gymnasium id; ``module:EnvId`` imports ``module`` first.
    kwargs: keyword arguments for ``gymnasium.make``.
    episodes: episodes per individual, averaged.
    fitness: ``return``, ``mean_reward`` or an info key; None = the env's default (ViVAE:
        ``average_speed``, others ``return``; ViVAE's ``progress`` scores the net progress
        along the road's centre line).
    vectorization: ``auto`` (native vector env when batch-independent), ``native`` or ``sync``.
    max_steps: cap on episode length (for envs without a time limit).
    robots: ``first`` drives the scenario's first robot (one per episode); ``all`` drives every
        robot of the scenario at once, each with its own copy of the controller (its own
        recurrent state), and scores the episode with the robots' mean fitness (a team; needs
        a native vector env with teams, as ViVAE's).
    """

    id: str = "ViVAE-Road-v0"
    kwargs: dict[str, Any] = field(default_factory=dict)
    episodes: int = 1
    fitness: str | None = None
    vectorization: Literal["auto", "native", "sync"] = "auto"
    max_steps: int | None = None
    robots: Literal["first", "all"] = "first"

    def __post_init__(self) -> None:
        if not self.id.strip():
            raise ConfigError("env.id must not be empty")
        at_least("env.episodes", self.episodes, 1)
        at_most("env.episodes", self.episodes, MAX_EPISODES)
        at_least("env.max_steps", self.max_steps, 1)
        at_most("env.max_steps", self.max_steps, MAX_EPISODE_STEPS)
        if "render_mode" in self.kwargs:  # a window in every worker, or frames nobody reads
            raise ConfigError(
                "env.kwargs.render_mode: training envs are not rendered; watch a run's "
                "controller with hyper-train replay DIR --render human (or --video FILE.gif)"
            )
