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
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from hyper_trainers.core.adapter import SubstrateAdapter
from hyper_trainers.core.envs import make_vector_env
from hyper_trainers.core.network import BatchedNetwork, NetworkParams

FITNESS_BUILTINS = ("return", "mean_reward")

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
    """

    fitness: np.ndarray
    episode_fitness: np.ndarray
    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    env_steps: int

    @staticmethod
    def concatenate(parts: Sequence[Evaluation]) -> Evaluation:
        return Evaluation(
            np.concatenate([p.fitness for p in parts]),
            np.concatenate([p.episode_fitness for p in parts]),
            np.concatenate([p.episode_returns for p in parts]),
            np.concatenate([p.episode_lengths for p in parts]),
            sum(p.env_steps for p in parts),
        )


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
        pop, k, team = len(params), spec.episodes, spec.team_size
        copies = k * team  # networks per individual: one per robot of each episode
        n = pop * copies
        key = spec.env_key(n)
        if key not in self._envs:
            self._envs[key] = make_vector_env(
                spec.env_id, spec.env_kwargs, n, spec.vectorization, team
            )
        envs = self._envs[key]
        substrate = spec.adapter.substrate
        net = BatchedNetwork(params, copies, spec.activation, substrate.activation_steps)
        encode, decode = (
            spec.adapter.observation,
            spec.adapter.action.for_activation(spec.activation),
        )
        outputs = substrate.output_selector
        info_key = None if spec.fitness in FITNESS_BUILTINS else spec.fitness

        # A native env that can skip the info entries unread here (ViVAE's) reports them for
        # every copy at every step, so while every episode is live only the latest step's value
        # can be the fitness: the loop below asks for none and reads that one once, at the end.
        select_info = getattr(envs, "select_info", None)
        current_info = getattr(envs, "current_info", None)
        deferred = select_info is not None and current_info is not None
        if deferred:
            select_info(())
        wanted = () if info_key is None else (info_key,)
        obs, _ = envs.reset(seed=int(seed) + offset * k)
        returns = np.zeros(n)
        info_values = np.full(n, np.nan)
        max_steps = spec.max_steps
        present_key = None if info_key is None else "_" + info_key
        steps = 0
        # While every episode is live (most of a generation: fixed-length episodes end
        # together), the masks are all True and the updates below skip them; the arithmetic
        # is the same (a masked add of all-True is a plain add).
        done = None
        while max_steps is None or steps < max_steps:
            state = net.step(encode(obs).reshape(pop, copies, -1))
            actions = decode(state[..., outputs].reshape(n, -1))
            obs, reward, terminated, truncated, infos = envs.step(actions)
            returns += reward
            if not deferred:
                _record_info(info_values, infos, info_key, present_key)
            steps += 1
            done = terminated | truncated
            if done.any():
                break
        if deferred:
            if steps:
                _record_info(info_values, current_info(wanted), info_key, present_key)
            select_info(wanted)  # episodes end at different times: read every step from now
        lengths = np.full(n, steps, dtype=np.int64)
        if done is not None and not done.all():
            live = ~done
            while live.any():
                if max_steps is not None and steps >= max_steps:
                    break
                state = net.step(encode(obs).reshape(pop, copies, -1))
                actions = decode(state[..., outputs].reshape(n, -1))
                obs, reward, terminated, truncated, infos = envs.step(actions)
                # masked updates (multiply/where) rather than boolean indexing: cheaper
                returns += np.where(live, reward, 0.0)  # not reward * live: inf * 0 is NaN
                lengths += live
                if info_key is not None and info_key in infos:
                    update = live & infos.get(present_key, True)
                    np.putmask(info_values, update, infos[info_key])
                live &= ~(terminated | truncated)
                steps += 1

        if info_key is None:
            per_episode = returns if spec.fitness == "return" else returns / np.maximum(lengths, 1)
        else:
            if np.isnan(info_values).all():
                raise KeyError(
                    f"fitness info key '{info_key}' is not reported by env '{spec.env_id}'"
                )
            per_episode = info_values
        episode_fitness = _per_episode(per_episode, pop, k, team)
        return Evaluation(
            fitness=episode_fitness.mean(axis=1),
            episode_fitness=episode_fitness,
            episode_returns=_per_episode(returns, pop, k, team),
            episode_lengths=lengths.reshape(pop, k, team).max(axis=2),
            env_steps=int(lengths.sum()),
        )


def _per_episode(values: np.ndarray, pop: int, k: int, team: int) -> np.ndarray:
    """(P·K·R,) per robot → (P, K), the mean over each episode's robots (itself when R = 1)."""
    return values.reshape(pop, k) if team == 1 else values.reshape(pop, k, team).mean(axis=2)


def _record_info(
    values: np.ndarray, infos: Mapping[str, Any], key: str | None, present_key: str | None
) -> None:
    """Copy the info entry ``key`` into ``values`` where it is present (every episode live)."""
    if key is not None and key in infos:
        if present_key in infos:
            np.putmask(values, infos[present_key], infos[key])
        else:
            np.copyto(values, infos[key], casting="unsafe")


_WORKER_ROLLOUT: Rollout | None = None


def run_chunk(spec: RolloutSpec, params: NetworkParams, seed: int, offset: int) -> Evaluation:
    """Entry point for worker processes and Ray tasks: one Rollout per process, reused."""
    global _WORKER_ROLLOUT
    if _WORKER_ROLLOUT is None:
        _WORKER_ROLLOUT = Rollout()
    return _WORKER_ROLLOUT.run(spec, params, seed, offset)
