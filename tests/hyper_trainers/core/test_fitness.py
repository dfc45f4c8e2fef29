"""One episode fitness (``hyper_trainers.core.fitness``): what the rollout, replay's ``play``,
the study's behaviour measures and PPO's evaluation all score episodes with."""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from hyper_testing import requires_vivae

from hyper_trainers.core.adapter import SubstrateAdapter
from hyper_trainers.core.envs import make_vector_env
from hyper_trainers.core.fitness import FITNESS_BUILTINS, episode_fitness, played_fitness
from hyper_trainers.core.rollout import Rollout, RolloutSpec
from hyper_trainers.evolution.replay import network_policy
from hyper_trainers.runs.replay import play


def test_each_measure_per_robot_then_the_mean_over_a_teams_robots():
    returns = np.array([[[3.0, 5.0], [1.0, 2.0]]])  # (P=1, K=2, R=2)
    lengths = np.array([[[3, 5], [2, 0]]])
    speeds = np.array([[[0.25, 0.75], [0.5, 0.5]]])
    np.testing.assert_array_equal(episode_fitness("return", returns, lengths), [[4.0, 1.5]])
    # return / length per robot, a robot of no steps counts one
    np.testing.assert_array_equal(episode_fitness("mean_reward", returns, lengths), [[1.0, 1.25]])
    np.testing.assert_array_equal(
        episode_fitness("average_speed", returns, lengths, speeds), [[0.5, 0.5]]
    )
    assert FITNESS_BUILTINS == ("return", "mean_reward")
    with pytest.raises(KeyError, match="'average_speed' has no values"):
        episode_fitness("average_speed", returns, lengths)


def test_one_robot_is_its_own_measure_to_the_bit():
    values = np.array([[[-0.0], [0.1 + 0.2]]])
    got = episode_fitness("x", np.zeros((1, 2, 1)), np.ones((1, 2, 1)), values)
    assert got.shape == (1, 2) and np.signbit(got[0, 0]) and got[0, 1] == 0.1 + 0.2


def test_a_played_episode_from_its_returns_length_and_last_info():
    assert played_fitness("return", 7.5, 3, {}) == 7.5
    assert played_fitness("mean_reward", 7.5, 3, {}) == 2.5
    assert played_fitness("average_speed", 7.5, 3, {"average_speed": 0.25}) == 0.25
    team = {"average_speed": np.array([0.25, 0.75])}
    assert played_fitness("average_speed", np.array([1.0, 2.0]), 3, team) == 0.5
    assert played_fitness("mean_reward", np.array([1.0, 2.0]), 4, team) == 0.375
    with pytest.raises(KeyError, match="'speed' is not in the episode's info"):
        played_fitness("speed", 1.0, 1, {"average_speed": 0.25})


@requires_vivae
@pytest.mark.parametrize("team", [False, True], ids=["one robot", "team"])
@pytest.mark.parametrize("measure", ["average_speed", "mean_reward", "return"])
def test_a_played_episode_scores_as_the_rollout_bit_for_bit(team, measure):
    """The single env (a team: its vector env of one arena) driven by replay's policy and
    scored by ``play`` gives the training rollout's numbers, to the bit."""
    kwargs = {
        "scenario": "convoy" if team else "paper",
        "sensor_grid": (3, 5),
        "start_heading_noise": 0.5,
        "start_position_noise": 4.0,
    }
    adapter = SubstrateAdapter.from_env(gym.make("ViVAE-Road-v0", **kwargs))
    robots = 4 if team else 1
    spec = RolloutSpec(
        "ViVAE-Road-v0",
        adapter,
        kwargs,
        fitness=measure,
        vectorization="native",
        max_steps=150,
        team_size=robots,
    )
    s = adapter.substrate
    params = s.assemble(np.random.default_rng(3).uniform(-2, 2, (3, s.n_parameters)))
    logged = Rollout().run(spec, params, seed=40)  # individual p plays episode seed 40 + p
    assert np.ptp(logged.fitness) > 0  # three different controllers
    for p in range(3):
        if team:
            env = make_vector_env(spec.env_id, kwargs, robots, "native", robots)
        else:
            env = gym.make("ViVAE-Road-v0", **kwargs)
        act, reset = network_policy(params[p : p + 1], spec)
        reset()
        fitness, length, _ = play(env, act, 40 + p, measure, max_steps=150)
        assert (fitness, length) == (logged.fitness[p], logged.episode_lengths[p, 0])
        one = Rollout().run(replace(spec, episodes=1), params[p : p + 1], 40 + p)
        assert one.fitness[0] == fitness  # what replay's "scored" prints
