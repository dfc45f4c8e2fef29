"""hyper_trainers.load_policy: a run's controller acting from Python, as replay plays it."""

from __future__ import annotations

import importlib.util

import gymnasium as gym
import numpy as np
import pytest

from hyper_trainers import LoadedPolicy, load_policy, train
from hyper_trainers.runs.replay import play

CARTPOLE = {"env": {"id": "CartPole-v1", "episodes": 2}, "evaluator": {"name": "serial"}}


def played(policy: LoadedPolicy) -> float:
    """The policy's mean fitness over the episodes of its logged score, each played afresh."""
    env = policy.make_env()
    fitness = []
    for seed in policy.seeds:
        policy.reset()
        fitness.append(play(env, policy, seed, policy.measure, max_steps=policy.max_steps)[0])
    return float(np.mean(fitness))


def vector_returns(policy: LoadedPolicy, seeds: list[int]) -> list[float]:
    """Each env's first episode in a vector env of len(seeds) CartPoles, the batch acting."""
    act = policy.batch(len(seeds))
    envs = gym.make_vec("CartPole-v1", len(seeds), vectorization_mode="sync")
    obs, _ = envs.reset(seed=seeds)
    returns, done = np.zeros(len(seeds)), np.zeros(len(seeds), bool)
    while not done.all():
        obs, reward, terminated, truncated, _ = envs.step(act(obs))
        returns += np.where(done, 0.0, reward)
        done |= terminated | truncated
    return returns.tolist()


def single_returns(policy: LoadedPolicy, seeds: list[int]) -> list[float]:
    env = policy.make_env()
    out = []
    for seed in seeds:
        policy.reset()
        out.append(play(env, policy, seed, "return")[0])
    return out


def test_an_evolution_runs_policy_reproduces_its_logged_fitness(tmp_path):
    config = {**CARTPOLE, "algorithm": {"name": "cmaes", "pop_size": 4}, "generations": 2}
    result = train(config, out=tmp_path / "run")
    policy = load_policy(tmp_path / "run")
    assert policy.fitness == result.best_fitness and len(policy.seeds) == 2
    assert played(policy) == policy.fitness
    seeds = [5, 6, 7]
    assert vector_returns(policy, seeds) == single_returns(policy, seeds)


def test_a_recurrent_networks_batch_keeps_a_state_per_env(tmp_path):
    config = {
        **CARTPOLE,
        "algorithm": {"name": "neat", "pop_size": 6},
        "substrate": {"recurrent": True, "hidden": 2},
        "generations": 2,
    }
    train(config, out=tmp_path / "run")
    policy = load_policy(tmp_path / "run")
    assert played(policy) == policy.fitness
    seeds = [1, 2, 3, 4]
    assert vector_returns(policy, seeds) == single_returns(policy, seeds)


@pytest.mark.skipif(not importlib.util.find_spec("stable_baselines3"), reason="needs SB3")
def test_a_ppo_runs_policy_reproduces_its_logged_fitness(tmp_path):
    config = {
        **CARTPOLE,
        "algorithm": {"name": "ppo", "n_steps": 256, "eval_every": 512},
        "timesteps": 512,
    }
    config.pop("evaluator")
    train(config, out=tmp_path / "run")
    policy = load_policy(tmp_path / "run")
    assert played(policy) == policy.fitness
    seeds = [5, 6, 7]
    assert vector_returns(policy, seeds) == single_returns(policy, seeds)


def test_a_batch_needs_a_number_of_envs(tmp_path):
    config = {**CARTPOLE, "algorithm": {"name": "cmaes", "pop_size": 4}, "generations": 1}
    train(config, out=tmp_path / "run")
    with pytest.raises(ValueError, match="batch: expected a number of envs >= 1, got 0"):
        load_policy(tmp_path / "run").batch(0)
