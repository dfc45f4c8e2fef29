"""Direct NEAT (``--algo neat``): the evolved genome is the controller itself.

Stanley & Miikkulainen's NEAT (:mod:`hyper_trainers.neat`) with its published defaults; genomes
link the substrate's inputs (and a bias) to its outputs and grow hidden neurons and recurrent
links, decoded by :class:`~hyper_trainers.neat.network.DirectNEATEncoding`. HyperNEAT
(:mod:`hyper_trainers.algorithms.hyperneat`) is the same population with a CPPN encoding.
"""

from __future__ import annotations

from dataclasses import replace
from typing import ClassVar

import numpy as np

from hyper_trainers.core.algorithm import Plan, SearchAlgorithm
from hyper_trainers.core.substrate import Substrate, SubstrateSizes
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


class NEAT(SearchAlgorithm[Genome]):
    """NEAT's population composed with the direct encoding, on a substrate's inputs and
    outputs."""

    Config = NEATConfig
    summary = "NEAT: the evolved genome is the controller (direct encoding)"
    default_population: ClassVar[int] = DEFAULT_POP_SIZE
    search: Population

    @classmethod
    def plan(cls, sizes: SubstrateSizes, options: NEATConfig, pop_size: int | None) -> Plan:
        """Genomes start with the substrate's neurons and grow hidden ones without a cap."""
        return replace(super().plan(sizes, options, pop_size), grows=True)

    @classmethod
    def create(
        cls,
        substrate: Substrate,
        options: NEATConfig,
        pop_size: int | None,
        rng: np.random.Generator,
    ) -> NEAT:
        return cls.for_io(substrate.n_inputs, substrate.n_outputs, options, pop_size, rng)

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
        pop = pop_size or cls.default_population
        population = Population(spec, config, pop, rng)
        return cls(population, DirectNEATEncoding(spec.functions), config, pop)
