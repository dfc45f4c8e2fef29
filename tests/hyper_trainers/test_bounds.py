"""Bounds checked up front: non-finite numbers, episode caps and memory limits."""

import csv
import json
import math

import pytest

from hyper_trainers.cli import main
from hyper_trainers.core import envs
from hyper_trainers.core.envs import DEFAULT_MAX_STEPS, has_time_limit
from hyper_trainers.core.typed_config import ConfigError, parse_override
from hyper_trainers.runs.config import TrainConfig
from hyper_trainers.study.config import StudySpec

CARTPOLE = ["--env", "CartPole-v1", "--generations", "1", "--pop-size", "4"]


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_target_refuses_non_finite_values_on_the_command_line(tmp_path, capsys, value):
    out = tmp_path / "run"
    assert main([*CARTPOLE, f"--target={value}", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"hyper-train: error: target: expected a finite number, got {float(value)}"]
    assert not out.exists()


@pytest.mark.parametrize(
    ("key", "raw"),
    [
        ("target", ".nan"),
        ("algorithm.sigma0", ".nan"),
        ("algorithm.init_mean", ".inf"),
        ("substrate.weight_threshold", ".nan"),
        ("substrate.weight_amplitude", ".inf"),
        ("algorithm.name=neat --set algorithm.add_link_probability", ".nan"),
        ("algorithm.name=neat --set algorithm.compatibility_threshold", ".inf"),
        ("algorithm.name=hypergp --set algorithm.mutation_probability", ".nan"),
        ("algorithm.name=hyperneat --set algorithm.weight_amplitude", "-.inf"),
    ],
)
def test_config_keys_refuse_nan_and_infinity(key, raw):
    data: dict = {}
    for item in f"{key}={raw}".split(" --set "):
        path, value = parse_override(item)
        node = data
        for part in path[:-1]:
            node = node.setdefault(part, {})
        node[path[-1]] = value
    name = key.split(" --set ")[-1]
    with pytest.raises(ConfigError, match=f"^{name}: expected a finite number, got"):
        TrainConfig.from_dict(data)


def test_huge_integers_for_float_keys_are_refused_not_overflowed():
    with pytest.raises(ConfigError, match="target: expected a finite number"):
        TrainConfig.from_dict({"target": 10**400})


def test_study_numbers_refuse_nan():
    with pytest.raises(ConfigError, match="finite number"):
        StudySpec.from_dict({"name": "x", "target": math.nan})


@pytest.mark.parametrize(
    "kwargs",
    [
        {"sensor_radii": [15.0, math.nan]},
        {"sensor_radii": [math.inf, math.inf]},
        {"start_position_noise": math.nan},
        {"start_heading_noise": math.inf},
    ],
)
def test_vivae_options_refuse_non_finite_values(kwargs):
    from vivae_gym.config import ViVAEConfig

    with pytest.raises(ValueError, match="finite"):
        ViVAEConfig.from_kwargs(**kwargs)


ENDLESS = ["--env", "endless_env:Endless-v0", "--generations", "1", "--pop-size", "2"]


def test_an_env_without_a_time_limit_gets_the_default_cap_and_says_so(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*ENDLESS, "--out", str(out)]) == 0
    err = capsys.readouterr().err
    notice = (
        f"hyper-train: env 'endless_env:Endless-v0' has no time limit: episodes end after "
        f"{DEFAULT_MAX_STEPS} steps (change with --set env.max_steps=N)"
    )
    assert err.count(notice) == 1
    config = json.loads((out / "config.json").read_text())
    assert config["config"]["env"]["max_steps"] == DEFAULT_MAX_STEPS
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert int(rows[-1]["env_steps"]) == 2 * DEFAULT_MAX_STEPS


def test_an_explicit_cap_is_used_silently(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*ENDLESS, "--set", "env.max_steps=7", "--out", str(out)]) == 0
    assert "no time limit" not in capsys.readouterr().err
    config = json.loads((out / "config.json").read_text())
    assert config["config"]["env"]["max_steps"] == 7


def test_envs_with_a_time_limit_keep_it(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*CARTPOLE, "--out", str(out)]) == 0
    assert "no time limit" not in capsys.readouterr().err
    assert json.loads((out / "config.json").read_text())["config"]["env"]["max_steps"] is None


def test_has_time_limit_sees_specs_and_wrappers():
    import endless_env  # noqa: F401 - registers Endless-v0
    import gymnasium as gym

    endless = gym.make("Endless-v0")
    assert not has_time_limit(endless)
    assert has_time_limit(gym.wrappers.TimeLimit(endless, 5))
    assert has_time_limit(gym.make("Endless-v0", max_episode_steps=5))
    assert has_time_limit(gym.make("CartPole-v1"))


def test_ppo_honours_the_default_cap(tmp_path, capsys, monkeypatch):
    pytest.importorskip("stable_baselines3")
    monkeypatch.setattr(envs, "DEFAULT_MAX_STEPS", 40)  # evaluation episodes of 40 steps, not 10⁴
    out = tmp_path / "ppo"
    argv = ["--algo", "ppo", "--env", "endless_env:Endless-v0", "--timesteps", "64"]
    argv += ["--set", "algorithm.n_steps=32", "--set", "algorithm.batch_size=32"]
    argv += ["--set", "algorithm.n_epochs=1", "--out", str(out)]
    assert main(argv) == 0
    assert "has no time limit: episodes end after 40 steps" in capsys.readouterr().err
    config = json.loads((out / "config.json").read_text())
    assert config["config"]["env"]["max_steps"] == 40
    # the evaluation episodes ended at the cap: a return is at most one per step
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert rows and all(0 <= float(row["best_fitness"]) <= 40 for row in rows)
