"""Feed-forward evaluation of NEAT genomes over many input points at once (CPPNs).

A genome is compiled once into its topological order (:class:`FeedForward`); evaluation then
runs one vectorised multiply-add and one activation per node over all points: no per-point
Python. The CPPN encoding queries one output per substrate connection group at that group's
coordinate tuples (x1, y1, x2, y2), with a constant bias input.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hyper_trainers.core.encodings import decode_weight_functions
from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.substrate import Substrate
from hyper_trainers.core.weight_mapping import WeightMapping
from hyper_trainers.neat.activations import CPPN_FUNCTIONS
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
        self, genome: Genome, functions: Functions = CPPN_FUNCTIONS, bias: float = 1.0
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

    Attributes:
        groups: the connection group names, in output order.
        functions: the genomes' activation table (for :meth:`from_json`).
        output_amplitude: CPPN output scale.
        mapping: raw output → weight; None uses the substrate's.
    """

    groups: tuple[str, ...]
    functions: tuple[str, ...] = tuple(CPPN_FUNCTIONS)
    output_amplitude: float = 1.0
    mapping: WeightMapping | None = None

    def weight_functions(self, genome: Genome) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
        """Group name → the CPPN output for that group, over any (n, 4) coordinates."""
        net = FeedForward(genome)
        scale = self.output_amplitude

        def output(k: int) -> Callable[[np.ndarray], np.ndarray]:
            return lambda c: scale * net(c)[:, k]

        return {g: output(k) for k, g in enumerate(self.groups)}

    def decode(self, genotypes: Sequence[Genome], substrate: Substrate) -> NetworkParams:
        functions = [self.weight_functions(g) for g in genotypes]
        return decode_weight_functions(functions, substrate, self.mapping)

    def to_json(self, genotype: Genome) -> dict[str, Any]:
        return {"outputs": list(self.groups), **genotype.to_json()}

    def from_json(self, data: dict[str, Any]) -> Genome:
        return Genome.from_json(data, self.functions)

    def size(self, genotype: Genome) -> int:
        """Node genes plus enabled connection genes."""
        return sum(genotype.size)

    def describe(self, genotype: Genome) -> str:
        """A one-paragraph summary of a CPPN for the end-of-run print."""
        return "CPPN: " + describe(genotype, {k: f"f_{g}" for k, g in enumerate(self.groups)})

    def neuron_coords(self, genotype: Genome, substrate: Substrate) -> None:
        """The substrate's own."""
        return None
