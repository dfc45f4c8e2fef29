import numpy as np
import pytest

from hyper_trainers.core import layouts
from hyper_trainers.core.substrate import (
    ConnectionGroup,
    Substrate,
    layered_substrate,
    vivae_substrate,
)
from hyper_trainers.core.weight_mapping import WeightMapping


def sensor_polar(rings=(10.0, 20.0, 30.0), angles=5):
    a = np.linspace(-np.pi / 2, np.pi / 2, angles)
    rr, aa = np.meshgrid(np.asarray(rings), a, indexing="ij")
    return np.stack([rr, aa], axis=-1)


def test_vivae_preset_counts_and_outputs():
    s = vivae_substrate(sensor_polar())
    assert (s.n_inputs, s.n_neurons) == (15, 9)
    assert s.input_shape == (3, 5)
    assert {g.name: len(g) for g in s.groups} == {"input": 135, "recurrent": 81, "bias": 9}
    assert s.n_parameters == 225
    # Paper numbering: inputs 1-15, neurons 16-24 ring by ring from the left; 19 and 21 are
    # the middle ring's left and right neurons.
    paper = s.output_indices + 16
    assert paper.tolist() == [19, 21]
    left, right = s.neuron_coords[s.output_indices]
    assert left[0] == pytest.approx(0.0) and right[0] == pytest.approx(0.0)  # middle ring
    assert left[1] == pytest.approx(-1.0) and right[1] == pytest.approx(1.0)


def test_vivae_polar_coordinates_normalised():
    s = vivae_substrate(sensor_polar())
    np.testing.assert_allclose(s.input_coords[:5, 0], -1.0)  # nearest ring
    np.testing.assert_allclose(s.input_coords[10:, 0], 1.0)  # farthest ring
    np.testing.assert_allclose(s.input_coords[:5, 1], [-1, -0.5, 0, 0.5, 1])
    expected = layouts.polar_grid([-1, 0, 1], [-1, 0, 1])
    np.testing.assert_allclose(s.neuron_coords, expected)
    assert np.abs(s.input_coords).max() <= 1.0


def test_vivae_cartesian_coordinates():
    s = vivae_substrate(sensor_polar(), coordinates="cartesian")
    assert s.coordinates == "cartesian"
    # Farthest ring: leftmost sensor at (-1, 0), straight-ahead sensor at (0, 1).
    np.testing.assert_allclose(s.input_coords[10], [-1, 0], atol=1e-12)
    np.testing.assert_allclose(s.input_coords[12], [0, 1], atol=1e-12)
    assert np.abs(s.input_coords).max() <= 1.0 + 1e-12
    assert np.abs(s.neuron_coords).max() <= 1.0 + 1e-12


def test_vivae_single_ring_and_bad_shapes():
    s = vivae_substrate(sensor_polar(rings=(25.0,), angles=3))
    assert (s.n_inputs, s.n_neurons) == (3, 9)
    assert np.all(np.isfinite(s.input_coords))
    with pytest.raises(ValueError, match="shape"):
        vivae_substrate(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="coordinates"):
        vivae_substrate(sensor_polar(), coordinates="spherical")  # type: ignore[arg-type]


def test_query_coords_layout():
    s = vivae_substrate(sensor_polar())
    q = s.query_coords("input")
    assert q.shape == (135, 4)
    g = s.group("input")
    np.testing.assert_allclose(q[:, :2], s.input_coords[g.sources])
    np.testing.assert_allclose(q[:, 2:], s.neuron_coords[g.targets])
    b = s.query_coords("bias")
    np.testing.assert_allclose(b[:, :2], s.neuron_coords)  # f_b at (x1, y1, 0, 0)
    np.testing.assert_allclose(b[:, 2:], 0.0)
    r = s.query_coords("recurrent")
    assert {
        (i, j)
        for i, j in zip(s.group("recurrent").sources, s.group("recurrent").targets, strict=True)
    } == {(i, j) for i in range(9) for j in range(9)}  # self-connections included
    assert r.shape == (81, 4)
    with pytest.raises(KeyError, match="no connection group"):
        s.query_coords("output")


def test_assemble_flat_and_by_group_agree():
    s = layered_substrate(layouts.line(3, -1), layouts.line(2, 1), layouts.line(4, 0))
    assert {g.name: len(g) for g in s.groups} == {"input": 12, "hidden_output": 8, "bias": 6}
    assert s.activation_steps == 2
    flat = np.arange(1, s.n_parameters + 1, dtype=float)[None]  # all nonzero
    p = s.assemble(flat)
    assert p.w_in.shape == (1, 6, 3) and p.w_rec.shape == (1, 6, 6)
    by_group = s.split(flat)
    q = s.assemble(by_group)
    np.testing.assert_array_equal(p.w_in, q.w_in)
    np.testing.assert_array_equal(p.w_rec, q.w_rec)
    # inputs feed only the hidden layer, hidden feeds only the outputs
    assert np.all(p.w_in[0, 4:] == 0) and np.all(p.w_in[0, :4] != 0)
    expected_rec = np.zeros((6, 6), bool)
    expected_rec[4:, :4] = True
    np.testing.assert_array_equal(p.w_rec[0] != 0, expected_rec)
    g = s.group("hidden_output")
    np.testing.assert_array_equal(p.w_rec[0, g.targets, g.sources], by_group["hidden_output"][0])
    np.testing.assert_array_equal(p.bias[0], by_group["bias"][0])


def test_assemble_applies_mapping_and_broadcasts():
    s = layered_substrate(layouts.line(2, -1), layouts.line(1, 1))
    values = {"input": np.array([0.1, 1.0]), "bias": np.array([[-1.0], [0.6]])}
    p = s.assemble(values, WeightMapping())
    assert len(p) == 2
    np.testing.assert_allclose(p.w_in[:, 0], [[0.0, 3.0], [0.0, 3.0]])
    np.testing.assert_allclose(p.bias[:, 0], [-3.0, 1.5])
    with pytest.raises(KeyError, match="bias"):
        s.assemble({"input": np.zeros(2)})
    with pytest.raises(ValueError, match="parameters"):
        s.assemble(np.zeros(5))


def test_validation_rejects_bad_substrates():
    inputs, neurons = np.zeros((2, 2)), np.zeros((2, 2))
    dense = ConnectionGroup.dense("input", "input", [0, 1], [0, 1])
    with pytest.raises(ValueError, match="twice"):
        Substrate(inputs, neurons, [1], (dense, ConnectionGroup.dense("again", "input", [0], [0])))
    with pytest.raises(ValueError, match="output indices"):
        Substrate(inputs, neurons, [2], (dense,))
    with pytest.raises(ValueError, match="source index"):
        Substrate(inputs, neurons, [1], (ConnectionGroup.dense("x", "input", [5], [0]),))
    with pytest.raises(ValueError, match="unique"):
        Substrate(inputs, neurons, [1], (dense, ConnectionGroup.bias([0], name="input")))


def test_describe_is_json_able():
    import json

    d = vivae_substrate(sensor_polar()).describe()
    assert json.loads(json.dumps(d))["groups"]["recurrent"]["connections"] == 81


@pytest.mark.parametrize(
    ("outputs", "is_slice"), [([3, 5], True), ([4], True), ([0, 1, 2], True), ([5, 3], False)]
)
def test_output_selector_picks_the_outputs_in_order(outputs, is_slice):
    s = Substrate(
        input_coords=layouts.line(2, -1),
        neuron_coords=layouts.line(6, 1),
        output_indices=outputs,
        groups=(),
    )
    selector = s.output_selector
    assert isinstance(selector, slice) == is_slice
    state = np.arange(12.0).reshape(2, 6)
    assert state[:, selector].tolist() == state[:, outputs].tolist()
