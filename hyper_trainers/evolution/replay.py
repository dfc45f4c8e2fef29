"""An evolution run's controller, rebuilt from its folder and played (behind ``hyper-train replay``
and ``show``, the study's behaviour and transfer measures).

By default the controller replays the very episodes it was scored on (episode seeds derived from
the run seed, its generation and its index in that generation, see
:mod:`hyper_trainers.core.rollout`), through the same rollout code as training, so the printed
fitness equals the logged one. A team run (``env.robots=all``) replays in its team vector env of
one arena, every robot driven by its own copy of the network.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hyper_trainers.core.envs import EnvError, make_vector_env, resolve_spec
from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.rollout import Rollout, RolloutSpec, batch_policy, generation_seed
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.evolution.config import TrainConfig
from hyper_trainers.evolution.prepare import Prepared, check_heldout_env, prepare
from hyper_trainers.runs.config import HeldoutSet
from hyper_trainers.runs.replay import Controller, Policy, ReplayParts
from hyper_trainers.runs.saved import (
    MISSING,
    ReplayError,
    RunFolderError,
    bad_field,
    count_field,
    fitness_field,
    read_json,
    run_config,
)


def array_field(data: dict[str, Any], path: Path, key: str, shape: tuple[int, ...]) -> np.ndarray:
    """A finite float array of exactly ``shape`` (a network's weights)."""
    value = data.get(key, MISSING)
    expected = f"a finite {' x '.join(map(str, shape))} array of numbers"
    if value is MISSING:
        raise bad_field(path, key, expected, value)
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise bad_field(path, key, expected, value) from None
    if array.shape != shape or not np.all(np.isfinite(array)):
        got = f"shape {' x '.join(map(str, array.shape)) or 'scalar'}"
        if array.shape == shape:
            got = "non-finite values"
        raise ReplayError(f"'{path}': field '{key}' must be {expected}, got {got}")
    return array


def network_field(data: dict[str, Any], path: Path, n_inputs: int, n_neurons: int) -> Any:
    """``best.json``'s decoded network, checked against the run's substrate: its ``n_neurons``
    neurons, or more where an encoding adds hidden neurons after them (NEAT, ES-HyperNEAT)."""
    net = data.get("network", MISSING)
    if not isinstance(net, dict):
        raise bad_field(path, "network", "an object (w_in, w_rec, bias)", net)
    rows = net.get("w_in")
    n, i = n_neurons, n_inputs
    if isinstance(rows, list) and len(rows) > n_neurons:
        n = len(rows)
    try:
        arrays = [
            array_field(net, path, key, shape)
            for key, shape in (("w_in", (n, i)), ("w_rec", (n, n)), ("bias", (n,)))
        ]
    except RunFolderError as error:
        raise ReplayError(str(error).replace("field '", "field 'network.", 1)) from None
    return NetworkParams(*arrays)


def evolution_replay(
    folder: Path, generation: int | None = None, episodes: HeldoutSet | None = None
) -> ReplayParts:
    """An evolution run's best controller (or generation ``generation``'s best), replayed in the
    env it trained in: a team run's in its team vector env of one arena, every robot drawn.
    ``episodes``: other episodes to play instead (a held-out set, the starts or tracks of
    ``replay --starts/--tracks``), in the env with their ``env_kwargs``; its spaces must be the
    training env's."""
    prepared = load_prepared(folder)
    controller = load_controller(folder, prepared, generation)
    spec: RolloutSpec = prepared.spec
    if episodes is not None:
        try:
            check_heldout_env("the replayed episodes", episodes, spec, prepared.spaces)
        except (ConfigError, EnvError) as error:
            raise ReplayError(str(error)) from None
        spec = replace(spec, env_kwargs={**spec.env_kwargs, **episodes.env_kwargs})
        controller = replace(controller, seeds=episodes.seeds(), fitness=None)
    env_id, kwargs, team = spec.env_id, dict(spec.env_kwargs), spec.team_size

    def make_env(render_mode: str | None) -> gym.Env | gym.vector.VectorEnv:
        if team > 1:  # one arena of the team vector env: its frame shows every robot
            render = {} if render_mode is None else {"render_mode": "rgb_array"}
            return make_vector_env(env_id, {**kwargs, **render}, team, "native", team)
        return gym.make(resolve_spec(env_id).id, render_mode=render_mode, **kwargs)

    def make_policy() -> tuple[Policy, Callable[[], None]]:
        assert controller.params is not None
        return network_policy(controller.params, spec)

    def scored(seeds: Sequence[int]) -> np.ndarray:
        rollout = Rollout()
        try:
            one = replace(spec, episodes=1)
            assert controller.params is not None, "an evolution run's controller is a network"
            return np.array([rollout.run(one, controller.params, s).fitness[0] for s in seeds])
        finally:
            rollout.close()

    def make_batch_policy(n: int) -> tuple[Policy, Callable[[], None]]:
        assert controller.params is not None
        return batch_policy(controller.params, spec, n * team)

    return ReplayParts(
        controller, make_env, make_policy, spec.fitness, spec.max_steps, scored, make_batch_policy
    )


def load_prepared(folder: Path) -> Prepared:
    """The run's parts rebuilt from ``config.json`` (env spec, adapter, algorithm); a config
    that does not check fails naming the file. A ``render_mode`` in ``env.kwargs`` (written by
    versions that did not refuse it) is dropped: replay renders as asked, and rendering does not
    change an episode."""

    config = dict(run_config(folder))
    env = config["env"]
    if isinstance(env.get("kwargs"), dict) and "render_mode" in env["kwargs"]:
        kwargs = {k: v for k, v in env["kwargs"].items() if k != "render_mode"}
        config["env"] = {**env, "kwargs": kwargs}
    try:
        return prepare(TrainConfig.from_dict({**config, "out": str(folder)}))
    except (ConfigError, EnvError) as error:
        raise ReplayError(f"'{Path(folder) / 'config.json'}': {error}") from None


def load_controller(folder: Path, prepared: Prepared, generation: int | None = None) -> Controller:
    """The best controller so far, or generation ``generation``'s best."""
    folder = Path(folder)
    config = prepared.config
    episodes = config.env.episodes
    substrate = prepared.adapter.substrate
    if generation is None:
        path = folder / "best.json"
        if not path.exists():  # config.json is there: a run killed or still in generation 0
            raise ReplayError(f"'{path}' does not exist yet: the run has not finished a generation")
        best = read_json(path)
        params = network_field(best, path, substrate.n_inputs, substrate.n_neurons)
    else:
        if generation < 0:
            raise ReplayError(f"--generation must be at least 0, got {generation}")
        path = folder / "generations" / f"{generation:06d}.json"
        if not path.exists() and (folder / "generations").is_dir():
            raise ReplayError(f"--generation {generation}: {saved_generations(folder)}")
        best = read_json(path)
        params = decoded_genotype(best, path, prepared.algorithm, substrate)
    g, index = count_field(best, path, "generation"), count_field(best, path, "index", 0)
    fitness = fitness_field(best, path)
    base = generation_seed(config.seed, g) + index * episodes
    return Controller(fitness, g, tuple(range(base, base + episodes)), params)


def saved_generations(folder: Path) -> str:
    """Which generations the run folder holds, in words (``the run has generations 0–4``)."""
    saved = sorted(int(p.stem) for p in (folder / "generations").glob("*.json") if p.stem.isdigit())
    if not saved:
        return f"'{folder}' has no generation yet"
    if saved[0] == saved[-1]:
        return f"'{folder}' has generation {saved[0]} only"
    return f"'{folder}' has generations {saved[0]}–{saved[-1]}"


def decoded_genotype(
    data: dict[str, Any], path: Path, algorithm: Any, substrate: Any
) -> NetworkParams:
    """A saved genotype rebuilt by the run's algorithm and decoded into its network; one that
    does not rebuild or decode (a field missing, of the wrong type or size) fails naming the
    file."""
    raw = data.get("genotype", MISSING)
    if raw is MISSING:
        raise bad_field(path, "genotype", "", raw)
    try:
        genotype = algorithm.genotype_from_json(raw)
    except NotImplementedError as error:
        raise ReplayError(f"--generation: {error}") from None
    except Exception as error:  # untrusted: whatever the decoder trips over
        raise ReplayError(
            f"'{path}': field 'genotype' is not a genotype of this run "
            f"({type(error).__name__}: {error})"
        ) from None
    try:
        params = algorithm.encoding.decode([genotype], substrate)
    except Exception as error:  # a genotype of the wrong size for the substrate
        raise ReplayError(
            f"'{path}': field 'genotype' is not a genotype of this run "
            f"({type(error).__name__}: {error})"
        ) from None
    if not all(np.all(np.isfinite(a)) for a in (params.w_in, params.w_rec, params.bias)):
        raise ReplayError(f"'{path}': field 'genotype' decodes to non-finite weights")
    return params


def network_policy(params: NetworkParams, spec: RolloutSpec) -> tuple[Policy, Callable[[], None]]:
    """A single-env policy for one network, and its reset; for a team (``spec.team_size = R >
    1``) a policy for the R robots of one arena (R observations → R actions), one recurrent
    state per robot: the rollout's policy (:func:`hyper_trainers.core.rollout.batch_policy`),
    so it acts as in training, bit for bit."""
    act, reset = batch_policy(params, spec, spec.team_size)
    if spec.team_size > 1:
        return act, reset
    return (lambda obs: act(obs)[0]), reset
