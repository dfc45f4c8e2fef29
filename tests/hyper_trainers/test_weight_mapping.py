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
