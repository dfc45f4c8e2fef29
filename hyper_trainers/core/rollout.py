"""Running a batch of networks in vector envs: the hot path every evaluator shares.

Seeding contract: episode k of individual p (counted from the start of the population, not of a
chunk) is reset with seed ``generation_seed + p·K + k``. Vector envs seed copy i of a batch reset
with ``s`` as ``s + i``, so a chunk starting at individual ``offset`` resets with
``generation_seed + offset·K`` and every individual sees the same episodes however the population
is split — the reason serial, process and Ray evaluation give identical fitness.

Teams (``RolloutSpec.team_size = R > 1``): each episode is an arena of R robots, every robot
driven by its own copy of the individual's network (its own recurrent state). The native vector
env holds P·K·R sub-envs, robot r of episode k of individual p at ``(p·K + k)·R + r``, and seeds
arena t with ``s + t``, so the seeds above still name episodes (arenas) and the contract holds.
An episode's fitness and return are the means over its robots, its length theirs (a team ends
together); ``env_steps`` counts robot-steps (one controller step of one robot, what a step of a
single-robot run is).

Held-out episodes (``RolloutSpec.shared_episodes``) are the same K for every individual: each
is reset with seeds ``seed … seed + K - 1`` whatever its place in the population, so that the
controllers scored on them are compared on the same episodes.

Beside the fitness, the rollout gathers the spec's ``measures`` in the same pass (each a fitness
measure: the return, the mean reward or an info key's value at the episode's end), per episode,
and the spec's behaviour ``descriptors`` (info keys read as the measures are,
:mod:`hyper_trainers.core.descriptors`): ``Evaluation.descriptors`` holds each individual's mean
over its episodes, the same bits under any split of the population.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from hyper_trainers.core.adapter import SubstrateAdapter
from hyper_trainers.core.envs import make_vector_env
from hyper_trainers.core.fitness import FITNESS_BUILTINS as FITNESS_BUILTINS
from hyper_trainers.core.fitness import episode_fitness, info_key
from hyper_trainers.core.network import BatchedNetwork, NetworkParams
from hyper_trainers.core.traits import info_switch

#: copies of a generation's decoded weights alive at once: the decoded ``NetworkParams``, the
#: ``BatchedNetwork``'s transposed copy and the scaled temporary that copy is made from
WEIGHT_COPIES = 3


def rollout_bytes(pop: int, episodes: int, n_inputs: int, n_neurons: int) -> float:
    """Bytes a generation's rollout holds: the decoded networks, and for each of the
    ``pop × episodes`` env copies its observation (as the env returns it, encoded, fed to the
    network) and neuron states (state, sums, activation, outputs), all float64."""
    weights = WEIGHT_COPIES * NetworkParams.nbytes_for(pop, n_inputs, n_neurons)
    return weights + 8.0 * pop * episodes * (3 * n_inputs + 4 * n_neurons)


def generation_seed(run_seed: int, generation: int) -> int:
    """The base episode seed of a generation, hashed from (run seed, generation) so that runs
    with nearby seeds do not share episodes."""
    state = np.random.SeedSequence([int(run_seed), int(generation)]).generate_state(1)
    return int(state[0] >> 1)  # 31 bits: safe for envs that store seeds in an int32


@dataclass(frozen=True, eq=False)
class Evaluation:
    """Fitness and per-episode statistics of P individuals × K episodes.

    Attributes:
        fitness: (P,) mean of ``episode_fitness`` over the K episodes.
        episode_fitness: (P, K) the configured fitness of each episode.
        episode_returns: (P, K) undiscounted returns.
        episode_lengths: (P, K) steps until termination or truncation.
        env_steps: steps taken by live episodes (what an env-step budget counts).
        episode_measures: measure → (P, K) its value in each episode (the spec's
            ``measures``; NaN where an info key was not reported).
        episode_descriptors: descriptor → (P, K) its value in each episode (the spec's
            ``descriptors``, in order; a team's the mean over its robots).
    """

    fitness: np.ndarray
    episode_fitness: np.ndarray
    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    env_steps: int
    episode_measures: Mapping[str, np.ndarray] = field(default_factory=dict)
    episode_descriptors: Mapping[str, np.ndarray] = field(default_factory=dict)

    @staticmethod
    def concatenate(parts: Sequence[Evaluation]) -> Evaluation:
        return Evaluation(
            np.concatenate([p.fitness for p in parts]),
            np.concatenate([p.episode_fitness for p in parts]),
            np.concatenate([p.episode_returns for p in parts]),
            np.concatenate([p.episode_lengths for p in parts]),
            sum(p.env_steps for p in parts),
            _joined([p.episode_measures for p in parts]),
            _joined([p.episode_descriptors for p in parts]),
        )

    @property
    def descriptors(self) -> np.ndarray:
        """``(P, D)`` each individual's behaviour descriptors: the mean of each over its
        episodes, in the spec's order (``D = 0``: the run collects none)."""
        columns = [values.mean(axis=1) for values in self.episode_descriptors.values()]
        if not columns:
            return np.zeros((len(self.fitness), 0))
        return np.stack(columns, axis=1)

    def measures_of(self, index: int) -> dict[str, float]:
        """Individual ``index``'s mean of each measure over its episodes."""
        return {key: float(np.mean(values[index])) for key, values in self.episode_measures.items()}


def _joined(parts: Sequence[Mapping[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Per-key arrays of consecutive chunks of a population, joined in order."""
    return {key: np.concatenate([part[key] for part in parts]) for key in parts[0]}


@dataclass(frozen=True, eq=False)
class RolloutSpec:
    """Everything a (possibly remote) worker needs to evaluate networks; plain picklable data.

    Attributes:
        env_id: a Gymnasium id, ``module:EnvId`` allowed.
        env_kwargs: keyword arguments for ``gymnasium.make``.
        adapter: the observation encoder and action decoder (and substrate) for the env.
        episodes: K, episodes per individual, averaged into its fitness.
        fitness: ``"return"``, ``"mean_reward"`` (return / length) or an ``info`` key whose value at
            the episode's last step is the fitness (ViVAE: ``"average_speed"``).
        vectorization: ``"native"`` or ``"sync"`` (resolved; see ``envs.resolve_vectorization``).
        activation: the neurons' activation name.
        max_steps: optional cap on episode length, for envs without a time limit.
        team_size: R, robots per episode, all driven by the individual's network and scored
            by their mean (1 = one robot; R > 1 needs a native team env, see
            ``envs.team_size_of``).
        measures: what is gathered beside the fitness, each a measure as ``fitness`` is.
        shared_episodes: every individual plays the same K episodes, seeded ``seed + k``
            (held-out episodes), instead of its own by the seeding contract.
        descriptors: the behaviour descriptors gathered beside the fitness, each an info key
            read at the episode's end.
    """

    env_id: str
    adapter: SubstrateAdapter
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    episodes: int = 1
    fitness: str = "return"
    vectorization: Literal["native", "sync"] = "sync"
    activation: str = "bipolar_sigmoid"
    max_steps: int | None = None
    team_size: int = 1
    measures: tuple[str, ...] = ()
    shared_episodes: bool = False
    descriptors: tuple[str, ...] = ()

    def info_keys(self) -> tuple[str, ...]:
        """The info keys an episode's end is read for: the fitness's, the measures', then the
        descriptors'."""
        measures = (self.fitness, *self.measures, *self.descriptors)
        keys = [info_key(measure) for measure in measures]
        return tuple(dict.fromkeys(key for key in keys if key is not None))

    def reset_seeds(self, seed: int, pop: int, offset: int) -> int | list[int]:
        """The vector env's reset seed for ``pop`` individuals from ``offset`` on (a list
        when every individual plays the same episodes)."""
        k = self.episodes
        if self.shared_episodes:
            return [int(seed) + j for _ in range(pop) for j in range(k)]
        return int(seed) + offset * k

    def env_key(self, num_envs: int) -> str:
        """Identifies the vector env a batch of ``num_envs`` needs (cache key)."""
        return json.dumps(
            [self.env_id, dict(self.env_kwargs), self.vectorization, num_envs, self.team_size],
            sort_keys=True,
        )


class Rollout:
    """Evaluates batches of networks, keeping the vector envs it built for reuse.

    Building an env (parsing a scenario, rasterising it) costs more than resetting it, and
    populations keep their size, so each batch size gets its env once.
    """

    def __init__(self) -> None:
        self._envs: dict[str, Any] = {}

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()

    def run(
        self, spec: RolloutSpec, params: NetworkParams, seed: int, offset: int = 0
    ) -> Evaluation:
        """Evaluate ``params`` (individuals ``offset`` … ``offset + P - 1`` of a population).

        Args:
            spec: what to run.
            params: P networks.
            seed: the generation's base episode seed (:func:`generation_seed`).
            offset: index of ``params[0]`` in the whole population (for the seeding contract).
        """
        pop, k = len(params), spec.episodes
        copies = k * spec.team_size  # networks per individual: one per robot of each episode
        envs = self._env(spec, pop * copies)
        act, _ = batch_policy(params, spec, copies)
        # A native env that can skip the info entries unread here (ViVAE's) reports them for
        # every copy at every step, so while every episode is live only the latest step's value
        # can be the fitness: the first phase asks for none and reads that one once, at its end
        # (the env's fast-info trait, hyper_trainers.core.traits.info_switch).
        switch = info_switch(envs)
        if switch is not None:
            switch.select(())
        wanted = spec.info_keys()
        episodes = _Episodes(pop * copies, wanted, read_info=switch is None)
        obs, _ = envs.reset(seed=spec.reset_seeds(seed, pop, offset))
        # Two phases of one loop: while every episode is live (most of a generation: fixed-length
        # episodes end together) a step is recorded with plain adds, after the first ends with
        # masked ones; the arithmetic is the same (a masked add of all-True is a plain add).
        obs, steps = _step_until(envs, act, obs, 0, spec.max_steps, episodes.record_all_live)
        if switch is not None:
            if steps:
                episodes.record_info(switch.current(wanted))
            switch.select(wanted)  # episodes end at different times: read every step from now
        if episodes.some_still_live(steps):
            _step_until(envs, act, obs, steps, spec.max_steps, episodes.record_some_live)
        return episodes.evaluation(spec, pop)

    def _env(self, spec: RolloutSpec, n: int) -> Any:
        """The vector env of ``n`` copies ``spec`` needs, built at its first use."""
        key = spec.env_key(n)
        if key not in self._envs:
            self._envs[key] = make_vector_env(
                spec.env_id, spec.env_kwargs, n, spec.vectorization, spec.team_size
            )
        return self._envs[key]


#: What a vector env's step returns: observations, rewards, terminated, truncated, infos.
Step = tuple[Any, np.ndarray, np.ndarray, np.ndarray, Mapping[str, Any]]


def _step_until(
    envs: Any,
    act: Callable[[Any], Any],
    obs: Any,
    steps: int,
    max_steps: int | None,
    record: Callable[[Step], bool],
) -> tuple[Any, int]:
    """The step loop: the networks ``act`` on ``obs``, the envs step, ``record`` takes the step;
    until ``record`` says stop or ``max_steps`` steps are taken (``steps`` were before the call).
    Returns the last observations and the steps taken in all."""
    while max_steps is None or steps < max_steps:
        step = envs.step(act(obs))
        obs = step[0]
        steps += 1
        if not record(step):
            break
    return obs, steps


class _Episodes:
    """What a batch's n episodes (of P individuals × K episodes × R robots) have gathered so far:
    returns, lengths, and the latest value of each info entry read where it is one."""

    def __init__(self, n: int, info_keys: Sequence[str], read_info: bool) -> None:
        self.returns = np.zeros(n)
        self.lengths = np.zeros(n, dtype=np.int64)  # set at the end of the live phase
        self.info_values = {key: np.full(n, np.nan) for key in info_keys}
        self.read_info = read_info  # False: the info entries are read once, after the live phase
        self.done: np.ndarray | None = None  # which ended at the live phase's last step
        self.live = np.ones(n, dtype=bool)  # which go on, from the end of the live phase

    def record_info(self, infos: Mapping[str, Any]) -> None:
        """Copy the info entries of a step every episode was live for where they are present."""
        for key, values in self.info_values.items():
            if key in infos:
                present = infos.get("_" + key)
                if present is not None:
                    np.putmask(values, present, infos[key])
                else:
                    np.copyto(values, infos[key], casting="unsafe")

    def record_all_live(self, step: Step) -> bool:
        """A step every episode took; whether every one goes on."""
        _, reward, terminated, truncated, infos = step
        self.returns += reward
        if self.read_info:
            self.record_info(infos)
        self.done = terminated | truncated
        return not self.done.any()

    def some_still_live(self, steps: int) -> bool:
        """After the live phase's ``steps``: its lengths recorded, whether any episode goes on."""
        self.lengths = np.full(len(self.returns), steps, dtype=np.int64)
        if self.done is None or self.done.all():
            return False
        self.live = ~self.done
        return True

    def record_some_live(self, step: Step) -> bool:
        """A step some episodes took (the ended ones' are ignored); whether any goes on."""
        _, reward, terminated, truncated, infos = step
        live = self.live
        # masked updates (multiply/where) rather than boolean indexing: cheaper
        self.returns += np.where(live, reward, 0.0)  # not reward * live: inf * 0 is NaN
        self.lengths += live
        for key, values in self.info_values.items():
            if key in infos:
                np.putmask(values, live & infos.get("_" + key, True), infos[key])
        live &= ~(terminated | truncated)
        return bool(live.any())

    def evaluation(self, spec: RolloutSpec, pop: int) -> Evaluation:
        """The configured fitness, the measures and the statistics, per individual and
        episode: each episode's the mean over its robots
        (:func:`hyper_trainers.core.fitness.episode_fitness`)."""
        shape = (pop, spec.episodes, spec.team_size)  # robot r of episode k of individual p
        returns, lengths = self.returns.reshape(shape), self.lengths.reshape(shape)
        key = info_key(spec.fitness)
        if key is not None and np.isnan(self.info_values[key]).all():
            raise KeyError(f"fitness info key '{key}' is not reported by env '{spec.env_id}'")

        def scored(measure: str) -> np.ndarray:
            values = self.info_values.get(info_key(measure) or "")
            info = None if values is None else values.reshape(shape)
            return episode_fitness(measure, returns, lengths, info)

        fitness = scored(spec.fitness)
        return Evaluation(
            fitness=fitness.mean(axis=1),
            episode_fitness=fitness,
            episode_returns=episode_fitness("return", returns, lengths),
            episode_lengths=lengths.max(axis=2),
            env_steps=int(self.lengths.sum()),
            episode_measures={measure: scored(measure) for measure in spec.measures},
            episode_descriptors={name: scored(name) for name in spec.descriptors},
        )


def batch_policy(
    params: NetworkParams, spec: RolloutSpec, copies: int = 1
) -> tuple[Callable[[Any], Any], Callable[[], None]]:
    """The P networks ``params`` as the policy of ``P × copies`` env copies, and the reset of
    their states.

    Copy ``p·copies + c`` (the rollout's order: episode and robot within individual p) is driven
    by copy c of network p, with its own recurrent state. The policy takes the copies'
    observations, batched as a vector env returns them (for one copy, a single env's one
    observation will do), and returns their actions as a batch, as a vector env takes them.
    The rollout and replay both act through it, so a replayed controller acts as in training,
    bit for bit.
    """
    pop, substrate = len(params), spec.adapter.substrate
    n = pop * copies
    net = BatchedNetwork(params, copies, spec.activation, substrate.activation_steps)
    encode = spec.adapter.observation
    decode = spec.adapter.action.for_activation(spec.activation)
    outputs = substrate.output_selector

    def act(obs: Any) -> Any:
        state = net.step(encode(obs).reshape(pop, copies, -1))
        return decode(state[..., outputs].reshape(n, -1))

    return act, net.reset


_WORKER_ROLLOUT: Rollout | None = None


def run_chunk(spec: RolloutSpec, params: NetworkParams, seed: int, offset: int) -> Evaluation:
    """Entry point for worker processes and Ray tasks: one Rollout per process, reused."""
    global _WORKER_ROLLOUT
    if _WORKER_ROLLOUT is None:
        _WORKER_ROLLOUT = Rollout()
    return _WORKER_ROLLOUT.run(spec, params, seed, offset)
