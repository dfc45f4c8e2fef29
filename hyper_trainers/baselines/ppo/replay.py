"""What ``hyper-train replay`` needs of a PPO run: its best model and its evaluation episodes."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym

from hyper_trainers.baselines.ppo.model import flat_env, require_sb3, sb3_policy
from hyper_trainers.core.envs import space_mismatch
from hyper_trainers.core.typed_config import ConfigError, from_dict
from hyper_trainers.runs.config import EnvConfig, HeldoutSet
from hyper_trainers.runs.replay import Controller, ReplayError, ReplayParts
from hyper_trainers.runs.saved import (
    bad_field,
    count_field,
    fitness_field,
    is_integer,
    read_json,
    run_config,
)


def replay_parts(folder: Path, episodes: HeldoutSet | None = None) -> ReplayParts:
    """What ``hyper-train replay`` needs for a PPO run: the best model and its episodes (or
    ``episodes``, in the env with their kwargs, whose spaces must be the run's env's)."""
    sb3 = require_sb3()
    folder = Path(folder)
    config = run_config(folder)
    path = folder / "best.json"
    best = read_json(path)
    saved_env = dict(config["env"])
    if isinstance(saved_env.get("kwargs"), dict):  # replay renders as asked
        saved_env["kwargs"] = {k: v for k, v in saved_env["kwargs"].items() if k != "render_mode"}
    try:  # config.json's env, checked as the run checked it
        env = from_dict(EnvConfig, saved_env, where="env.")
    except ConfigError as error:
        raise ReplayError(f"'{folder / 'config.json'}': {error}") from None
    model = best.get("model", "best_model.zip")
    if not isinstance(model, str) or Path(model).name != model or model in ("", ".", ".."):
        raise bad_field(path, "model", "a file name in the run folder", model)
    seeds = best.get("seeds")
    if not isinstance(seeds, list) or not seeds or not all(is_integer(s) for s in seeds):
        raise bad_field(path, "seeds", "a list of episode seeds", seeds)
    if min(seeds) < 0:
        raise bad_field(path, "seeds", "non-negative", seeds)
    controller = Controller(
        fitness_field(best, path), count_field(best, path, "generation"), tuple(seeds)
    )
    model_path = folder / model
    if not model_path.exists():
        raise ReplayError(f"'{model_path}' does not exist")
    model = sb3.PPO.load(model_path, device="cpu")
    kwargs = dict(env.kwargs)
    if episodes is not None:
        kwargs.update(episodes.env_kwargs)
        controller = replace(controller, seeds=episodes.seeds(), fitness=None)
        _check_spaces(flat_env(env.id, env.kwargs, None, env.max_steps), kwargs, env)

    def make_env(render_mode: str | None) -> gym.Env:
        return flat_env(env.id, kwargs, render_mode, env.max_steps)

    fitness = env.fitness  # config.json holds the resolved measure
    if fitness is None:
        raise bad_field(folder / "config.json", "config.env.fitness", "a fitness measure", None)
    return ReplayParts(
        controller,
        make_env,
        lambda: sb3_policy(model),
        fitness,
        env.max_steps,
        make_batch_policy=lambda n: sb3_policy(model),  # SB3 predicts a batch as it is
    )


def _check_spaces(trained: gym.Env, kwargs: dict[str, Any], env: EnvConfig) -> None:
    """The replayed episodes' env has the spaces of the run's (``trained``, closed here)."""
    try:
        other = flat_env(env.id, kwargs, None, env.max_steps)
    except Exception as error:  # noqa: BLE001 - any constructor failure is bad input here
        trained.close()
        raise ReplayError(f"the replayed episodes' env: {error}") from None
    try:
        mismatch = space_mismatch(other, (trained.observation_space, trained.action_space))
        if mismatch is not None:
            raise ReplayError(f"the replayed episodes: {mismatch}")
    finally:
        other.close()
        trained.close()
