import math

import numpy as np
import pytest

from hyper_trainers.core import layouts
from hyper_trainers.core.activations import ACTIVATIONS, bipolar_sigmoid, get_activation
from hyper_trainers.core.network import BatchedNetwork, NetworkParams
from hyper_trainers.core.substrate import layered_substrate


def reference_run(w_in, w_rec, b, inputs):
    """Per-neuron Python loops, straight from the rule (docs/fidelity.md#controller-network)."""
    n = len(b)
    s = [0.0] * n
    history = []
    for x in inputs:
        new = []
        for i in range(n):
            z = b[i]
            z += sum(w_in[i][j] * x[j] for j in range(len(x)))
            z += sum(w_rec[i][j] * s[j] for j in range(n))
            new.append(2.0 / (1.0 + math.exp(-z)) - 1.0)
        s = new
        history.append(s)
    return np.array(history)


def test_batched_matches_per_neuron_reference(rng):
    pop, batch, n, i, steps = 4, 3, 5, 7, 6
    params = NetworkParams(
        rng.normal(0, 2, (pop, n, i)), rng.normal(0, 2, (pop, n, n)), rng.normal(0, 1, (pop, n))
    )
    inputs = rng.uniform(0, 1, (steps, pop, batch, i))
    net = BatchedNetwork(params, batch)
    out = np.stack([net.step(x) for x in inputs])  # (steps, P, B, N)
    for p in range(pop):
        for e in range(batch):
            ref = reference_run(params.w_in[p], params.w_rec[p], params.bias[p], inputs[:, p, e])
            np.testing.assert_allclose(out[:, p, e], ref, rtol=1e-12, atol=1e-12)


def test_state_starts_at_zero_and_resets(rng):
    params = NetworkParams(np.zeros((1, 2, 1)), rng.normal(size=(1, 2, 2)), np.ones((1, 2)))
    net = BatchedNetwork(params)
    first = net.step(np.zeros((1, 1, 1))).copy()
    np.testing.assert_allclose(first, bipolar_sigmoid(np.ones((1, 1, 2))))
    net.step(np.zeros((1, 1, 1)))
    net.reset()
    np.testing.assert_allclose(net.step(np.zeros((1, 1, 1))), first)


def test_feed_forward_is_the_layered_special_case(rng):
    s = layered_substrate(layouts.line(3, -1), layouts.line(2, 1), layouts.line(4, 0))
    params = s.assemble(rng.normal(size=(2, s.n_parameters)))
    net = BatchedNetwork(params, 1, activation_steps=s.activation_steps)
    x = rng.normal(size=(2, 1, 3))
    net.step(rng.normal(size=(2, 1, 3)))  # earlier inputs must not leak into the output
    out = net.step(x)[..., s.output_indices]
    hidden = np.tanh(
        0.5 * (np.einsum("phi,pbi->pbh", params.w_in[:, :4], x) + params.bias[:, None, :4])
    )
    w_ho = params.w_rec[:, 4:, :4]
    expected = np.tanh(0.5 * (np.einsum("poh,pbh->pbo", w_ho, hidden) + params.bias[:, None, 4:]))
    np.testing.assert_allclose(out, expected, rtol=1e-12)


def test_bipolar_sigmoid_formula():
    z = np.linspace(-30, 30, 101)
    np.testing.assert_allclose(bipolar_sigmoid(z), 2 / (1 + np.exp(-z)) - 1, atol=1e-12)
    assert bipolar_sigmoid(np.array([1e6]))[0] == 1.0  # no overflow


@pytest.mark.parametrize("name", list(ACTIVATIONS))
def test_activation_registry(name, rng):
    act = get_activation(name)
    params = NetworkParams(rng.normal(size=(2, 3, 2)), np.zeros((2, 3, 3)), np.zeros((2, 3)))
    out = BatchedNetwork(params, 2, activation=name).step(rng.normal(size=(2, 2, 2)))
    assert out.shape == (2, 2, 3) and np.all(np.isfinite(out))
    assert act.low < act.high


def test_unknown_activation_and_bad_shapes():
    with pytest.raises(ValueError, match="unknown activation 'nope'"):
        get_activation("nope")
    with pytest.raises(ValueError, match="inconsistent"):
        NetworkParams(np.zeros((1, 2, 3)), np.zeros((1, 3, 3)), np.zeros((1, 2)))


def test_params_slicing_and_concatenate(rng):
    p = NetworkParams(
        rng.normal(size=(5, 2, 3)), rng.normal(size=(5, 2, 2)), rng.normal(size=(5, 2))
    )
    q = NetworkParams.concatenate([p[0:2], p[2:5]])
    np.testing.assert_array_equal(q.w_in, p.w_in)
    assert len(p[3]) == 1 and p.n_neurons == 2 and p.n_inputs == 3
    assert p.to_json(1)["bias"] == p.bias[1].tolist()


@pytest.mark.parametrize("activation_steps", [1, 3])
def test_an_individual_computes_the_same_in_any_batch(rng, activation_steps):
    """Bit for bit, whatever the batch or the input dtype: the basis of serial == process."""
    params = NetworkParams(
        rng.normal(0, 2, (30, 9, 15)), rng.normal(0, 2, (30, 9, 9)), rng.normal(0, 1, (30, 9))
    )
    inputs = rng.uniform(0, 1, (6, 30, 2, 15)).astype(np.float32)
    whole = BatchedNetwork(params, 2, activation_steps=activation_steps)
    alone = BatchedNetwork(params[17], 2, activation_steps=activation_steps)
    wide = BatchedNetwork(params[17], 2, activation_steps=activation_steps)
    for x in inputs:
        a, b = whole.step(x), alone.step(x[17:18])
        c = wide.step(x[17:18].astype(np.float64))
        assert np.array_equal(a[17:18], b) and np.array_equal(b, c)


def test_step_returns_a_new_array_each_time(rng):
    params = NetworkParams(rng.normal(size=(1, 3, 2)), rng.normal(size=(1, 3, 3)), np.ones((1, 3)))
    net = BatchedNetwork(params)
    first = net.step(np.ones((1, 1, 2)))
    kept = first.copy()
    net.step(np.ones((1, 1, 2)))
    assert np.array_equal(first, kept)  # recorded states are not overwritten by later steps


def test_inputs_are_checked_and_broadcast(rng):
    params = NetworkParams(rng.normal(size=(2, 3, 4)), rng.normal(size=(2, 3, 3)), np.ones((2, 3)))
    x = rng.normal(size=(2, 1, 4))
    wide, narrow = BatchedNetwork(params, 3), BatchedNetwork(params, 3)
    assert np.array_equal(wide.step(x), narrow.step(np.repeat(x, 3, axis=1)))  # broadcast over B
    assert BatchedNetwork(params).step(np.ones((2, 1, 4), dtype=int)).dtype == np.float64
    with pytest.raises(ValueError, match=r"shape \(2, 1, 5\) do not fit \(P, B, I\) = \(2, 3, 4\)"):
        wide.step(np.zeros((2, 1, 5)))
