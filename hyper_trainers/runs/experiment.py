"""From a TrainConfig to ready-to-run parts, validating everything before anything is written.

:func:`prepare` builds the env once (to read its spaces), the adapter and substrate, the rollout
spec and the algorithm, and resolves every default that depends on them (fitness, population
size, vectorization). Only then does the caller create the run folder and the evaluator.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from hyper_trainers.algorithms import Algorithm, get_algorithm
from hyper_trainers.core.adapter import SubstrateAdapter, UnsupportedSpaceError
from hyper_trainers.core.envs import (
    EnvError,
    episode_cap,
    make_env,
    preset_for,
    resolve_vectorization,
)
from hyper_trainers.core.evaluators import Evaluator, EvaluatorOptions, make_evaluator
from hyper_trainers.core.rollout import FITNESS_BUILTINS, RolloutSpec
from hyper_trainers.core.trainer import Budget
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.core.weight_mapping import WeightMapping
from hyper_trainers.runs.config import TrainConfig
from hyper_trainers.version import __version__


@dataclass
class Prepared:
    """Validated parts of a run; ``config`` has every default resolved."""

    config: TrainConfig
    adapter: SubstrateAdapter
    spec: RolloutSpec
    algorithm: Algorithm[Any]
    budget: Budget
    out: Path
    notices: tuple[str, ...] = ()  # defaults worth a line on stderr (an env's episode cap)

    def make_evaluator(self) -> Evaluator:
        e = self.config.evaluator
        options = EvaluatorOptions(e.workers, e.chunk_size, e.ray_address, e.max_retries)
        return make_evaluator(e.name, self.spec, options)

    def config_json(self) -> dict[str, Any]:
        """What ``config.json`` holds: the resolved config, the package version and the seed."""
        return {
            "package": "vivae-hyper",
            "version": __version__,
            "seed": self.config.seed,
            "config": self.config.to_dict(),
            "substrate": self.adapter.substrate.describe(),
        }


def _check_fitness(env: Any, fitness: str) -> None:
    """An info-key fitness must be reported by the env: check after one step."""
    if fitness in FITNESS_BUILTINS:
        return
    _, info = env.reset(seed=0)
    if fitness not in info:
        _, _, _, _, info = env.step(env.action_space.sample())
    if fitness not in info:
        keys = ", ".join(sorted(map(str, info))) or "none"
        raise ConfigError(
            f"env.fitness '{fitness}' is neither {' nor '.join(FITNESS_BUILTINS)} nor an info key "
            f"of the env (its info keys: {keys})"
        )


def default_out(config: TrainConfig) -> Path:
    name = config.env.id.split(":")[-1]
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{config.algorithm.name}-{name}-s{config.seed}-{stamp}"


def prepare(config: TrainConfig) -> Prepared:
    """Build and validate every part of a run (ConfigError/EnvError carry one-line messages)."""
    env_cfg, sub_cfg = config.env, config.substrate
    env = make_env(env_cfg.id, env_cfg.kwargs)
    try:
        env.action_space.seed(0)
        try:
            adapter = SubstrateAdapter.from_env(
                env,
                hidden=sub_cfg.hidden,
                recurrent=sub_cfg.recurrent,
                coordinates=sub_cfg.coordinates,
                normalize_observations=sub_cfg.normalize_observations,
            )
        except UnsupportedSpaceError as error:
            raise ConfigError(f"env '{env_cfg.id}': {error}") from None
        mapping = WeightMapping(sub_cfg.weight_threshold, sub_cfg.weight_amplitude)
        adapter = replace(adapter, substrate=replace(adapter.substrate, mapping=mapping))
        fitness = env_cfg.fitness or preset_for(env_cfg.id).fitness
        _check_fitness(env, fitness)
        max_steps, notice = episode_cap(env, env_cfg.id, env_cfg.max_steps)
    finally:
        env.close()
    try:
        vectorization = resolve_vectorization(env_cfg.id, env_cfg.kwargs, env_cfg.vectorization)
    except EnvError as error:
        raise ConfigError(str(error)) from None
    spec = RolloutSpec(
        env_id=env_cfg.id,
        adapter=adapter,
        env_kwargs=dict(env_cfg.kwargs),
        episodes=env_cfg.episodes,
        fitness=fitness,
        vectorization=vectorization,
        activation=sub_cfg.activation,
        max_steps=max_steps,
    )
    entry = get_algorithm(config.algorithm.name)
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 0]))
    try:
        algorithm = entry.create(
            adapter.substrate, config.algorithm.options, config.algorithm.pop_size, rng
        )
    except ValueError as error:
        raise ConfigError(f"algorithm '{config.algorithm.name}': {error}") from None
    pop_size = getattr(algorithm, "pop_size", config.algorithm.pop_size)
    out = Path(config.out) if config.out else default_out(config)
    resolved = replace(
        config,
        env=replace(env_cfg, fitness=fitness, vectorization=vectorization, max_steps=max_steps),
        algorithm=replace(config.algorithm, pop_size=pop_size),
        out=str(out),
    )
    budget = Budget(config.generations, config.max_env_steps, config.target)
    notices = () if notice is None else (notice,)
    return Prepared(resolved, adapter, spec, algorithm, budget, out, notices)
