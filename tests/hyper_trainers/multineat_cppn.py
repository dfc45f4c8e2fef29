"""A CPPN built the same in MultiNEAT and in numpy, and MultiNEAT's ES-HyperNEAT and HyperNEAT
phenotypes of it.

MultiNEAT (``pip install multineat``) takes 3-D substrate coordinates and feeds its CPPN
inconsistently: the bias goes to input 5 while dividing and to input 6 while pruning, and input 2
(the source's z) is 0 throughout. With z = 0 and no links from inputs 2, 5 and 6 its CPPN is a
function of (x1, y1, x2, y2) alone; neuron shifts (MultiNEAT's ``B``) stand in for a bias.
:func:`mirror` computes that function as MultiNEAT's network does (the same formulas, each
neuron's sum in link order, the platform's libm through :mod:`math`), which the tests check is
exact before comparing the decodings. A CPPN may have several outputs (ids 8, 9, …; the hidden
neurons' ids come after them): the weight and a link-expression output (LEO).
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

#: MultiNEAT's ActivationFunction numbers
CODES = {
    "SIGNED_SIGMOID": 0,
    "TANH": 2,
    "UNSIGNED_STEP": 5,
    "SIGNED_GAUSS": 6,
    "ABS": 8,
    "SIGNED_SINE": 9,
    "LINEAR": 11,
}
#: MultiNEAT's CPPN inputs for 3-D coordinates: x1 y1 z1 x2 y2 z2 and the bias (ids 1 … 7)
COORDINATE_INPUTS = {1: 0, 2: 1, 4: 2, 5: 3}
OUTPUT = 8

_exp = np.vectorize(math.exp, otypes=[float])
_tanh = np.vectorize(math.tanh, otypes=[float])
_sin = np.vectorize(math.sin, otypes=[float])


def activate(name: str, x: np.ndarray, a: float, b: float) -> np.ndarray:
    """MultiNEAT's activation functions (NeuralNetwork.cpp), operation for operation."""
    if name == "SIGNED_SIGMOID":
        return (1.0 / (1.0 + _exp(-a * x - b)) - 0.5) * 2.0
    if name == "TANH":
        return _tanh(x * a)
    if name == "SIGNED_GAUSS":
        return (_exp(-a * x * x + b) - 0.5) * 2.0
    if name == "SIGNED_SINE":
        return _sin(x * a + b)
    if name == "LINEAR":
        return x + b
    if name == "ABS":
        return np.abs(x + b)
    if name == "UNSIGNED_STEP":
        return np.where(x > 0.5 + b, 1.0, 0.0)
    raise KeyError(name)


@dataclass(frozen=True)
class CPPN:
    """Hidden neurons (id → (function, A, B), ids after the outputs' in topological order), the
    outputs' (function, A, B) (ids 8, 9, …) and links (source id, target id, weight)."""

    hidden: dict[int, tuple[str, float, float]]
    outputs: tuple[tuple[str, float, float], ...]
    links: Sequence[tuple[int, int, float]]

    @property
    def output_ids(self) -> list[int]:
        return [OUTPUT + k for k in range(len(self.outputs))]

    def genome_text(self) -> str:
        """The genome in MultiNEAT's ``Genome::Save`` format (read back exactly)."""
        lines = ["GenomeStart 1"]
        lines += [f"Neuron {i} 1 0.0 11 1.0 0.0 0.0 0.0" for i in range(1, 7)]
        lines.append("Neuron 7 2 0.0 11 1.0 0.0 0.0 0.0")
        for k, (name, a, b) in zip(self.output_ids, self.outputs, strict=True):
            lines.append(f"Neuron {k} 4 1.0 {CODES[name]} {a!r} {b!r} 0.0 0.0")
        for k, (name, a, b) in self.hidden.items():
            lines.append(f"Neuron {k} 3 0.5 {CODES[name]} {a!r} {b!r} 0.0 0.0")
        lines += [f"Link {s} {t} {n + 1} 0 {w!r}" for n, (s, t, w) in enumerate(self.links)]
        return "\n".join([*lines, "GenomeEnd", ""])

    def genome(self):
        import multineat

        with tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False) as f:
            f.write(self.genome_text())
        try:
            return multineat.Genome(f.name)
        finally:
            os.unlink(f.name)

    def mirror(self, *outputs: int) -> Callable[[np.ndarray], np.ndarray]:
        """The CPPN over (n, 4) coordinate tuples, as MultiNEAT computes it: one output (n,),
        output 0 by default, or several (n, len(outputs))."""
        every = self.outputs_mirror()
        if len(outputs) < 2:
            k = outputs[0] if outputs else 0
            return lambda coords: every(coords)[:, k]
        return lambda coords: every(coords)[:, list(outputs)]

    def outputs_mirror(self) -> Callable[[np.ndarray], np.ndarray]:
        """Every output over (n, 4) coordinate tuples: (n, outputs)."""
        ids = self.output_ids
        spec = {**self.hidden, **dict(zip(ids, self.outputs, strict=True))}
        order = [*sorted(self.hidden), *ids]

        def f(coords: np.ndarray) -> np.ndarray:
            values = {k: coords[:, j] for k, j in COORDINATE_INPUTS.items()}
            for k in order:
                total = np.zeros(len(coords))
                for s, t, w in self.links:
                    if t == k:
                        total = total + values[s] * w
                name, a, b = spec[k]
                values[k] = activate(name, total, a, b)
            return np.column_stack([values[k] for k in ids])

        return f

    def multineat_outputs(self, coords: np.ndarray, output: int = 0) -> np.ndarray:
        """MultiNEAT's own CPPN at (n, 4) tuples (8 activations, as its ES-HyperNEAT does)."""
        import multineat

        net = multineat.NeuralNetwork()
        self.genome().BuildPhenotype(net)
        out = []
        for x1, y1, x2, y2 in coords.tolist():
            net.Flush()
            net.Input([x1, y1, 0.0, x2, y2, 1.0, 0.0])
            for _ in range(8):
                net.Activate()
            out.append(net.Output()[output])
        return np.array(out)


def phenotype(
    cppn: CPPN,
    inputs: np.ndarray,
    outputs: np.ndarray,
    *,
    iteration_level: int = 1,
    **params: float,
) -> tuple[list[tuple[float, float]], list[tuple[int, int, float]]]:
    """MultiNEAT's ``BuildESHyperNEATPhenotype``: node coordinates (inputs, outputs, hidden)
    and connections (source, target, weight). Its Width and Height are half sizes: 1.0 searches
    [-1, 1]². ``IterationLevel`` has no Python setter; it goes in through a parameter file."""
    import multineat

    p = multineat.Parameters()
    if iteration_level != 1:
        with tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False) as f:
            f.write(f"NEAT_ParametersStart\nIterationLevel {iteration_level}\nNEAT_ParametersEnd\n")
        try:
            p.Load(f.name)
        finally:
            os.unlink(f.name)
    p.Width, p.Height = 1.0, 1.0
    for key, value in params.items():
        setattr(p, key, value)
    substrate = multineat.Substrate(_points(inputs), [], _points(outputs))
    net = multineat.NeuralNetwork()
    cppn.genome().BuildESHyperNEATPhenotype(net, substrate, p, multineat.RNG())
    coords = [tuple(n.substrate_coords)[:2] for n in net.neurons]
    links = [(c.source_neuron_idx, c.target_neuron_idx, c.weight) for c in net.connections]
    return coords, links


def _points(xy: np.ndarray) -> list:
    """Points for MultiNEAT's ``Substrate``: 3-D (z = 0), each an iterator as its binding wants.
    It stores them as float32: the tests' coordinates are exact in float32."""
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    assert np.array_equal(xy.astype(np.float32), xy), "coordinates must be exact in float32"
    return [iter([float(x), float(y), 0.0]) for x, y in xy.tolist()]


def hyperneat_phenotype(
    cppn: CPPN, inputs: np.ndarray, hidden: np.ndarray, outputs: np.ndarray
) -> list[tuple[int, int, float]]:
    """MultiNEAT's ``BuildHyperNEATPhenotype`` on a layered substrate (inputs → hidden →
    outputs, nothing else): (source, target, weight) with nodes numbered inputs, outputs, hidden.
    Its CPPN's output 0 is the link (expressed where positive), output 1 the weight."""
    import multineat

    substrate = multineat.Substrate(_points(inputs), _points(hidden), _points(outputs))
    for flag in ("input_output", "hidden_hidden", "output_hidden", "output_output"):
        setattr(substrate, f"m_allow_{flag}_links", False)
    substrate.m_allow_looped_hidden_links = substrate.m_allow_looped_output_links = False
    substrate.m_allow_input_hidden_links = substrate.m_allow_hidden_output_links = True
    substrate.m_query_weights_only = False
    net = multineat.NeuralNetwork()
    cppn.genome().BuildHyperNEATPhenotype(net, substrate, multineat.RNG())
    return [(c.source_neuron_idx, c.target_neuron_idx, c.weight) for c in net.connections]


#: what random CPPNs' neurons are drawn from
RANDOM_FUNCTIONS = ("SIGNED_SIGMOID", "TANH", "SIGNED_GAUSS", "ABS", "SIGNED_SINE", "LINEAR")


def random_cppn(
    rng: np.random.Generator,
    outputs: Sequence[str],
    *,
    max_hidden: int = 4,
    max_weight: float = 3.0,
) -> CPPN:
    """A random CPPN of (x1, y1, x2, y2) with these output functions: up to ``max_hidden``
    hidden neurons, each fed by the coordinates and earlier hidden neurons, every output fed by
    some of them (random functions, B, and A and weights up to ``max_weight``: steep enough for
    patterns that the search finds hidden nodes in)."""
    first = OUTPUT + len(outputs)
    hidden_ids = list(range(first, first + int(rng.integers(1, max_hidden + 1))))

    def params(name: str) -> tuple[str, float, float]:
        return name, float(rng.uniform(0.5, max_weight)), float(rng.uniform(-0.5, 0.5))

    hidden = {k: params(str(rng.choice(RANDOM_FUNCTIONS))) for k in hidden_ids}
    links: list[tuple[int, int, float]] = []
    sources = list(COORDINATE_INPUTS)
    for target in [*hidden_ids, *range(OUTPUT, first)]:
        pool = [s for s in sources if target < first or s < target or s in COORDINATE_INPUTS]
        chosen = rng.choice(pool, size=int(rng.integers(1, min(4, len(pool)) + 1)), replace=False)
        links += [(int(s), target, float(rng.uniform(-max_weight, max_weight))) for s in chosen]
        if target in hidden:
            sources.append(target)
    return CPPN(hidden, tuple(params(name) for name in outputs), links)


def on_paths(n_inputs: int, n_outputs: int, links: Sequence[tuple[int, int, float]]) -> set[int]:
    """Nodes on an input → output path (node numbers as MultiNEAT's: inputs, outputs, hidden),
    by plain graph search, independent of the code under test."""
    forward, backward = set(range(n_inputs)), set(range(n_inputs, n_inputs + n_outputs))
    changed = True
    while changed:
        changed = False
        for s, t, _ in links:
            if s in forward and t not in forward:
                forward.add(t)
                changed = True
            if t in backward and s not in backward:
                backward.add(s)
                changed = True
    return forward & backward


#: CPPNs for the cross-check: several functions, one whose second iteration finds more nodes
CPPNS = {
    "gauss-sine": CPPN(
        {9: ("SIGNED_GAUSS", 2.5, 0.3), 10: ("SIGNED_SINE", 3.0, 0.1)},
        (("TANH", 1.0, 0.0),),
        [
            (1, 9, 1.3),
            (4, 9, -1.7),
            (2, 10, 2.1),
            (5, 10, 0.8),
            (9, 8, 1.9),
            (10, 8, -1.2),
            (1, 8, 0.5),
        ],
    ),  # fmt: skip
    "sigmoid-abs": CPPN(
        {9: ("ABS", 1.0, -0.4), 10: ("SIGNED_SIGMOID", 4.9, 0.2), 11: ("SIGNED_SINE", 5.0, 0.0)},
        (("SIGNED_SIGMOID", 2.0, -0.1),),
        [
            (1, 9, 1.1),
            (4, 9, -1.0),
            (2, 10, -0.9),
            (5, 10, 1.4),
            (9, 11, 2.2),
            (10, 11, 0.7),
            (11, 8, 1.6),
            (9, 8, -0.8),
        ],
    ),  # fmt: skip
    "linear-gauss": CPPN(
        {9: ("LINEAR", 1.0, 0.0), 10: ("SIGNED_GAUSS", 3.0, 0.0)},
        (("TANH", 1.5, 0.0),),
        [
            (1, 9, 0.6),
            (2, 9, -0.6),
            (4, 9, 0.9),
            (5, 9, 0.4),
            (9, 10, 2.0),
            (10, 8, 1.2),
            (4, 8, -0.7),
            (5, 8, 0.9),
        ],
    ),  # fmt: skip
}


def tree_points(max_depth: int) -> np.ndarray:
    """Every point a quadtree of [-1, 1]² to ``max_depth`` can query (cell centres)."""
    axis = np.concatenate([-1 + (2 * np.arange(2**k) + 1) / 2**k for k in range(1, max_depth + 1)])
    xs, ys = np.meshgrid(axis, axis, indexing="ij")
    return np.column_stack([xs.ravel(), ys.ravel()])


def identify(
    links: Sequence[tuple[int, int, float]],
    fixed: np.ndarray,
    f: Callable[[np.ndarray], np.ndarray],
    max_depth: int,
    max_weight: float = 5.0,
) -> dict[int, tuple[float, float]]:
    """The coordinates of MultiNEAT's nodes as its connections number them.

    Its phenotype lists the hidden neurons in its hash map's order while its connections number
    them in the order they were found, so ``net.neurons[i]`` is not node i. Each node is found
    instead by its connections' weights: the one tree point p where every connection between p
    and a node already placed has weight f(source, target) · max_weight, exactly."""
    place = {i: tuple(xy) for i, xy in enumerate(np.asarray(fixed).tolist())}
    candidates = tree_points(max_depth)
    nodes = {s for s, _, _ in links} | {t for _, t, _ in links}
    while True:
        progress = False
        for h in sorted(nodes - set(place)):
            ok = np.ones(len(candidates), bool)
            constrained = False
            for s, t, w in links:
                if t == h and s in place:
                    q = np.column_stack([np.tile(place[s], (len(candidates), 1)), candidates])
                elif s == h and t in place:
                    q = np.column_stack([candidates, np.tile(place[t], (len(candidates), 1))])
                else:
                    continue
                ok &= f(q) * max_weight == w
                constrained = True
            if constrained and ok.sum() == 1:
                place[h] = tuple(candidates[ok][0].tolist())
                progress = True
            elif constrained and not ok.any():
                raise AssertionError(f"no tree point fits the weights of MultiNEAT's node {h}")
        if not progress:
            return place
