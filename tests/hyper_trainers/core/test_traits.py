"""The env-traits protocol: what an env says of itself is read in one place, and any env that
says it gets ViVAE's treatment (a polar substrate, a default fitness, named outputs)."""

from __future__ import annotations

from importlib import metadata

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from hyper_trainers.core import traits
from hyper_trainers.core.adapter import SubstrateAdapter
from hyper_trainers.core.envs import EnvError, resolve_spec
from hyper_trainers.core.substrate import VIVAE_NEURONS
from hyper_trainers.core.traits import EnvTraits, env_traits, family_module, info_switch
from hyper_trainers.evolution.config import TrainConfig
from hyper_trainers.evolution.prepare import prepare


class PolarSensorEnv(gym.Env):
    """Not ViVAE: a 2 × 3 grid of readings that says where its cells sit, as ViVAE's does."""

    metadata = {"render_modes": []}
    sensor_polar = np.stack(np.meshgrid([10.0, 20.0], [-0.5, 0.0, 0.5], indexing="ij"), -1)
    observation_grid = (2, 3)
    default_fitness = "distance"
    action_names = ("left", "right")

    def __init__(self):
        self.observation_space = spaces.Box(0.0, 1.0, (6,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        return self.observation_space.sample(), {"distance": 0.0}

    def step(self, action):
        self._t += 1
        info = {"distance": float(np.sum(action)) * self._t}
        return np.zeros(6, np.float32), 0.0, False, self._t >= 5, info


gym.register("PolarSensor-v0", entry_point=PolarSensorEnv, max_episode_steps=5)


def test_a_plain_env_has_the_generic_traits():
    env = gym.make("CartPole-v1")
    assert env_traits(env) == EnvTraits()
    env.close()


def test_an_env_that_says_its_traits_gets_the_polar_substrate_and_its_fitness():
    env = gym.make("PolarSensor-v0")
    said = env_traits(env)
    assert said.sensor_polar.shape == (2, 3, 2) and said.observation_grid == (2, 3)
    assert said.default_fitness == "distance" and said.action_names == ("left", "right")
    adapter = SubstrateAdapter.from_env(env)
    assert adapter.substrate.n_inputs == 6 and adapter.substrate.n_neurons == VIVAE_NEURONS
    env.close()
    prepared = prepare(TrainConfig.from_dict({"env": {"id": "PolarSensor-v0"}, "generations": 1}))
    assert prepared.config.env.fitness == "distance" and prepared.traits.action_names == (
        "left",
        "right",
    )


def test_traits_of_the_wrong_type_count_as_not_said():
    env = gym.make("PolarSensor-v0").unwrapped
    env.sensor_polar = "north"
    env.observation_grid = ("a", 2)
    env.default_fitness = 3
    env.copy_nbytes = -5
    env.team_size = True
    assert env_traits(env) == EnvTraits(action_names=("left", "right"))


def test_vivae_says_all_of_them():
    pytest.importorskip("vivae_gym")
    env = gym.make("ViVAE-Road-v0", scenario="arena")
    said = env_traits(env)
    assert said.sensor_polar.shape == (3, 5, 2) and said.observation_grid == (3, 5)
    assert said.default_fitness == "average_speed"
    assert said.action_names == ("left wheel", "right wheel")
    assert said.team_size == len(env.unwrapped.scenario.robots) > 1
    assert said.copy_nbytes > 0 and said.scenario is env.unwrapped.scenario
    env.close()
    vector = gym.make_vec("ViVAE-Road-v0", num_envs=2, vectorization_mode="vector_entry_point")
    assert info_switch(vector) is not None
    vector.close()
    sync = gym.make_vec("CartPole-v1", num_envs=2, vectorization_mode="sync")
    assert info_switch(sync) is None
    sync.close()


def test_bare_ids_resolve_through_the_declared_env_families(monkeypatch, tmp_path):
    assert family_module("ViVAE-Road-v0") == "vivae_gym"  # pyproject.toml's entry point
    assert family_module("CartPole-v1") is None
    (tmp_path / "family_envs.py").write_text(
        "import gymnasium as gym\n"
        "gym.register('FamilyPole-v1', entry_point='gymnasium.envs.classic_control:CartPoleEnv')\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    declared = [
        metadata.EntryPoint("Family", "no_such_module", traits.ENV_FAMILIES),
        metadata.EntryPoint("FamilyP", "family_envs", traits.ENV_FAMILIES),
    ]
    monkeypatch.setattr(traits.metadata, "entry_points", lambda group: declared)
    assert family_module("FamilyPole-v1") == "family_envs"  # the longest prefix wins
    assert "FamilyPole-v1" not in gym.registry
    assert resolve_spec("FamilyPole-v1").id == "FamilyPole-v1"  # its module imported
    with pytest.raises(EnvError, match="needs no_such_module, which fails to import"):
        resolve_spec("FamilyCar-v0")
