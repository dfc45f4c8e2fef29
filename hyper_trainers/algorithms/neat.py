"""Direct NEAT (``--algo neat``): the evolved genome is the controller itself.

Stanley & Miikkulainen's NEAT (:mod:`hyper_trainers.neat`) with its published defaults; genomes
link the substrate's inputs (and a bias) to its outputs and grow hidden neurons and recurrent
links, decoded by :class:`~hyper_trainers.neat.network.DirectNEATEncoding`. HyperNEAT
(:mod:`hyper_trainers.algorithms.hyperneat`) is the same population with a CPPN encoding.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hyper_trainers.core.algorithm import AlgorithmBase
from hyper_trainers.core.encodings import Encoding
from hyper_trainers.core.substrate import Substrate
from hyper_trainers.neat.config import NEATConfig
from hyper_trainers.neat.genome import Genome
from hyper_trainers.neat.network import DirectNEATEncoding
from hyper_trainers.neat.operators import GenomeSpec
from hyper_trainers.neat.population import Population

#: Stanley & Miikkulainen (2002), §4.1: a population of 150.
DEFAULT_POP_SIZE = 150

#: Direct NEAT's one activation name: every node applies the controller neurons' function
#: (the run's ``substrate.activation``).
NEURON = "neuron"


class NEATAlgorithm(AlgorithmBase[Genome]):
    """A NEAT :class:`~hyper_trainers.neat.population.Population` behind ask/tell.

    Args:
        spec: the genomes' inputs, outputs and activations.
        config: NEAT's options.
        pop_size: genomes per generation.
        rng: every draw of the algorithm.
        encoding: how genomes become networks.
    """

    #: the population when ``pop_size`` is None
    default_pop_size = DEFAULT_POP_SIZE

    def __init__(
        self,
        spec: GenomeSpec,
        config: NEATConfig,
        pop_size: int,
        rng: np.random.Generator,
        encoding: Encoding[Genome],
    ) -> None:
        super().__init__()
        self.config = config
        self.pop_size = pop_size
        self.encoding = encoding
        self.population = Population(spec, config, pop_size, rng)

    def _ask(self) -> Sequence[Genome]:
        return list(self.population.genomes)

    @classmethod
    def batch(cls, substrate: Substrate, config: NEATConfig, pop_size: int | None) -> int:
        """Individuals decoded per generation (for the memory check before creating)."""
        return pop_size or cls.default_pop_size

    def _tell(self, genotypes: Sequence[Genome], fitness: np.ndarray) -> None:
        self.population.advance(fitness)

    def metrics(self) -> dict[str, float]:
        """Species count and mean/best genome size (nodes, enabled links) per generation."""
        return self.population.metrics()

    def _state(self) -> dict[str, Any]:
        return {"species": [s.to_json() for s in self.population.species]}

    def _checkpoint(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        return self.population.checkpoint()

    def _restore(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        self.population.restore(data, arrays)


class NEAT(NEATAlgorithm):
    """Direct NEAT on a substrate's inputs and outputs."""

    @classmethod
    def create(
        cls,
        substrate: Substrate,
        config: NEATConfig,
        pop_size: int | None,
        rng: np.random.Generator,
    ) -> NEAT:
        return cls.for_io(substrate.n_inputs, substrate.n_outputs, config, pop_size, rng)

    @classmethod
    def for_io(
        cls,
        n_inputs: int,
        n_outputs: int,
        config: NEATConfig,
        pop_size: int | None,
        rng: np.random.Generator,
    ) -> NEAT:
        """Direct NEAT for any task with these many inputs and outputs (e.g. XOR)."""
        spec = GenomeSpec(n_inputs, n_outputs, (NEURON,), NEURON, (NEURON,))
        encoding = DirectNEATEncoding(spec.functions)
        return cls(spec, config, pop_size or DEFAULT_POP_SIZE, rng, encoding)
