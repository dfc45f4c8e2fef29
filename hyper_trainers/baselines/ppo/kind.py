"""PPO as a run kind (:class:`~hyper_trainers.runs.kind.RunKind`): what the train API, the CLI
and the study ask of it."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from hyper_trainers.baselines.ppo.config import PPOConfig, PPORunConfig
from hyper_trainers.baselines.ppo.replay import replay_parts
from hyper_trainers.baselines.ppo.run import PPORun, resolve
from hyper_trainers.core.callbacks import check_loggers
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.runs.config import HeldoutSet
from hyper_trainers.runs.folder import claim_new_folder
from hyper_trainers.runs.kind import Say, quiet
from hyper_trainers.runs.replay import ReplayError, ReplayParts
from hyper_trainers.runs.saved import RunFolderError


class PPOKind:
    """``--algo ppo``: stable-baselines3's PPO, writing the same run folder as evolution."""

    name = "ppo"
    title = "PPO"
    config_type = PPORunConfig
    algorithms = ("ppo",)
    resumable = False
    counts_generations = False
    has_genotype = False

    summaries = {"ppo": "stable-baselines3's PPO baseline, needs --timesteps"}

    def options(self, algorithm: str) -> type:
        return PPOConfig

    def budget(self, generations: int | None, env_steps: int | None) -> dict[str, Any]:
        if generations is not None:
            raise ConfigError("a ppo run's budget is env_steps (timesteps), not generations")
        return {"timesteps": env_steps}

    def config_from_dict(self, data: Mapping[str, Any]) -> PPORunConfig:
        return PPORunConfig.from_dict(data)

    def check(self, config: PPORunConfig) -> PPORunConfig:
        resolved, _ = resolve(config)
        check_loggers(config.log)
        return resolved

    def open(
        self,
        config: PPORunConfig,
        *,
        checkpoint_every: int | None = None,
        say: Say = quiet,
    ) -> PPORun:
        if checkpoint_every is not None:
            raise ConfigError("--checkpoint-every is not used by --algo ppo (it cannot resume)")
        config, notice = resolve(config)
        check_loggers(config.log)
        stack = claim_new_folder(Path(str(config.out)))
        if notice is not None:
            say(notice)
        return PPORun(config, stack, say)

    def resume(self, folder: Path, **_: Any) -> PPORun:
        raise RunFolderError(f"'{folder}' is a PPO run; PPO runs cannot be resumed")

    def replay(
        self, folder: Path, generation: int | None = None, episodes: HeldoutSet | None = None
    ) -> ReplayParts:
        if generation is not None:
            raise ReplayError("--generation: a PPO run keeps its best and final model only")
        return replay_parts(folder, episodes)
