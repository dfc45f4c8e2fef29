import numpy as np
import pytest

from hyper_trainers.core.weight_mapping import WeightMapping


def test_threshold_and_amplitude():
    m = WeightMapping()
    raw = np.array([0.0, 0.1, -0.19, 0.2, 0.6, -1.0, 1.0, 5.0, np.nan, -np.inf])
    w = m(raw)
    np.testing.assert_allclose(w[:4], 0.0)
    np.testing.assert_allclose(w[4], (0.6 - 0.2) / 0.8 * 3.0)
    np.testing.assert_allclose(w[5:8], [-3.0, 3.0, 3.0])  # clipped to the amplitude
    assert w[8] == 0.0 and w[9] == -3.0


def test_configurable():
    m = WeightMapping(threshold=0.0, amplitude=1.0)
    np.testing.assert_allclose(m(np.array([0.5, -0.25])), [0.5, -0.25])


@pytest.mark.parametrize("kw", [{"threshold": 1.0}, {"threshold": -0.1}, {"amplitude": 0.0}])
def test_rejects_bad_settings(kw):
    with pytest.raises(ValueError):
        WeightMapping(**kw)


def test_tanh_squash_orders_the_whole_range():
    clip, tanh = WeightMapping(), WeightMapping(squash="tanh")
    raw = np.array([0.5, 1.0, 2.0, 4.0, -3.0, np.inf, -np.inf, np.nan])
    w = tanh(raw)
    expected = (np.abs(np.tanh(raw[:5])) - 0.2) / 0.8 * 3.0 * np.sign(raw[:5])
    np.testing.assert_allclose(w[:5], expected)
    assert 0 < w[1] < w[2] < w[3] < 3.0  # clipping would give 3.0 to all three
    np.testing.assert_array_equal(clip(raw[1:4]), [3.0, 3.0, 3.0])
    assert w[5] == 3.0 and w[6] == -3.0 and w[7] == 0.0
    with pytest.raises(ValueError, match="weight squash must be one of clip, tanh"):
        WeightMapping(squash="sigmoid")


def test_the_squash_reaches_the_substrate_and_clip_keeps_old_run_identities():
    from hyper_trainers.evolution.config import TrainConfig, run_identity
    from hyper_trainers.evolution.prepare import prepare

    config = TrainConfig.from_dict(
        {"env": {"id": "CartPole-v1"}, "substrate": {"weight_squash": "tanh"}, "generations": 1}
    )
    assert prepare(config).adapter.substrate.mapping.squash == "tanh"
    # the identities of runs from before weight_squash existed (computed by that version):
    # their checkpoints still resume
    assert run_identity(TrainConfig()) == "53f39946eca4591e"
    old = {"algorithm": {"name": "hypergp", "pop_size": 10}, "substrate": {"weight_threshold": 0.3}}
    assert run_identity(TrainConfig.from_dict({**old, "seed": 4})) == "08f1942ec08ddca1"
    assert run_identity(config) != run_identity(
        TrainConfig.from_dict({"env": {"id": "CartPole-v1"}})
    )
