import json

import pytest
import yaml

from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.evolution.config import TrainConfig


def test_defaults_and_round_trip_through_json_and_yaml():
    c = TrainConfig.from_dict({"algorithm": {"name": "cmaes", "sigma0": 0.3}, "seed": 4})
    assert c.algorithm.options.sigma0 == 0.3 and c.env.id == "ViVAE-Road-v0"
    d = c.to_dict()
    assert d["algorithm"]["sigma0"] == 0.3 and d["algorithm"]["name"] == "cmaes"
    assert TrainConfig.from_dict(json.loads(json.dumps(d))) == c
    assert TrainConfig.from_dict(yaml.safe_load(yaml.safe_dump(d))) == c


@pytest.mark.parametrize(
    "data, message",
    [
        ({"generatoins": 3}, "unknown key 'generatoins'; allowed keys: algorithm, env,"),
        ({"env": {"episode": 2}}, "unknown key 'env.episode'"),
        ({"algorithm": {"sigma": 1}}, "unknown key 'algorithm.sigma'; allowed keys for 'cmaes'"),
        ({"algorithm": {"name": "nope"}}, "algorithm.name: unknown 'nope'; choose one of cmaes"),
        ({"algorithm": {"sigma0": -1.0}}, "sigma0 must be positive"),
        ({"algorithm": {"pop_size": 1}}, "algorithm.pop_size must be at least 2"),
        ({"evaluator": {"name": "gpu"}}, "evaluator.name: unknown 'gpu'"),
        ({"evaluator": {"workers": 0}}, "evaluator.workers must be at least 1"),
        ({"env": {"episodes": 0}}, "env.episodes must be at least 1"),
        ({"env": {"vectorization": "fast"}}, "env.vectorization: invalid value 'fast'"),
        ({"substrate": {"activation": "swish"}}, "substrate.activation: unknown 'swish'"),
        ({"generations": None}, "set at least one budget"),
        ({"algorithm": 3}, "algorithm: expected a mapping"),
    ],
)
def test_bad_values_are_named(data, message):
    with pytest.raises(ConfigError) as info:
        TrainConfig.from_dict(data)
    assert message in str(info.value)


def test_the_evaluator_section_is_its_options_and_a_name():
    from dataclasses import fields

    from hyper_trainers.core.evaluators import EvaluatorOptions
    from hyper_trainers.evolution.config import EvaluatorConfig

    section = [(f.name, f.default) for f in fields(EvaluatorConfig)]
    assert section == [("name", "auto"), *((f.name, f.default) for f in fields(EvaluatorOptions))]
    config = EvaluatorConfig("ray", 2, 5, "auto", 1)
    assert config.options() == EvaluatorOptions(2, 5, "auto", 1)


SERIAL_IS_NOT = (
    "is unused by --evaluator serial, which evaluates in this process; "
    "drop it or choose --evaluator auto, process or ray"
)


@pytest.mark.parametrize(
    "section, message",
    [  # today's two messages, word for word, and the generic one for max_retries
        ({"name": "serial", "workers": 2}, f"--workers (evaluator.workers) {SERIAL_IS_NOT}"),
        (
            {"name": "process", "ray_address": "auto"},
            "--ray-address (evaluator.ray_address) is read by --evaluator ray only, "
            "not 'process'; add --evaluator ray or drop it",
        ),
        ({"name": "serial", "max_retries": 5}, f"evaluator.max_retries {SERIAL_IS_NOT}"),
    ],
)
def test_an_option_the_chosen_evaluator_does_not_declare_is_refused(section, message):
    from hyper_trainers.evolution.config import check_evaluator_options

    evaluator = TrainConfig.from_dict({"evaluator": section}).evaluator
    with pytest.raises(ConfigError) as info:
        check_evaluator_options(evaluator)
    assert str(info.value) == message
    for name in ("ray", "auto", "process", "serial"):  # at its default, any evaluator takes it
        check_evaluator_options(TrainConfig.from_dict({"evaluator": {"name": name}}).evaluator)
    everything = {"workers": 2, "chunk_size": 3, "ray_address": "auto", "max_retries": 0}
    check_evaluator_options(
        TrainConfig.from_dict({"evaluator": {"name": "ray", **everything}}).evaluator
    )
