"""``env.robots=all``: one controller on every robot of a scenario, scored by the robots' mean."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hyper_testing import metrics, requires_vivae
from PIL import Image

from hyper_trainers.cli import main
from hyper_trainers.core.evaluators import make_evaluator
from hyper_trainers.core.evaluators.base import EvaluatorOptions
from hyper_trainers.core.network import BatchedNetwork, NetworkParams
from hyper_trainers.core.rollout import Rollout
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.evolution.config import TrainConfig, run_identity
from hyper_trainers.evolution.prepare import prepare
from hyper_trainers.evolution.replay import load_controller, load_prepared

pytestmark = requires_vivae

STEPS = 40


def team_args(scenario: Path | str, evaluator: str, generations: int) -> list[str]:
    return [
        *f"--algo hyperneat --pop-size 6 --seed 3 --generations {generations}".split(),
        *["--evaluator", evaluator, "--set", "env.robots=all"],
        *(["--workers", "2"] if evaluator != "serial" else []),
        *["--set", f"env.kwargs={{scenario: '{scenario}', max_episode_steps: {STEPS}}}"],
    ]


@pytest.mark.slow  # ~20-30 s on 2 shared cores: four short runs (one in processes), show, replays
def test_a_team_trains_on_arena1_alike_serial_and_in_processes(
    reference, tmp_path, capsys, monkeypatch
):
    arena1 = reference / "scenarios" / "arena1.svg"
    serial, process, resumed = tmp_path / "serial", tmp_path / "process", tmp_path / "resumed"
    assert main([*team_args(arena1, "serial", 3), "--out", str(serial)]) == 0
    assert main([*team_args(arena1, "process", 3), "--out", str(process)]) == 0
    # stopped after 2 generations and resumed for the third
    assert main([*team_args(arena1, "serial", 2), "--out", str(resumed)]) == 0
    assert main(["--resume", str(resumed), "--generations", "3"]) == 0
    assert metrics(serial) == metrics(process) == metrics(resumed)
    best = json.loads((serial / "best.json").read_text())
    assert best == json.loads((process / "best.json").read_text())
    saved = json.loads((serial / "config.json").read_text())["config"]
    assert saved["env"]["robots"] == "all"
    # env_steps counts robot-steps: 6 individuals × 3 robots × 40 steps a generation
    assert int(metrics(serial)[0]["env_steps"]) == 6 * 3 * STEPS

    # the best network by hand on the PettingZoo env: one state per robot, mean average speed
    import vivae_gym

    prepared = load_prepared(serial)
    controller = load_controller(serial, prepared)
    env = vivae_gym.parallel_env(scenario=arena1, max_episode_steps=STEPS)
    agents = env.possible_agents
    assert len(agents) == 3
    spec = prepared.spec
    net = BatchedNetwork(controller.params, 3, spec.activation, 1)
    action = spec.adapter.action.for_activation(spec.activation)
    outputs = spec.adapter.substrate.output_selector
    observations, _ = env.reset(seed=controller.seeds[0])
    while env.agents:
        batch = spec.adapter.observation(np.stack([observations[a] for a in agents]))
        state = net.step(batch.reshape(1, 3, -1))
        actions = action(state[..., outputs].reshape(3, -1))
        observations, _, _, _, infos = env.step(dict(zip(agents, actions, strict=True)))
    by_hand = np.mean([infos[a]["average_speed"] for a in agents])
    assert by_hand == best["fitness"]  # one average_speed, one fitness: the same bits
    # differs from the first robot alone, so the mean is what was logged
    assert infos[agents[0]]["average_speed"] != pytest.approx(best["fitness"], rel=1e-6)

    # shown and replayed with every robot drawn
    capsys.readouterr()
    assert main(["show", str(serial)]) == 0
    assert "env.robots=all" in capsys.readouterr().out
    gif = tmp_path / "team.gif"
    assert main(["replay", str(serial), "--video", str(gif), "--frame-skip", "20"]) == 0
    replayed = re.search(r"fitness (\S+) over .*; logged (\S+)", capsys.readouterr().out)
    assert replayed and float(replayed[1]) == float(replayed[2]) == best["fitness"]
    with Image.open(gif) as image:
        assert image.n_frames >= 2
    # and in a window (the team env renders rgb_array; replay shows its frames): one per step
    import pygame

    shown = []
    monkeypatch.setattr(pygame.display, "flip", lambda: shown.append(pygame.display.get_surface()))
    assert main(["replay", str(serial), "--render", "human"]) == 0
    assert len(shown) == STEPS + 1  # the reset and every step


def team_spec(episodes: int = 2, steps: int = 25, **kwargs):
    kwargs = {"scenario": "convoy", "max_episode_steps": steps, **kwargs}
    config = TrainConfig.from_dict(
        {
            "env": {"robots": "all", "episodes": episodes, "kwargs": kwargs},
            "algorithm": {"name": "cmaes", "pop_size": 5},
        }
    )
    return prepare(config).spec


def random_params(spec, pop: int, seed: int = 0) -> NetworkParams:
    substrate = spec.adapter.substrate
    return substrate.assemble(
        np.random.default_rng(seed).normal(size=(pop, substrate.n_parameters))
    )


def test_team_rollout_scores_each_episode_by_its_robots_mean():
    spec = team_spec(episodes=2, steps=25)
    assert spec.team_size == 4  # convoy has four robots
    params = random_params(spec, 3)
    rollout = Rollout()
    try:
        team = rollout.run(spec, params, seed=100)
        # each episode k of individual p is the arena seeded 100 + 2p + k, alone in a batch
        for p in range(3):
            for k in range(2):
                alone = rollout.run(replace(spec, episodes=1), params[p], seed=100 + 2 * p + k)
                assert alone.episode_fitness[0, 0] == team.episode_fitness[p, k]
    finally:
        rollout.close()
    assert team.episode_fitness.shape == (3, 2) and team.episode_lengths.shape == (3, 2)
    assert (team.episode_lengths == 25).all()
    assert team.env_steps == 3 * 2 * 4 * 25  # robot-steps
    np.testing.assert_array_equal(team.fitness, team.episode_fitness.mean(axis=1))


def test_a_collision_ends_a_team_episode_early_and_alike_in_any_batch(reference):
    arena1 = str(reference / "scenarios" / "arena1.svg")
    spec = team_spec(episodes=2, steps=80, scenario=arena1, terminate_on_collision=True)
    params = random_params(spec, 6)
    rollout = Rollout()
    try:
        team = rollout.run(spec, params, seed=5)
        lengths = team.episode_lengths
        assert (lengths < 80).any() and (lengths == 80).any()  # some teams crash, some do not
        assert team.env_steps == 3 * lengths.sum()  # the robots of a team end together
        # the individuals after the first, as a chunk of a process or Ray evaluator sees them
        chunk = rollout.run(spec, params[1:], seed=5, offset=1)
    finally:
        rollout.close()
    np.testing.assert_array_equal(chunk.episode_fitness, team.episode_fitness[1:])
    np.testing.assert_array_equal(chunk.episode_lengths, lengths[1:])


@pytest.mark.slow  # ~25 s: a local Ray instance starts
def test_team_evaluation_is_the_same_in_ray():
    pytest.importorskip("ray")
    spec = team_spec(episodes=2, steps=15)
    params = random_params(spec, 5, seed=1)
    expected = make_evaluator("serial", spec, EvaluatorOptions()).evaluate(params, 7)
    evaluator = make_evaluator("ray", spec, EvaluatorOptions(workers=2, chunk_size=2))
    try:
        got = evaluator.evaluate(params, 7)
    finally:
        evaluator.close()
    np.testing.assert_array_equal(got.episode_fitness, expected.episode_fitness)
    np.testing.assert_array_equal(got.episode_returns, expected.episode_returns)
    assert got.env_steps == expected.env_steps


def test_robots_is_validated_and_first_keeps_the_run_identity():
    with pytest.raises(ConfigError, match=r"env\.robots: invalid value 'some'; choose one of"):
        TrainConfig.from_dict({"env": {"robots": "some"}})
    first = TrainConfig()
    data = first.to_dict()
    assert data["env"]["robots"] == "first"
    assert run_identity(first) != run_identity(TrainConfig.from_dict({"env": {"robots": "all"}}))
    # a run from before env.robots (no such key in its config.json) is the same run
    del data["env"]["robots"]
    assert run_identity(TrainConfig.from_dict(data)) == run_identity(first)


@pytest.mark.parametrize(
    ("env", "message"),
    [
        ({"id": "CartPole-v1"}, "env.robots=all: env 'CartPole-v1' has no teams"),
        (
            {"vectorization": "sync", "kwargs": {"scenario": "convoy"}},
            "env.robots=all needs the env's native vector env",
        ),
    ],
)
def test_robots_all_refuses_envs_without_teams(env, message):
    with pytest.raises(ConfigError, match=re.escape(message)) as error:
        prepare(TrainConfig.from_dict({"env": {**env, "robots": "all"}}))
    assert "\n" not in str(error.value)


def test_ppo_refuses_a_team(capsys):
    assert main(["--algo", "ppo", "--timesteps", "64", "--set", "env.robots=all"]) == 2
    assert "env.robots=all: PPO trains one robot" in capsys.readouterr().err
