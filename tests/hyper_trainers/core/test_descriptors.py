"""Behaviour descriptors (issue 33, item 1; ``core/descriptors.py``): an env's ``descriptors``
trait, ``env.descriptors`` checked before a run, collected beside the fitness as each
individual's mean over its episodes, the same bits under any split and either vector env, and
the generation's best's as ``best_desc_<name>`` columns."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hyper_testing import metrics, requires_vivae

from hyper_trainers.cli import main
from hyper_trainers.core.descriptors import DescriptorSpace
from hyper_trainers.core.evaluators.base import EvaluatorOptions
from hyper_trainers.core.evaluators.process import ProcessEvaluator
from hyper_trainers.core.evaluators.serial import SerialEvaluator
from hyper_trainers.core.traits import env_traits
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.evolution.config import TrainConfig, run_identity
from hyper_trainers.evolution.prepare import prepare

DECLARED = "declared_env:Declared-v0"
VIVAE_DESCRIPTORS = ["tile_x", "tile_y", "road_share", "progress"]


def declared(declared: dict, reported: list[str], names: list[str]) -> TrainConfig:
    kwargs = {"declared": declared, "reported": reported}
    env = {"id": DECLARED, "kwargs": kwargs, "descriptors": names}
    return TrainConfig.from_dict({"env": env, "algorithm": {"name": "random", "pop_size": 2}})


def test_the_trait_keeps_the_well_typed_ranges_and_a_wrapper_may_declare_them():
    import declared_env

    mixed: dict[Any, Any] = {"a": (0, 1), "b": "x", 3: (0, 1), "c": (0, True), "d": (1,)}
    env = declared_env.Declared(mixed)
    assert env_traits(env).descriptors == {"a": (0.0, 1.0)}
    assert env_traits(gym.make("CartPole-v1")).descriptors == {}

    class Wrapped(gym.Wrapper):
        descriptors = {"w": (-1.0, 1.0)}

    assert env_traits(Wrapped(env)).descriptors == {"w": (-1.0, 1.0)}  # the outermost's
    assert env_traits(gym.wrappers.TimeLimit(env, 5)).descriptors == {"a": (0.0, 1.0)}


@pytest.mark.parametrize(
    ("config", "message"),
    [
        (
            lambda: TrainConfig.from_dict({"env": {"id": "CartPole-v1", "descriptors": ["x"]}}),
            "env.descriptors: env 'CartPole-v1' declares no behaviour descriptors",
        ),
        (lambda: declared({"a": [0, 1]}, ["a"], ["b"]), "'b' is not a descriptor of env"),
        (lambda: declared({"a": [1, 0]}, ["a"], ["a"]), r"'a' with the range \[1.0, 0.0\]"),
        (lambda: declared({"a": [0, math.inf]}, ["a"], ["a"]), "must be finite with low < high"),
        (lambda: declared({"a": [0, 1]}, [], ["a"]), "declares 'a' but does not report it"),
    ],
)
def test_a_run_refuses_descriptors_the_env_cannot_give_in_one_line(config, message):
    with pytest.raises(ConfigError, match=message) as caught:
        prepare(config())
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize(
    ("names", "message"),
    [
        (["a", "a"], "env.descriptors: a descriptor named twice"),
        (["a.b"], "'a.b' is not a descriptor name"),
        ([f"d{i}" for i in range(17)], "lists 17 descriptors; at most 16"),
    ],
)
def test_bad_descriptor_names_are_refused_by_the_config(names, message):
    with pytest.raises(ConfigError, match=message):
        TrainConfig.from_dict({"env": {"descriptors": names}})


def test_a_declared_env_collects_its_descriptors_and_none_by_default():
    prepared = prepare(declared({"a": [0, 10], "b": [-1, 1]}, ["a", "b"], ["b", "a"]))
    assert prepared.descriptors == DescriptorSpace(("b", "a"), (-1.0, 0.0), (1.0, 10.0))
    assert prepared.spec.descriptors == ("b", "a")
    params = prepared.spec.adapter.substrate.assemble(
        np.zeros((3, prepared.adapter.substrate.n_parameters))
    )
    evaluation = SerialEvaluator(prepared.spec).evaluate(params, 0)
    np.testing.assert_array_equal(evaluation.descriptors, np.full((3, 2), 5.0))  # 5 steps
    plain = prepare(declared({"a": [0, 10]}, ["a"], []))
    assert plain.spec.descriptors == () and plain.descriptors == DescriptorSpace()
    assert SerialEvaluator(plain.spec).evaluate(params, 0).descriptors.shape == (3, 0)


def test_a_space_clips_and_normalises_onto_its_ranges():
    space = DescriptorSpace(("x", "share"), (0.0, 0.0), (640.0, 1.0))
    values = np.array([[320.0, 0.25], [-5.0, 1.5], [np.nan, 1.0]])
    np.testing.assert_array_equal(space.clip(values), [[320.0, 0.25], [0.0, 1.0], [np.nan, 1.0]])
    np.testing.assert_array_equal(space.normalised(values)[:2], [[0.5, 0.25], [0.0, 1.0]])
    with pytest.raises(ValueError, match="one low and one high per name"):
        DescriptorSpace(("x",), (0.0,), ())


def test_no_descriptors_keeps_a_runs_identity():
    plain = {"env": {"id": "CartPole-v1"}, "seed": 2}
    before = run_identity(TrainConfig.from_dict(plain))
    empty = TrainConfig.from_dict({**plain, "env": {"id": "CartPole-v1", "descriptors": []}})
    assert run_identity(empty) == before
    named = {**plain, "env": {"id": "CartPole-v1", "descriptors": ["road_share"]}}
    assert run_identity(TrainConfig.from_dict(named)) != before


@requires_vivae
def test_progress_on_a_scenario_without_a_loop_is_refused_naming_why():
    env = {"kwargs": {"scenario": "arena"}, "descriptors": ["road_share", "progress"]}
    with pytest.raises(
        ConfigError, match="'progress' is not reported by this env: scenario 'arena'"
    ):
        prepare(TrainConfig.from_dict({"env": env, "algorithm": {"name": "random", "pop_size": 2}}))


@requires_vivae
def test_descriptors_are_the_same_bits_under_every_split_and_vector_env():
    config = TrainConfig.from_dict(
        {
            "algorithm": {"name": "cmaes", "pop_size": 6},
            "env": {
                "kwargs": {"start_position_noise": 20.0, "start_heading_noise": 0.5},
                "max_steps": 120,
                "episodes": 2,
                "descriptors": VIVAE_DESCRIPTORS,
            },
        }
    )
    prepared = prepare(config)
    spec = prepared.spec
    assert prepared.descriptors.names == tuple(VIVAE_DESCRIPTORS)
    substrate = spec.adapter.substrate
    params = substrate.assemble(
        np.random.default_rng(2).uniform(-3, 3, (5, substrate.n_parameters))
    )
    whole = SerialEvaluator(spec).evaluate(params, 11)
    assert whole.descriptors.shape == (5, 4)
    means = [whole.episode_descriptors[name].mean(axis=1) for name in VIVAE_DESCRIPTORS]
    np.testing.assert_array_equal(whole.descriptors, np.stack(means, axis=1))
    np.testing.assert_array_equal(
        whole.episode_descriptors["progress"], whole.episode_measures["progress"]
    )
    shares = whole.episode_descriptors["road_share"]
    assert ((0 <= shares) & (shares <= 1)).all() and len(np.unique(shares)) > 3
    for chunk in (1, 2):
        got = SerialEvaluator(spec, EvaluatorOptions(chunk_size=chunk)).evaluate(params, 11)
        np.testing.assert_array_equal(got.descriptors, whole.descriptors)
    with ProcessEvaluator(spec, EvaluatorOptions(workers=2, chunk_size=2)) as evaluator:
        np.testing.assert_array_equal(evaluator.evaluate(params, 11).descriptors, whole.descriptors)
    sync = SerialEvaluator(replace(spec, vectorization="sync")).evaluate(params, 11)  # full info
    np.testing.assert_array_equal(sync.descriptors, whole.descriptors)


@requires_vivae
def test_a_team_s_descriptors_are_its_robots_mean():
    config = TrainConfig.from_dict(
        {
            "algorithm": {"name": "cmaes", "pop_size": 4},
            "env": {
                "kwargs": {"scenario": "convoy"},
                "robots": "all",
                "max_steps": 60,
                "descriptors": ["tile_x", "road_share"],
            },
        }
    )
    spec = prepare(config).spec
    assert spec.team_size > 1
    substrate = spec.adapter.substrate
    params = substrate.assemble(
        np.random.default_rng(5).uniform(-3, 3, (3, substrate.n_parameters))
    )
    evaluation = SerialEvaluator(spec).evaluate(params, 4)
    from hyper_trainers.core.envs import make_vector_env
    from hyper_trainers.core.rollout import batch_policy

    envs = make_vector_env(
        spec.env_id, spec.env_kwargs, 3 * spec.team_size, "native", spec.team_size
    )
    act, _ = batch_policy(params, spec, spec.team_size)
    obs, _ = envs.reset(seed=4)
    for _ in range(60):
        obs, _, _, _, info = envs.step(act(obs))
    robots = info["tile_x"].reshape(3, spec.team_size)
    np.testing.assert_array_equal(evaluation.descriptors[:, 0], robots.mean(axis=1))


@requires_vivae
def test_the_best_s_descriptors_are_columns_and_a_resumed_run_is_the_same(tmp_path: Path):
    data = {
        "algorithm": {"name": "cmaes", "pop_size": 6},
        "env": {"max_steps": 100, "descriptors": ["road_share", "progress"]},
        "heldout": {"same": {"episodes": 1}},
        "seed": 3,
    }
    path = tmp_path / "run.json"
    path.write_text(json.dumps(data))
    for name, generations in (("whole", 3), ("part", 1)):
        argv = ["--config", str(path), "--out", str(tmp_path / name), "--generations"]
        assert main([*argv, str(generations)]) == 0
    assert main(["--resume", str(tmp_path / "part"), "--generations", "3"]) == 0
    rows = metrics(tmp_path / "whole")
    assert rows == metrics(tmp_path / "part")
    for row in rows:
        assert row["best_desc_progress"] == row["best_progress"]  # one info key, one mean
        assert 0.0 <= float(row["best_desc_road_share"]) <= 1.0
    saved = json.loads((tmp_path / "whole" / "config.json").read_text())
    assert saved["config"]["env"]["descriptors"] == ["road_share", "progress"]
