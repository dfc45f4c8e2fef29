"""From a TrainConfig to ready-to-run parts, validating everything before anything is written.

:func:`prepare` builds the env once (to read its spaces), the adapter and substrate, the rollout
spec and the algorithm, and resolves every default that depends on them (fitness, population
size, vectorization). Only then does the caller create the run folder and the evaluator.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import gymnasium as gym
import numpy as np

from hyper_trainers.algorithms import Algorithm, get_algorithm
from hyper_trainers.core import envs
from hyper_trainers.core.adapter import SubstrateAdapter, UnsupportedSpaceError, planned_sizes
from hyper_trainers.core.envs import (
    EnvError,
    make_env,
    resolve_vectorization,
    team_size_of,
)
from hyper_trainers.core.evaluators import make_evaluator
from hyper_trainers.core.evaluators.base import Evaluator
from hyper_trainers.core.limits import MemoryLimitError, check_memory, count
from hyper_trainers.core.rollout import FITNESS_BUILTINS, RolloutSpec, rollout_bytes
from hyper_trainers.core.substrate import check_substrate_size
from hyper_trainers.core.trainer import Budget
from hyper_trainers.core.traits import EnvTraits, env_traits
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.core.weight_mapping import WeightMapping
from hyper_trainers.runs.config import TrainConfig
from hyper_trainers.runs.folder import config_document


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
    traits: EnvTraits = field(default_factory=EnvTraits)  # what the env says of itself

    def make_evaluator(self) -> Evaluator:
        evaluator = self.config.evaluator
        return make_evaluator(evaluator.name, self.spec, evaluator.options())

    def config_json(self) -> dict[str, Any]:
        """What ``config.json`` holds: the resolved config, the package version and the seed."""
        return config_document(
            self.config.to_dict(), self.config.seed, substrate=self.adapter.substrate.describe()
        )


def _size_source(config: TrainConfig) -> str:
    """The config value a memory error blames: the sensor grid if set, else the hidden layer if
    set, else the env (its observation size)."""
    grid = config.env.kwargs.get("sensor_grid")
    if grid is not None:
        return f"env.kwargs.sensor_grid={list(grid) if isinstance(grid, tuple) else grid}"
    if config.substrate.hidden:
        return f"substrate.hidden={config.substrate.hidden}"
    return f"env '{config.env.id}'"


def _check_hidden(env: Any, hidden: int) -> None:
    """The generic substrate's hidden layer alone (every neuron reads every input), checked
    before the adapter lays it out."""
    if hidden:
        try:
            n_in = int(gym.spaces.flatdim(env.observation_space))
        except (TypeError, ValueError):
            n_in = 1
        try:
            check_substrate_size(n_in, hidden, hidden * (n_in + 1))
        except MemoryLimitError as error:
            raise MemoryLimitError(f"substrate.hidden={hidden}: {error}") from None


def _check_population(
    config: TrainConfig,
    n_inputs: int,
    n_neurons: int,
    batch: int,
    team_size: int = 1,
    copy_nbytes: int = 0,
) -> None:
    """The decoded networks and env copies of one generation, before the algorithm exists
    (a team's robots each have their own env copy and recurrent state). ``copy_nbytes``: what
    the env says one copy holds (``env.unwrapped.copy_nbytes``, ViVAE's arena and sensors), the
    same whatever evaluator splits the population."""
    episodes = config.env.episodes * team_size
    each = f" × {count(config.env.episodes)} episodes" if config.env.episodes > 1 else ""
    each += f" × {count(team_size)} robots" if team_size > 1 else ""
    check_memory(
        f"{_size_source(config)} gives a substrate of {count(n_inputs)} inputs and "
        f"{count(n_neurons)} neurons; its weights and env copies for a population "
        f"of {count(batch)}{each}",
        rollout_bytes(batch, episodes, n_inputs, n_neurons) + float(batch) * episodes * copy_nbytes,
    )


def _check_planned_population(
    config: TrainConfig, env: Any, team_size: int, copy_nbytes: int
) -> None:
    """:func:`_check_population` before the substrate is built, from the sizes it will have:
    a sensor grid of 2000 × 2000 fails here in milliseconds, instead of after seconds and
    gigabytes of substrate. The batch is sized for a stand-in with the parameters of those
    sizes' input and neuron weights (CMA-ES's default population grows with them)."""
    sizes = planned_sizes(env, config.substrate.hidden)
    if sizes is None:  # the adapter refuses the env's spaces, with its own message
        return
    n_inputs, n_neurons = sizes
    stand_in = SimpleNamespace(n_parameters=n_inputs * n_neurons + n_neurons * n_neurons)
    entry = get_algorithm(config.algorithm.name)
    batch = entry.batch(stand_in, config.algorithm.options, config.algorithm.pop_size)  # type: ignore[arg-type]
    _check_population(config, n_inputs, n_neurons, batch, team_size, copy_nbytes)


def _fitted(adapter: SubstrateAdapter, config: TrainConfig) -> SubstrateAdapter:
    """The adapter with the substrate the algorithm runs on (its registry entry's ``fit``:
    ES-HyperNEAT keeps the inputs and outputs and sets the updates per step)."""
    fit = get_algorithm(config.algorithm.name).fit
    if fit is None:
        return adapter
    try:
        substrate = fit(adapter.substrate, config.algorithm.options)
    except ValueError as error:
        raise ConfigError(f"algorithm '{config.algorithm.name}': {error}") from None
    return replace(adapter, substrate=substrate)


def check_fitness(env: Any, fitness: str) -> None:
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


def _team_size(env: Any, env_id: str) -> int:
    try:
        return team_size_of(env, env_id)
    except EnvError as error:
        raise ConfigError(f"env.robots=all: {error}") from None


def default_out(config: TrainConfig) -> Path:
    name = config.env.id.split(":")[-1]
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{config.algorithm.name}-{name}-s{config.seed}-{stamp}"


def prepare(config: TrainConfig) -> Prepared:
    """Build and validate every part of a run (ConfigError/EnvError carry one-line messages)."""
    env_cfg, sub_cfg = config.env, config.substrate
    env = make_env(env_cfg.id, env_cfg.kwargs)
    traits = env_traits(env)
    try:
        env.action_space.seed(0)
        _check_hidden(env, sub_cfg.hidden)
        team_size = 1 if env_cfg.robots == "first" else _team_size(env, env_cfg.id)
        copy_nbytes = traits.copy_nbytes
        _check_planned_population(config, env, team_size, copy_nbytes)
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
        except MemoryLimitError as error:
            raise MemoryLimitError(f"{_size_source(config)}: {error}") from None
        mapping = WeightMapping(
            sub_cfg.weight_threshold, sub_cfg.weight_amplitude, sub_cfg.weight_squash
        )
        adapter = replace(adapter, substrate=replace(adapter.substrate, mapping=mapping))
        adapter = _fitted(adapter, config)
        fitness = env_cfg.fitness or traits.default_fitness
        check_fitness(env, fitness)
        max_steps, notice = envs.episode_cap(env, env_cfg.id, env_cfg.max_steps)
    finally:
        env.close()
    try:
        vectorization = resolve_vectorization(env_cfg.id, env_cfg.kwargs, env_cfg.vectorization)
    except EnvError as error:
        raise ConfigError(str(error)) from None
    if team_size > 1 and vectorization != "native":
        raise ConfigError(
            f"env.robots=all needs the env's native vector env (teams), but env "
            f"'{env_cfg.id}' runs with vectorization '{vectorization}'"
        )
    spec = RolloutSpec(
        env_id=env_cfg.id,
        adapter=adapter,
        env_kwargs=dict(env_cfg.kwargs),
        team_size=team_size,
        episodes=env_cfg.episodes,
        fitness=fitness,
        vectorization=vectorization,
        activation=sub_cfg.activation,
        max_steps=max_steps,
    )
    entry = get_algorithm(config.algorithm.name)
    batch = entry.batch(adapter.substrate, config.algorithm.options, config.algorithm.pop_size)
    substrate = adapter.substrate
    neurons = substrate.n_neurons
    if entry.neurons is not None:
        neurons = entry.neurons(substrate, config.algorithm.options)
    _check_population(config, substrate.n_inputs, neurons, batch, team_size, copy_nbytes)
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 0]))
    try:
        algorithm = entry.create(
            adapter.substrate, config.algorithm.options, config.algorithm.pop_size, rng
        )
    except MemoryLimitError:
        raise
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
    return Prepared(resolved, adapter, spec, algorithm, budget, out, notices, traits)
