"""Bounds checked up front: non-finite numbers, episode caps and memory limits."""

import math

import pytest

from hyper_trainers.cli import main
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
