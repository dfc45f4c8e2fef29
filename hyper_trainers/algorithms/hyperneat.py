"""HyperNEAT (``--algo hyperneat``): NEAT-evolved CPPNs queried on the substrate (§3.4).

Composition, as HyperGP: the NEAT population of :mod:`hyper_trainers.neat` evolves CPPNs with
the paper's heterogeneous nodes (eq. 3) and one bipolar-sigmoid output per substrate connection
group (ViVAE: input weights, recurrent weights, biases), and
:class:`~hyper_trainers.neat.cppn.CPPNEncoding` queries them at the substrate's coordinate tuples
through the substrate's weight mapping. Table 1 gives the defaults.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from hyper_trainers.core.algorithm import SearchAlgorithm
from hyper_trainers.core.substrate import Substrate
from hyper_trainers.neat.activations import CPPN_FUNCTIONS, OUTPUT_FUNCTION, check_functions
from hyper_trainers.neat.config import NEATConfig
from hyper_trainers.neat.cppn import CPPNEncoding
from hyper_trainers.neat.genome import Genome
from hyper_trainers.neat.operators import GenomeSpec
from hyper_trainers.neat.population import Population

#: Table 1: population size 100.
DEFAULT_POP_SIZE = 100

#: CPPN inputs: the coordinate tuple (x1, y1, x2, y2); the bias comes on top.
CPPN_INPUTS = 4


@dataclass(frozen=True)
class HyperNEATConfig(NEATConfig):
    """HyperNEAT's options: NEAT's (see :class:`~hyper_trainers.neat.config.NEATConfig`) with
    the paper's Table 1 as defaults, plus the CPPN's.

    Attributes:
        functions: hidden CPPN nodes draw their activation from these (eq. 3).
        output_amplitude: CPPN outputs are scaled by this before the weight mapping.
    """

    compatibility_threshold: float = 15.0
    excess_coefficient: float = 2.0
    disjoint_coefficient: float = 2.0
    weight_coefficient: float = 0.5
    activation_coefficient: float = 1.0
    mating_probability: float = 0.75
    add_link_probability: float = 0.3
    add_node_probability: float = 0.1
    elitism: float = 0.05
    weight_amplitude: float = 3.0
    feed_forward: bool = True
    functions: tuple[str, ...] = tuple(CPPN_FUNCTIONS)
    output_amplitude: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.feed_forward:
            raise ValueError("feed_forward must be true: CPPNs are evaluated as acyclic networks")
        if not self.functions:
            raise ValueError("functions must name at least one CPPN function")
        check_functions(self.functions)
        if not self.output_amplitude > 0:
            raise ValueError(f"output_amplitude must be positive, got {self.output_amplitude}")


class HyperNEAT(SearchAlgorithm[Genome]):
    """NEAT's population of CPPNs composed with the CPPN encoding on the substrate: one
    output per substrate connection group."""

    Config = HyperNEATConfig
    summary = "HyperNEAT: NEAT-evolved CPPNs on the substrate (§3.4)"
    default_population: ClassVar[int] = DEFAULT_POP_SIZE
    search: Population

    @classmethod
    def create(
        cls,
        substrate: Substrate,
        options: HyperNEATConfig,
        pop_size: int | None,
        rng: np.random.Generator,
    ) -> HyperNEAT:
        spec, encoding = cppn_genomes(substrate, options)
        pop = pop_size or cls.default_population
        return cls(Population(spec, options, pop, rng), encoding, options, pop)


def cppn_genomes(substrate: Substrate, config: HyperNEATConfig) -> tuple[GenomeSpec, CPPNEncoding]:
    """HyperNEAT's CPPNs for a substrate: the genomes' spec (the coordinate tuple in, one
    output per connection group) and the encoding that queries them on the substrate."""
    groups = tuple(g.name for g in substrate.groups)
    if not groups:
        raise ValueError("the substrate has no connection groups")
    names = tuple(dict.fromkeys((OUTPUT_FUNCTION, *config.functions)))
    spec = GenomeSpec(CPPN_INPUTS, len(groups), names, OUTPUT_FUNCTION, config.functions)
    return spec, CPPNEncoding(groups, names, config.output_amplitude)
