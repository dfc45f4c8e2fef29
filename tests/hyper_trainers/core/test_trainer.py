import gymnasium as gym
import numpy as np
import pytest
from hyper_testing import REQUIRED_METRIC_COLUMNS

from hyper_trainers.algorithms import CMAES, CMAESConfig
from hyper_trainers.core.adapter import SubstrateAdapter
from hyper_trainers.core.evaluators.serial import SerialEvaluator
from hyper_trainers.core.rollout import RolloutSpec
from hyper_trainers.core.trainer import METRIC_COLUMNS, Budget, Trainer


def make_trainer(budget, seed=0, callbacks=()):
    adapter = SubstrateAdapter.from_env(gym.make("CartPole-v1"))
    spec = RolloutSpec("CartPole-v1", adapter, episodes=2)
    s = adapter.substrate
    algo = CMAES(s.n_parameters, CMAESConfig(), 8, np.random.default_rng(seed))
    return Trainer(algo, SerialEvaluator(spec), s, budget, seed, callbacks)


def test_generation_budget_and_records():
    result = make_trainer(Budget(generations=3)).run()
    assert result.stop_reason == "generations" and len(result.records) == 3
    r = result.records[-1]
    assert r.generation == 2 and r.evaluations == 3 * 8 * 2
    assert r.best_so_far == max(x.best_fitness for x in result.records)
    assert r.best_so_far == result.best.fitness
    assert r.mean_fitness <= r.best_fitness and r.wall_time_s > 0
    assert REQUIRED_METRIC_COLUMNS <= set(METRIC_COLUMNS)


def test_env_step_and_target_budgets():
    result = make_trainer(Budget(generations=50, env_steps=1000)).run()
    assert result.stop_reason == "env_steps"
    assert result.records[-1].env_steps >= 1000 > result.records[-2].env_steps
    result = make_trainer(Budget(generations=50, target_fitness=30.0)).run()
    assert result.stop_reason == "target_fitness" and result.best.fitness >= 30.0


def test_same_seed_same_run():
    a = make_trainer(Budget(generations=3), seed=5).run()
    b = make_trainer(Budget(generations=3), seed=5).run()
    c = make_trainer(Budget(generations=3), seed=6).run()
    key = [(r.best_fitness, r.mean_fitness, r.env_steps) for r in a.records]
    assert key == [(r.best_fitness, r.mean_fitness, r.env_steps) for r in b.records]
    assert key != [(r.best_fitness, r.mean_fitness, r.env_steps) for r in c.records]


def test_callback_can_stop_and_budget_required():
    class StopAtTwo:
        def on_generation(self, trainer, record, evaluation):
            return record.generation < 1

    result = make_trainer(Budget(generations=10), callbacks=[StopAtTwo()]).run()
    assert result.stop_reason == "callback" and len(result.records) == 2
    with pytest.raises(ValueError, match="budget"):
        make_trainer(Budget())
