import math

import numpy as np
import pytest
from hypothesis import given, settings
from neat_testing import FUNCTIONS, evolved, evolved_genomes, genome

from hyper_trainers.core.encodings import decode_weight_functions
from hyper_trainers.core.network import BatchedNetwork
from hyper_trainers.core.substrate import layered_substrate
from hyper_trainers.core.weight_mapping import WeightMapping
from hyper_trainers.neat.activations import CPPN_FUNCTIONS, check_functions
from hyper_trainers.neat.cppn import CPPNEncoding, FeedForward
from hyper_trainers.neat.draw import draw, to_dot
from hyper_trainers.neat.genes import NodeKind
from hyper_trainers.neat.network import DirectNEATEncoding
from hyper_trainers.neat.operators import GenomeSpec, initial_genome

NAMES = tuple(CPPN_FUNCTIONS)
SPEC = GenomeSpec(4, 3, NAMES, "bipolar_steep_sigmoid", NAMES)
SCALAR = {
    "bipolar_steep_sigmoid": lambda x: 2.0 / (1.0 + math.exp(-4.9 * x)) - 1.0,
    "linear": lambda x: x,
    "gauss": lambda x: math.exp(-2.5 * x * x),
    "abs": abs,
    "sin": math.sin,
    "cos": math.cos,
    "sig": lambda x: 2.0 / (1.0 + math.exp(-4.9 * x)) - 1.0,
}


def per_point(g, point):
    """The reference: recursive evaluation of one point, in plain Python."""
    genes = [c for c in g.connection_genes() if c.enabled]
    nodes = {n.key: n for n in g.node_genes()}
    inputs = [n.key for n in nodes.values() if n.kind == NodeKind.INPUT]
    memo = {k: float(v) for k, v in zip(inputs, point, strict=True)}
    memo |= {n.key: 1.0 for n in nodes.values() if n.kind == NodeKind.BIAS}

    def value(key):
        if key not in memo:
            total = sum(c.weight * value(c.source) for c in genes if c.target == key)
            memo[key] = SCALAR[nodes[key].activation](total)
        return memo[key]

    return [value(n.key) for n in nodes.values() if n.kind == NodeKind.OUTPUT]


def test_the_papers_function_set():
    x = np.linspace(-2, 2, 9)
    f = CPPN_FUNCTIONS
    assert f["bipolar_steep_sigmoid"](x) == pytest.approx(2 / (1 + np.exp(-4.9 * x)) - 1)
    assert f["gauss"](x) == pytest.approx(np.exp(-2.5 * x**2))
    assert f["abs"](x) == pytest.approx(np.abs(x)) and f["linear"](x) is x
    assert f["sin"](x) == pytest.approx(np.sin(x)) and f["cos"](x) == pytest.approx(np.cos(x))
    with pytest.raises(ValueError, match="unknown CPPN function 'tanh'"):
        check_functions(("sin", "tanh"))


@settings(max_examples=30, deadline=None)
@given(evolved_genomes(feed_forward=True).map(lambda g: g))
def test_vectorised_evaluation_matches_the_per_point_reference(g):
    functions = {"sig": CPPN_FUNCTIONS["bipolar_steep_sigmoid"], "gauss": CPPN_FUNCTIONS["gauss"]}
    points = np.random.default_rng(g.n_connections).uniform(-1, 1, (17, 2))
    out = FeedForward(g, functions)(points)
    assert out.shape == (17, 2)
    assert out == pytest.approx(np.array([per_point(g, p) for p in points]), abs=1e-12)


def test_cppn_encoding_queries_one_output_per_group_at_its_coordinates():
    substrate = layered_substrate(
        np.array([[-1.0, -1.0], [1.0, -1.0]]), np.array([[0.0, 1.0]]), np.array([[0.0, 0.0]])
    )
    groups = tuple(g.name for g in substrate.groups)
    assert groups == ("input", "hidden_output", "bias")
    g = evolved(7, 30, True, GenomeSpec(4, 3, NAMES, "bipolar_steep_sigmoid", NAMES))
    encoding = CPPNEncoding(groups, output_amplitude=0.5)
    params = encoding.decode([g, g], substrate)
    assert len(params) == 2
    raw = {
        name: 0.5 * FeedForward(g)(substrate.query_coords(name))[:, k]
        for k, name in enumerate(groups)
    }
    expected = substrate.assemble(raw, substrate.mapping)
    assert np.array_equal(params.w_in[0], expected.w_in[0])
    assert np.array_equal(params.w_rec[1], expected.w_rec[0])
    assert np.array_equal(params.bias[0], expected.bias[0])
    assert encoding.to_json(g)["outputs"] == list(groups)
    assert "f_input" in encoding.describe(g)


def test_direct_encoding_puts_hidden_nodes_after_the_substrate_neurons():
    substrate = layered_substrate(np.array([[-1.0, -1.0], [1.0, -1.0]]), np.array([[0, 1.0]]))
    # inputs 0 1, bias 2, output 3, hidden 4 (with a self-loop) and 5
    g = genome(
        [
            (0, 0, 3, 1.0),
            (1, 2, 3, 0.5),
            (2, 1, 4, 2.0),
            (3, 4, 3, -1.0),
            (4, 4, 4, 0.25),
            (5, 0, 5, 9.0, False),
        ],
        hidden=[(4, "sig"), (5, "sig")],
        n_inputs=2,
    )
    small = genome([(0, 0, 3, 1.0)], n_inputs=2)
    params = DirectNEATEncoding(FUNCTIONS).decode([g, small], substrate)
    assert params.w_in.shape == (2, 3, 2)  # 1 substrate neuron + 2 hidden (padded)
    assert params.w_in[0].tolist() == [[1.0, 0.0], [0.0, 2.0], [0.0, 0.0]]
    assert params.bias[0].tolist() == [0.5, 0.0, 0.0]
    assert params.w_rec[0].tolist() == [[0.0, -1.0, 0.0], [0.0, 0.25, 0.0], [0.0, 0.0, 0.0]]
    assert not params.w_in[1, 1:].any() and not params.w_rec[1].any()
    # one synchronous update per step: the hidden path reaches the output a step later
    net = BatchedNetwork(params[0:1], 1, "bipolar_sigmoid", 1)
    first = net.step(np.array([[[0.0, 1.0]]]))[0, 0]
    second = net.step(np.array([[[0.0, 1.0]]]))[0, 0]
    assert first[0] == pytest.approx(np.tanh(0.25)) and second[0] != first[0]


def test_drawing_to_dot_svg_and_png(tmp_path):
    g = evolved(3, 30, True, SPEC)
    dot = to_dot(g, {0: "f_input"})
    assert dot.startswith("digraph") and "f_input" in dot and "rank=source" in dot
    for suffix in (".svg", ".png"):
        out = draw(g, tmp_path / f"cppn{suffix}", {0: "f_input"}, engine="matplotlib")
        assert out.stat().st_size > 1000
    recurrent = evolved(3, 30, False)
    assert draw(recurrent, tmp_path / "net.svg", engine="matplotlib").exists()
    with pytest.raises(ValueError, match=r"\.svg or \.png"):
        draw(g, tmp_path / "cppn.pdf")


def test_leo_gates_links_as_multineats_hyperneat():
    # MultiNEAT's BuildHyperNEATPhenotype with its link output (m_query_weights_only off): a link
    # is expressed where output 0 is positive, of weight output 1 · 5.0, without a threshold.
    # Ours: the weight outputs, then one LEO per group of links (here all the same functions),
    # the weights mapped with amplitude 5.0 and no threshold
    pytest.importorskip("multineat")
    from multineat_cppn import hyperneat_phenotype, random_cppn

    inputs = np.array([[-1.0, -1.0], [-0.5, -1.0], [0.5, -1.0], [1.0, -1.0]])
    hidden = np.array([[-1.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    outputs = np.array([[-0.5, 1.0], [0.5, 1.0]])
    substrate = layered_substrate(inputs, outputs, hidden)
    groups = ("input", "hidden_output", "bias")
    encoding = CPPNEncoding(
        groups,
        mapping=WeightMapping(0.2, 5.0),
        leo=("input", "hidden_output"),
        leo_threshold=0.0,
    )
    assert encoding.outputs == (*groups, "leo_input", "leo_hidden_output")
    mappings = encoding.link_mappings(substrate)
    assert mappings == dict.fromkeys(encoding.leo, WeightMapping(0.0, 5.0))
    rng = np.random.default_rng(4)
    n_in, n_out = len(inputs), len(outputs)
    cut = 0
    for case in range(40):
        link = "UNSIGNED_STEP" if case % 2 else "SIGNED_SIGMOID"
        cppn = random_cppn(rng, (link, "TANH"))
        theirs = np.zeros((n_out + len(hidden), n_in + n_out + len(hidden)))
        for s, t, w in hyperneat_phenotype(cppn, inputs, hidden, outputs):
            theirs[t - n_in, s] = w
        both = cppn.mirror(0, 1)

        def net(c, both=both):  # ours: the weight for every group, then the LEOs
            out = both(c)
            return np.column_stack([out[:, 1]] * 3 + [out[:, 0]] * 2)

        functions = [encoding.functions_of(net)]
        params = decode_weight_functions(functions, substrate, encoding.mapping, mappings)
        # MultiNEAT numbers its neurons inputs, outputs, hidden; ours hidden, then outputs
        neurons = np.r_[n_out : n_out + len(hidden), 0:n_out]
        assert np.array_equal(params.w_in[0], theirs[neurons][:, :n_in])
        assert np.array_equal(params.w_rec[0], theirs[neurons][:, n_in + neurons])
        expressed = np.count_nonzero(params.w_in[0]) + np.count_nonzero(params.w_rec[0])
        cut += expressed < len(substrate.group("input")) + len(substrate.group("hidden_output"))
    assert cut >= 10  # the link output left links out


def test_leo_outputs_are_steps_after_the_weights():
    from hyper_trainers.algorithms.hyperneat import HyperNEATConfig, cppn_genomes

    substrate = layered_substrate(np.array([[-1.0, -1.0], [1.0, -1.0]]), np.array([[0.0, 1.0]]))
    spec, encoding = cppn_genomes(substrate, HyperNEATConfig(leo=True, leo_threshold=0.3))
    assert encoding.outputs == ("input", "bias", "leo_input") and encoding.leo_threshold == 0.3
    assert spec.output_activations == ("bipolar_steep_sigmoid", "bipolar_steep_sigmoid", "step")
    g = initial_genome(spec, HyperNEATConfig(), np.random.default_rng(0))
    assert [g.functions[a] for a in g.activations[g.kinds == NodeKind.OUTPUT]] == [
        *spec.output_activations
    ]
    coords = substrate.query_coords("input")
    out = FeedForward(g)(coords)
    assert set(np.unique(out[:, 2])) <= {0.0, 1.0}
    params = encoding.decode([g], substrate)
    expected = np.where(out[:, 2] > 0.3, 3.0 * np.clip(out[:, 0], -1, 1), 0.0)  # no threshold
    assert np.array_equal(params.w_in[0, substrate.group("input").targets, [0, 1]], expected)
    bias = WeightMapping()(FeedForward(g)(substrate.query_coords("bias"))[:, 1])
    assert np.array_equal(params.bias[0], bias)  # biases are not gated, their threshold stays
