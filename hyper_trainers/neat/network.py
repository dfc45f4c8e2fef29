"""Direct NEAT: a genome is itself the controller, decoded onto the substrate's inputs/outputs.

Genome input k is substrate input k, the bias node feeds the neurons' biases, genome output j is
neuron ``substrate.output_indices[j]``, and hidden nodes become extra neurons after the
substrate's own (padded to the batch's largest genome; unused neurons have no links and stay 0).
The network then runs as any other: every neuron updated synchronously from the previous state,
once per env step (neat-python's ``RecurrentNetwork`` semantics), so recurrent links just work.
The neurons apply the run's ``substrate.activation``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.substrate import Substrate
from hyper_trainers.neat.genes import NodeKind
from hyper_trainers.neat.genome import Genome, describe


def _neuron_index(genome: Genome, substrate: Substrate) -> np.ndarray:
    """Per genome node: its neuron index, or −1 for inputs and the bias."""
    index = np.full(genome.n_nodes, -1, np.int64)
    outputs = np.flatnonzero(genome.kinds == NodeKind.OUTPUT)
    hidden = np.flatnonzero(genome.kinds == NodeKind.HIDDEN)
    index[outputs] = substrate.output_indices
    index[hidden] = substrate.n_neurons + np.arange(hidden.size)
    return index


@dataclass(frozen=True)
class DirectNEATEncoding:
    """Genomes → network parameters with the genome's own topology (see the module doc).

    Attributes:
        functions: the genomes' activation table (for :meth:`from_json`).
    """

    functions: tuple[str, ...]

    def decode(self, genotypes: Sequence[Genome], substrate: Substrate) -> NetworkParams:
        n_in = substrate.n_inputs
        hidden = max(int(np.sum(g.kinds == NodeKind.HIDDEN)) for g in genotypes)
        n = substrate.n_neurons + hidden
        pop = len(genotypes)
        w_in, w_rec, bias = np.zeros((pop, n, n_in)), np.zeros((pop, n, n)), np.zeros((pop, n))
        for p, g in enumerate(genotypes):
            if int(np.sum(g.kinds == NodeKind.INPUT)) != n_in:
                raise ValueError(f"genome has a different number of inputs than the {n_in} here")
            neuron = _neuron_index(g, substrate)
            on = g.enabled
            src, dst = g.index_of(g.sources[on]), g.index_of(g.targets[on])
            w, kind = g.weights[on], g.kinds[src]
            to = neuron[dst]
            from_input = kind == NodeKind.INPUT
            from_bias = kind == NodeKind.BIAS
            from_neuron = ~(from_input | from_bias)
            # np.add.at, not assignment: an input and the bias are distinct genes per target
            np.add.at(w_in[p], (to[from_input], src[from_input]), w[from_input])
            np.add.at(bias[p], to[from_bias], w[from_bias])
            np.add.at(w_rec[p], (to[from_neuron], neuron[src[from_neuron]]), w[from_neuron])
        return NetworkParams(w_in, w_rec, bias)

    def to_json(self, genotype: Genome) -> dict[str, Any]:
        return genotype.to_json()

    def from_json(self, data: dict[str, Any]) -> Genome:
        return Genome.from_json(data, self.functions)

    def size(self, genotype: Genome) -> int:
        """Node genes plus enabled connection genes."""
        return sum(genotype.size)

    def describe(self, genotype: Genome) -> str:
        return "NEAT genome: " + describe(genotype, {})

    def neuron_coords(self, genotype: Genome, substrate: Substrate) -> None:
        """The substrate's own."""
        return None
