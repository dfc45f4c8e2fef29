"""From a TrainConfig to ready-to-run parts, validating everything before anything is written.

:func:`prepare` builds the env once (to read its spaces), the adapter and substrate, the rollout
spec and the algorithm, and resolves every default that depends on them (fitness, population
size, vectorization). Only then does the caller create the run folder and the evaluator.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from hyper_trainers.algorithms import Algorithm, Plan, get_algorithm
from hyper_trainers.core import envs
from hyper_trainers.core.adapter import SubstrateAdapter, UnsupportedSpaceError, planned_sizes
from hyper_trainers.core.descriptors import DescriptorSpace, resolve_descriptors
from hyper_trainers.core.envs import (
    EnvError,
    make_env,
    resolve_vectorization,
    team_size_of,
)
from hyper_trainers.core.evaluators import make_evaluator
from hyper_trainers.core.evaluators.base import Evaluator
from hyper_trainers.core.fitness import (
    FITNESS_BUILTINS,
    check_fitness,
    reported_keys,
    resolve_measures,
)
from hyper_trainers.core.heldout import (
    HELDOUT_STEPS,
    HeldoutEpisodes,
    HeldoutScorer,
    heldout_columns,
)
from hyper_trainers.core.limits import MemoryLimitError, check_memory, count
from hyper_trainers.core.rollout import RolloutSpec, rollout_bytes
from hyper_trainers.core.substrate import SubstrateSizes
from hyper_trainers.core.trainer import METRIC_COLUMNS, Budget
from hyper_trainers.core.traits import EnvTraits, env_traits
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.core.weight_mapping import WeightMapping
from hyper_trainers.evolution.config import TrainConfig
from hyper_trainers.runs.config import HeldoutSet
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
    heldout: tuple[HeldoutEpisodes, ...] = ()  # the held-out sets, checked against the env
    spaces: tuple[Any, Any] = (None, None)  # the env's observation and action spaces
    #: the behaviour descriptors the rollout collects (``spec.descriptors``) with their ranges,
    #: for a quality-diversity algorithm's archive
    descriptors: DescriptorSpace = field(default_factory=DescriptorSpace)

    def make_evaluator(self) -> Evaluator:
        evaluator = self.config.evaluator
        return make_evaluator(evaluator.name, self.spec, evaluator.options())

    def make_heldout(self) -> HeldoutScorer | None:
        """The scorer of the held-out sets (None without any); the caller closes it."""
        if not self.heldout:
            return None
        return HeldoutScorer(self.heldout, self.config.heldout_top)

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


def _check_plan(
    config: TrainConfig, sizes: SubstrateSizes, plan: Plan, team_size: int, copy_nbytes: int
) -> None:
    """The run's one memory check, before anything is built: the decoded networks of a
    generation (``plan.batch`` of them, up to ``plan.neurons`` neurons each) and their env
    copies (a team's robots each have their own env copy and recurrent state; ``copy_nbytes``:
    what the env says one copy holds, the same whatever evaluator splits the population)."""
    episodes = config.env.episodes * team_size
    each = f" × {count(config.env.episodes)} episodes" if config.env.episodes > 1 else ""
    each += f" × {count(team_size)} robots" if team_size > 1 else ""
    n_inputs, batch = sizes.n_inputs, plan.batch
    check_memory(
        f"{_size_source(config)} gives a substrate of {count(n_inputs)} inputs and "
        f"{count(plan.neurons)} neurons; its weights and env copies for a population "
        f"of {count(batch)}{each}",
        rollout_bytes(batch, episodes, n_inputs, plan.neurons)
        + float(batch) * episodes * copy_nbytes,
    )


def _adapter(
    env: Any, traits: EnvTraits, config: TrainConfig, algorithm: type[Algorithm[Any]]
) -> SubstrateAdapter:
    """The adapter and its substrate with the run's weight mapping, fitted to the algorithm
    (ES-HyperNEAT keeps the inputs and outputs and sets the updates per step)."""
    sub_cfg = config.substrate
    try:
        adapter = SubstrateAdapter.from_env(
            env,
            hidden=sub_cfg.hidden,
            recurrent=sub_cfg.recurrent,
            coordinates=sub_cfg.coordinates,
            normalize_observations=sub_cfg.normalize_observations,
            traits=traits,
        )
    except UnsupportedSpaceError as error:
        raise ConfigError(f"env '{config.env.id}': {error}") from None
    except MemoryLimitError as error:
        raise MemoryLimitError(f"{_size_source(config)}: {error}") from None
    mapping = WeightMapping(
        sub_cfg.weight_threshold, sub_cfg.weight_amplitude, sub_cfg.weight_squash
    )
    substrate = replace(adapter.substrate, mapping=mapping)
    try:
        substrate = algorithm.fit(substrate, config.algorithm.options)
    except ValueError as error:
        raise ConfigError(f"algorithm '{config.algorithm.name}': {error}") from None
    return replace(adapter, substrate=substrate)


def _team_size(traits: EnvTraits, env_id: str) -> int:
    try:
        return team_size_of(traits, env_id)
    except EnvError as error:
        raise ConfigError(f"env.robots=all: {error}") from None


def default_out(config: TrainConfig) -> Path:
    name = config.env.id.split(":")[-1]
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{config.algorithm.name}-{name}-s{config.seed}-{stamp}"


@dataclass(frozen=True)
class _EnvFacts:
    """What one look at the env tells a run (read once, the env closed after)."""

    traits: EnvTraits
    team_size: int
    adapter: SubstrateAdapter
    fitness: str
    measures: tuple[str, ...]
    max_steps: int | None
    notice: str | None
    spaces: tuple[Any, Any]  # the observation and action spaces
    descriptors: DescriptorSpace


def _plan(
    config: TrainConfig, algorithm: type[Algorithm[Any]], env: Any, traits: EnvTraits
) -> tuple[int, Plan]:
    """Traits → the algorithm's plan → the one memory check, on ``env`` or its blueprint:
    the team size and the plan."""
    env_cfg = config.env
    team_size = 1 if env_cfg.robots == "first" else _team_size(traits, env_cfg.id)
    try:
        sizes = planned_sizes(env, traits, config.substrate.hidden, config.substrate.recurrent)
    except UnsupportedSpaceError as error:
        raise ConfigError(f"env '{env_cfg.id}': {error}") from None
    try:
        plan = algorithm.plan(sizes, config.algorithm.options, config.algorithm.pop_size)
    except ValueError as error:
        raise ConfigError(f"algorithm '{config.algorithm.name}': {error}") from None
    _check_plan(config, sizes, plan, team_size, traits.copy_nbytes)
    return team_size, plan


def _read_env(config: TrainConfig, algorithm: type[Algorithm[Any]]) -> tuple[_EnvFacts, Plan]:
    """Env → traits → the algorithm's plan → the one memory check → the adapter: the env
    built once, and nothing sized by the config allocated before it is checked. An env whose
    class has a ``blueprint`` is checked on it first, before it is built (a 2000 × 2000
    sensor grid takes ViVAE seconds and hundreds of MB to build)."""
    env_cfg = config.env
    blueprint = envs.env_blueprint(env_cfg.id, env_cfg.kwargs)
    if blueprint is not None:
        _plan(config, algorithm, blueprint, env_traits(blueprint))
    env = make_env(env_cfg.id, env_cfg.kwargs)
    try:
        traits = env_traits(env)
        env.action_space.seed(0)
        team_size, plan = _plan(config, algorithm, env, traits)
        adapter = _adapter(env, traits, config, algorithm)
        fitness = env_cfg.fitness or traits.default_fitness
        wanted = (fitness, *(traits.measures if env_cfg.measures is None else env_cfg.measures))
        wanted += env_cfg.descriptors or ()
        keys = reported_keys(env) if set(wanted) - set(FITNESS_BUILTINS) else set()
        check_fitness(env, fitness, keys)
        measures = resolve_measures(env, env_cfg.measures, traits.measures, keys)
        descriptors = resolve_descriptors(
            env_cfg.descriptors, traits.descriptors, keys, env_cfg.id, traits.absent_info
        )
        max_steps, notice = envs.episode_cap(env, env_cfg.id, env_cfg.max_steps)
        spaces = (env.observation_space, env.action_space)
    finally:
        env.close()
    facts = _EnvFacts(
        traits, team_size, adapter, fitness, measures, max_steps, notice, spaces, descriptors
    )
    return facts, plan


def check_heldout_env(where: str, held: HeldoutSet, spec: RolloutSpec, spaces: Any) -> int:
    """The env of the held-out set (or replay's episodes) ``where``: built, its spaces the
    training env's, the fitness and measures among its info keys (ConfigError naming
    ``where``); the bytes one copy holds."""
    try:
        env = make_env(spec.env_id, {**spec.env_kwargs, **held.env_kwargs})
    except EnvError as error:
        raise ConfigError(f"{where}: {error}") from None
    try:
        mismatch = envs.space_mismatch(env, spaces)
        if mismatch is not None:
            raise ConfigError(f"{where}: {mismatch}")
        env.action_space.seed(0)
        wanted = {spec.fitness, *spec.measures} - set(FITNESS_BUILTINS)
        missing = sorted(wanted - reported_keys(env)) if wanted else []
        if missing:
            raise ConfigError(f"{where}: its env does not report the info key '{missing[0]}'")
        return env_traits(env).copy_nbytes
    finally:
        env.close()


def _heldout(
    config: TrainConfig, spec: RolloutSpec, spaces: Any, plan: Plan
) -> tuple[HeldoutEpisodes, ...]:
    """The held-out sets as rollout specs of shared episodes, each env checked and the
    memory its top controllers' episodes take checked, and their columns distinct."""
    top = min(config.heldout_top, plan.pop_size)
    sets = []
    columns = [*METRIC_COLUMNS, *(f"best_{m}" for m in spec.measures), HELDOUT_STEPS]
    columns += [f"best_desc_{name}" for name in spec.descriptors]
    for name, held in config.heldout.items():
        copy_nbytes = check_heldout_env(f"heldout.{name}", held, spec, spaces)
        episodes = held.episodes * spec.team_size
        n_inputs = spec.adapter.substrate.n_inputs
        check_memory(
            f"heldout.{name}: {count(top)} controllers × {count(held.episodes)} episodes",
            rollout_bytes(top, episodes, n_inputs, plan.neurons)
            + float(top) * episodes * copy_nbytes,
        )
        kwargs = {**spec.env_kwargs, **held.env_kwargs}
        held_spec = replace(  # its scores are fitness and measures: no descriptors read
            spec, env_kwargs=kwargs, episodes=held.episodes, shared_episodes=True, descriptors=()
        )
        sets.append(HeldoutEpisodes(name, held_spec, held.seed))
        columns += heldout_columns(name, top, spec.measures)
    twice = sorted({c for c in columns if columns.count(c) > 1})
    if twice:
        raise ConfigError(f"heldout: the column '{twice[0]}' would be written twice; rename a set")
    return tuple(sets)


def _vectorization(config: TrainConfig, team_size: int) -> Literal["native", "sync"]:
    env_cfg = config.env
    try:
        vectorization = resolve_vectorization(env_cfg.id, env_cfg.kwargs, env_cfg.vectorization)
    except EnvError as error:
        raise ConfigError(str(error)) from None
    if team_size > 1 and vectorization != "native":
        raise ConfigError(
            f"env.robots=all needs the env's native vector env (teams), but env "
            f"'{env_cfg.id}' runs with vectorization '{vectorization}'"
        )
    return vectorization


def prepare(config: TrainConfig) -> Prepared:
    """Build and validate every part of a run (ConfigError/EnvError carry one-line messages),
    one way down: env → traits → the algorithm's plan → one memory check → create."""
    env_cfg, name = config.env, config.algorithm.name
    algorithm_cls = get_algorithm(name)
    facts, plan = _read_env(config, algorithm_cls)
    vectorization = _vectorization(config, facts.team_size)
    spec = RolloutSpec(
        env_id=env_cfg.id,
        adapter=facts.adapter,
        env_kwargs=dict(env_cfg.kwargs),
        team_size=facts.team_size,
        episodes=env_cfg.episodes,
        fitness=facts.fitness,
        vectorization=vectorization,
        activation=config.substrate.activation,
        max_steps=facts.max_steps,
        measures=facts.measures,
        descriptors=facts.descriptors.names,
    )
    heldout = _heldout(config, spec, facts.spaces, plan)
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 0]))
    try:
        algorithm = algorithm_cls.create(
            facts.adapter.substrate, config.algorithm.options, config.algorithm.pop_size, rng
        )
    except MemoryLimitError:
        raise
    except ValueError as error:
        raise ConfigError(f"algorithm '{name}': {error}") from None
    out = Path(config.out) if config.out else default_out(config)
    resolved = replace(
        config,
        env=replace(
            env_cfg,
            fitness=facts.fitness,
            vectorization=vectorization,
            max_steps=facts.max_steps,
            measures=facts.measures,
        ),
        algorithm=replace(config.algorithm, pop_size=plan.pop_size),
        out=str(out),
        heldout_top=min(config.heldout_top, plan.pop_size) if heldout else config.heldout_top,
    )
    budget = Budget(config.generations, config.max_env_steps, config.target)
    notices = () if facts.notice is None else (facts.notice,)
    return Prepared(
        resolved,
        facts.adapter,
        spec,
        algorithm,
        budget,
        out,
        notices,
        facts.traits,
        heldout,
        facts.spaces,
        facts.descriptors,
    )
