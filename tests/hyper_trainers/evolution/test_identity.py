"""A run's identity across releases: keys added later, at the values that mean "as before",
leave it as it was, so a run made before them resumes (``evolution.config.LATER_KEYS``)."""

from __future__ import annotations

import pytest

from hyper_trainers.evolution.config import TrainConfig, run_identity

#: each algorithm's default run on CartPole-v1, seed 3, as identified before LEO, held-out
#: episodes and measures existed (computed by the code of commit ad9425d): a checkpoint
#: carries this hash, and a run whose hash moved could no longer be resumed
BEFORE = {
    "cmaes": "954a2a290edafe00",
    "eshyperneat": "c958280565841df1",
    "hypergp": "d10908a12758e9f6",
    "hyperneat": "4eb0ced8eb9aaee2",
    "neat": "bc7df2037c645dde",
    "random": "457c9ec291e6bc08",
}


def config(algorithm: dict, **more) -> TrainConfig:
    return TrainConfig.from_dict(
        {"env": {"id": "CartPole-v1"}, "algorithm": algorithm, "seed": 3, **more}
    )


@pytest.mark.parametrize("name", sorted(BEFORE))
def test_default_runs_keep_the_identity_they_had(name):
    assert run_identity(config({"name": name})) == BEFORE[name]


@pytest.mark.parametrize(
    "changed",
    [{"leo": True}, {"leo_threshold": 0.3}, {"leo": True, "leo_seed": True}],
)
@pytest.mark.parametrize("name", ["hyperneat", "eshyperneat"])
def test_a_later_key_away_from_before_is_another_run(name, changed):
    assert run_identity(config({"name": name, **changed})) != BEFORE[name]


@pytest.mark.parametrize("descriptors", [None, []])
def test_a_run_without_descriptors_keeps_the_identity_it_had(descriptors):
    env = {"id": "CartPole-v1", "descriptors": descriptors}
    assert run_identity(config({"name": "cmaes"}, env=env)) == BEFORE["cmaes"]
