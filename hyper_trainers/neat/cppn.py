"""Feed-forward evaluation of NEAT genomes over many input points at once (CPPNs).

A genome is compiled once into its topological order (:class:`FeedForward`); evaluation then
runs one vectorised multiply-add and one activation per node over all points: no per-point
Python. The CPPN encoding queries one output per substrate connection group at that group's
coordinate tuples (x1, y1, x2, y2), with a constant bias input; with link-expression outputs
(LEO, Verbancsics & Stanley 2011) one more output per group of links decides which of them exist.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from hyper_trainers.core.encodings import decode_weight_functions
from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.substrate import Substrate
from hyper_trainers.core.weight_mapping import WeightMapping
from hyper_trainers.neat.activations import CPPN_FUNCTIONS, NODE_FUNCTIONS
from hyper_trainers.neat.genes import NodeKind
from hyper_trainers.neat.genome import Genome, describe

Functions = Mapping[str, Callable[[np.ndarray], np.ndarray]]


class FeedForward:
    """A compiled acyclic genome: ``net(points)`` with points (n, I) → outputs (n, O).

    Nodes without a path from an input still evaluate (to f(0)); disabled links are ignored.

    Args:
        genome: an acyclic genome (its bias is the input after the I real ones).
        functions: activation name → vectorised function.
        bias: the bias input's value (MultiNEAT's ``CPPN_Bias``).
    """

    def __init__(
        self, genome: Genome, functions: Functions = NODE_FUNCTIONS, bias: float = 1.0
    ) -> None:
        self.bias_value = float(bias)
        self.n_inputs = int(np.sum(genome.kinds == NodeKind.INPUT))
        self.n_nodes = genome.n_nodes
        self.outputs = np.flatnonzero(genome.kinds == NodeKind.OUTPUT)
        self.bias = int(np.flatnonzero(genome.kinds == NodeKind.BIAS)[0])
        on = genome.enabled
        src, dst = genome.index_of(genome.sources[on]), genome.index_of(genome.targets[on])
        w = genome.weights[on]
        # links grouped by target, each group in gene order (a stable sort)
        by_target = np.argsort(dst, kind="stable")
        src, dst, w = src[by_target], dst[by_target], w[by_target]
        bounds = np.searchsorted(dst, np.arange(genome.n_nodes + 1))
        position = {k: i for i, k in enumerate(genome.nodes.tolist())}
        names = [genome.functions[a] for a in genome.activations.tolist()]
        self.steps: list[tuple[int, np.ndarray, np.ndarray, Callable[[np.ndarray], np.ndarray]]]
        self.steps = []
        for key in genome.topological_order():
            i = position[key]
            lo, hi = int(bounds[i]), int(bounds[i + 1])
            self.steps.append((i, src[lo:hi], w[lo:hi], functions[names[i]]))

    def __call__(self, points: np.ndarray) -> np.ndarray:
        points = np.asarray(points, np.float64)
        values = np.zeros((self.n_nodes, len(points)))
        values[: self.n_inputs] = points.T
        values[self.bias] = self.bias_value
        for i, sources, weights, fn in self.steps:
            values[i] = fn(weights @ values[sources])
        return values[self.outputs].T


@dataclass(frozen=True)
class CPPNEncoding:
    """CPPN genomes → network parameters: output k of a CPPN is the weight function of the
    substrate's k-th connection group, scaled by ``output_amplitude`` (Table 1's CPPN output
    amplitude, 1.0) before the substrate's weight mapping (threshold 0.2, amplitude 3.0).

    With link-expression outputs (``leo``: the groups of links they gate, their outputs after
    the weights, in this order) a link exists where its group's LEO exceeds ``leo_threshold``,
    and its weight output is mapped without a threshold: the LEO decides expression, as in
    Verbancsics & Stanley (2011) and MultiNEAT's ``BuildHyperNEATPhenotype`` (which expresses
    a link where its link output is positive and scales its weight without a threshold);
    biases are no links: they keep the mapping's threshold.

    Attributes:
        groups: the connection group names, in output order.
        functions: the genomes' activation table (for :meth:`from_json`).
        output_amplitude: CPPN output scale.
        mapping: raw output → weight; None uses the substrate's.
        leo: the groups gated by a link-expression output, in output order.
        leo_threshold: a link is expressed where its LEO exceeds this.
    """

    groups: tuple[str, ...]
    functions: tuple[str, ...] = tuple(CPPN_FUNCTIONS)
    output_amplitude: float = 1.0
    mapping: WeightMapping | None = None
    leo: tuple[str, ...] = ()
    leo_threshold: float = 0.1

    @property
    def outputs(self) -> tuple[str, ...]:
        """The CPPN's outputs by name: the groups', then ``leo_<group>`` per gated group."""
        return (*self.groups, *(f"leo_{g}" for g in self.leo))

    def weight_functions(self, genome: Genome) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
        """Group name → the CPPN output for that group, over any (n, 4) coordinates."""
        return self.functions_of(FeedForward(genome))

    def functions_of(
        self, net: Callable[[np.ndarray], np.ndarray]
    ) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
        """Group name → its weight function, of any CPPN ``net``: (n, 4) → (n, outputs); a gated
        group's is 0 where its LEO does not exceed the threshold."""
        scale, threshold = self.output_amplitude, self.leo_threshold
        gate = {g: len(self.groups) + j for j, g in enumerate(self.leo)}

        def output(k: int) -> Callable[[np.ndarray], np.ndarray]:
            return lambda c: scale * net(c)[:, k]

        def gated(k: int, j: int) -> Callable[[np.ndarray], np.ndarray]:
            def f(c: np.ndarray) -> np.ndarray:
                out = net(c)
                return np.where(out[:, j] > threshold, scale * out[:, k], 0.0)

            return f

        return {g: gated(k, gate[g]) if g in gate else output(k) for k, g in enumerate(self.groups)}

    def link_mappings(self, substrate: Substrate) -> dict[str, WeightMapping]:
        """The gated groups' mapping: the encoding's (or the substrate's) without a threshold."""
        mapping = replace(self.mapping or substrate.mapping, threshold=0.0)
        return dict.fromkeys(self.leo, mapping)

    def decode(self, genotypes: Sequence[Genome], substrate: Substrate) -> NetworkParams:
        functions = [self.weight_functions(g) for g in genotypes]
        return decode_weight_functions(
            functions, substrate, self.mapping, self.link_mappings(substrate)
        )

    def to_json(self, genotype: Genome) -> dict[str, Any]:
        return {"outputs": list(self.outputs), **genotype.to_json()}

    def from_json(self, data: dict[str, Any]) -> Genome:
        return cppn_from_json(data, self.functions, self.outputs)

    def size(self, genotype: Genome) -> int:
        """Node genes plus enabled connection genes."""
        return sum(genotype.size)

    def describe(self, genotype: Genome) -> str:
        """A one-paragraph summary of a CPPN for the end-of-run print."""
        return "CPPN: " + describe(genotype, {k: f"f_{g}" for k, g in enumerate(self.outputs)})

    def neuron_coords(self, genotype: Genome, substrate: Substrate) -> None:
        """The substrate's own."""
        return None


def cppn_from_json(
    data: dict[str, Any], functions: Sequence[str], outputs: Sequence[str]
) -> Genome:
    """A saved CPPN (``best.json``, a checkpoint's best), refused unless it has the run's
    outputs: a CPPN saved with or without LEO does not fit a run of the other kind."""
    nodes = data["nodes"]
    n_outputs = sum(1 for n in nodes if isinstance(n, dict) and n.get("kind") == "output")
    names = data.get("outputs", list(outputs))
    if n_outputs != len(outputs) or list(names) != list(outputs):
        raise ValueError(
            f"the CPPN has {n_outputs} outputs ({', '.join(map(str, names))}); this run's CPPNs "
            f"have {len(outputs)} ({', '.join(outputs)}): is algorithm.leo as when it was saved?"
        )
    return Genome.from_json(data, functions)
