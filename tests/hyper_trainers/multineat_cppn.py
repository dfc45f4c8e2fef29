"""A CPPN built the same in MultiNEAT and in numpy, and MultiNEAT's ES-HyperNEAT phenotype of it.

MultiNEAT (``pip install multineat``) takes 3-D substrate coordinates and feeds its CPPN
inconsistently: the bias goes to input 5 while dividing and to input 6 while pruning, and input 2
(the source's z) is 0 throughout. With z = 0 and no links from inputs 2, 5 and 6 its CPPN is a
function of (x1, y1, x2, y2) alone; neuron shifts (MultiNEAT's ``B``) stand in for a bias.
:func:`mirror` computes that function as MultiNEAT's network does (the same formulas, each
neuron's sum in link order, the platform's libm through :mod:`math`), which the tests check is
exact before comparing the decodings.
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
    raise KeyError(name)


@dataclass(frozen=True)
class CPPN:
    """Hidden neurons (id → (function, A, B), ids from 9 in topological order), the output's
    (function, A, B) and links (source id, target id, weight)."""

    hidden: dict[int, tuple[str, float, float]]
    output: tuple[str, float, float]
    links: Sequence[tuple[int, int, float]]

    def genome_text(self) -> str:
        """The genome in MultiNEAT's ``Genome::Save`` format (read back exactly)."""
        lines = ["GenomeStart 1"]
        lines += [f"Neuron {i} 1 0.0 11 1.0 0.0 0.0 0.0" for i in range(1, 7)]
        lines.append("Neuron 7 2 0.0 11 1.0 0.0 0.0 0.0")
        name, a, b = self.output
        lines.append(f"Neuron {OUTPUT} 4 1.0 {CODES[name]} {a!r} {b!r} 0.0 0.0")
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

    def mirror(self) -> Callable[[np.ndarray], np.ndarray]:
        """The CPPN over (n, 4) coordinate tuples, as MultiNEAT computes it."""
        spec = {**self.hidden, OUTPUT: self.output}
        order = [*sorted(self.hidden), OUTPUT]

        def f(coords: np.ndarray) -> np.ndarray:
            values = {k: coords[:, j] for k, j in COORDINATE_INPUTS.items()}
            for k in order:
                total = np.zeros(len(coords))
                for s, t, w in self.links:
                    if t == k:
                        total = total + values[s] * w
                name, a, b = spec[k]
                values[k] = activate(name, total, a, b)
            return values[OUTPUT]

        return f

    def multineat_outputs(self, coords: np.ndarray) -> np.ndarray:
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
            out.append(net.Output()[0])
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

    def points(xy: np.ndarray) -> list:  # its binding wants each point as an iterator
        return [iter([float(x), float(y), 0.0]) for x, y in np.asarray(xy).tolist()]

    substrate = multineat.Substrate(points(inputs), [], points(outputs))
    net = multineat.NeuralNetwork()
    cppn.genome().BuildESHyperNEATPhenotype(net, substrate, p, multineat.RNG())
    coords = [tuple(n.substrate_coords)[:2] for n in net.neurons]
    links = [(c.source_neuron_idx, c.target_neuron_idx, c.weight) for c in net.connections]
    return coords, links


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
        ("TANH", 1.0, 0.0),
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
        ("SIGNED_SIGMOID", 2.0, -0.1),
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
        ("TANH", 1.5, 0.0),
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
