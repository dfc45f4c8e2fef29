import numpy as np
from test_substrate import sensor_polar

from hyper_trainers.core.encodings import decode_weight_functions
from hyper_trainers.core.substrate import vivae_substrate
from hyper_trainers.core.weight_mapping import WeightMapping


def test_weight_functions_are_queried_per_group_and_mapped():
    s = vivae_substrate(sensor_polar())
    calls = {}

    def recorder(name, value):
        def f(c):
            calls[name] = c.copy()
            return np.full(len(c), value)

        return f

    genotypes = [
        {
            "input": recorder("input", 1.0),
            "recurrent": lambda c: c[:, 0] * 0,
            "bias": lambda c: 0.6,
        },
        {"input": lambda c: c[:, 0], "recurrent": lambda c: -c[:, 3], "bias": lambda c: c[:, 2]},
    ]
    p = decode_weight_functions(genotypes, s, WeightMapping())
    np.testing.assert_array_equal(calls["input"], s.query_coords("input"))
    assert len(p) == 2
    np.testing.assert_allclose(p.w_in[0], 3.0)
    np.testing.assert_allclose(p.w_rec[0], 0.0)
    np.testing.assert_allclose(p.bias[0], 1.5)  # scalar outputs broadcast over the group
    np.testing.assert_allclose(p.bias[1], 0.0)  # f_b gets x2 = y2 = 0
    # individual 1's input weight = mapping(source x1): nearest ring (-1) → -3, far ring (+1) → 3
    np.testing.assert_allclose(p.w_in[1][:, :5], -3.0)
    np.testing.assert_allclose(p.w_in[1][:, 5:10], 0.0)
    np.testing.assert_allclose(p.w_in[1][:, 10:], 3.0)
