"""HyperNEAT (``--algo hyperneat``): NEAT-evolved CPPNs queried on the substrate (§3.4).

Composition, as HyperGP: the NEAT population of :mod:`hyper_trainers.neat` evolves CPPNs with
the paper's heterogeneous nodes (eq. 3) and one bipolar-sigmoid output per substrate connection
group (ViVAE: input weights, recurrent weights, biases), and
:class:`~hyper_trainers.neat.cppn.CPPNEncoding` queries them at the substrate's coordinate tuples
through the substrate's weight mapping. Table 1 gives the defaults.

``leo: true`` adds a link-expression output (LEO, Verbancsics & Stanley 2011) per group of links:
a step that decides which links exist, so that where links are is free of what their weights
are; ``leo_seed`` starts every CPPN with locality along the first coordinate (a Gaussian of
x1 − x2 feeding the LEOs), the paper's seed towards modular networks (docs/hyperneat.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from hyper_trainers.core.algorithm import SearchAlgorithm
from hyper_trainers.core.evolvable_substrate import check_leo_threshold
from hyper_trainers.core.substrate import Substrate
from hyper_trainers.neat.activations import (
    CPPN_FUNCTIONS,
    LEO_FUNCTION,
    OUTPUT_FUNCTION,
    check_functions,
)
from hyper_trainers.neat.config import NEATConfig
from hyper_trainers.neat.cppn import CPPNEncoding
from hyper_trainers.neat.genome import Genome
from hyper_trainers.neat.operators import GenomeSpec
from hyper_trainers.neat.population import Population

#: Table 1: population size 100.
DEFAULT_POP_SIZE = 100

#: CPPN inputs: the coordinate tuple (x1, y1, x2, y2); the bias comes on top.
CPPN_INPUTS = 4

#: MultiNEAT's ``LeoThreshold``
LEO_THRESHOLD = 0.1
#: the locality seed's Gaussian and its bias into each LEO: gauss(x1 − x2) = e^(−2.5 (x1 − x2)²)
#: exceeds 0.5, and a link is expressed, where |x1 − x2| < 0.53
SEED_FUNCTION = "gauss"
SEED_BIAS = -0.5


@dataclass(frozen=True)
class HyperNEATConfig(NEATConfig):
    """HyperNEAT's options: NEAT's (see :class:`~hyper_trainers.neat.config.NEATConfig`) with
    the paper's Table 1 as defaults, plus the CPPN's.

    Attributes:
        functions: hidden CPPN nodes draw their activation from these (eq. 3).
        output_amplitude: CPPN outputs are scaled by this before the weight mapping.
        leo: a link-expression output (a step) per group of links decides which exist; the
            weights are then mapped without a threshold (MultiNEAT's ``Leo``).
        leo_threshold: a link exists where its LEO exceeds this (MultiNEAT's ``LeoThreshold``).
        leo_seed: every initial CPPN has a Gaussian hidden node of x1 − x2 feeding the LEOs,
            which express at first only the links between nearby x (Verbancsics & Stanley's
            locality seed; MultiNEAT declares ``LeoSeed`` but never reads it).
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
    leo: bool = False
    leo_threshold: float = LEO_THRESHOLD
    leo_seed: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.feed_forward:
            raise ValueError("feed_forward must be true: CPPNs are evaluated as acyclic networks")
        if not self.functions:
            raise ValueError("functions must name at least one CPPN function")
        check_functions(self.functions)
        if not self.output_amplitude > 0:
            raise ValueError(f"output_amplitude must be positive, got {self.output_amplitude}")
        check_leo_threshold(self.leo_threshold)
        if self.leo_seed and not self.leo:
            raise ValueError("leo_seed seeds the link-expression output: it needs leo: true")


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
    output per connection group, then with ``leo`` one per group of links) and the encoding
    that queries them on the substrate."""
    groups = tuple(g.name for g in substrate.groups)
    if not groups:
        raise ValueError("the substrate has no connection groups")
    gated = tuple(g.name for g in substrate.groups if g.kind != "bias") if config.leo else ()
    spec = cppn_spec(config, len(groups), len(gated))
    encoding = CPPNEncoding(
        groups,
        spec.functions,
        config.output_amplitude,
        leo=gated,
        leo_threshold=config.leo_threshold,
    )
    return spec, encoding


def cppn_spec(config: HyperNEATConfig, n_weights: int, n_leo: int) -> GenomeSpec:
    """The genomes of HyperNEAT's and ES-HyperNEAT's CPPNs: the coordinate tuple and the bias
    in, ``n_weights`` weight outputs, then ``n_leo`` link-expression outputs (steps), with the
    locality seed when ``config.leo_seed``."""
    extra = (LEO_FUNCTION,) * bool(n_leo) + (SEED_FUNCTION,) * config.leo_seed
    names = tuple(dict.fromkeys((OUTPUT_FUNCTION, *config.functions, *extra)))
    outputs = (OUTPUT_FUNCTION,) * n_weights + (LEO_FUNCTION,) * n_leo
    seed_nodes: tuple[str, ...] = ()
    seed_links: tuple[tuple[int, int, float], ...] = ()
    if config.leo_seed:
        first_leo = CPPN_INPUTS + 1 + n_weights
        gauss = first_leo + n_leo  # the first hidden key
        leos = range(first_leo, gauss)
        seed_nodes = (SEED_FUNCTION,)
        seed_links = (
            (0, gauss, 1.0),  # x1 − x2
            (2, gauss, -1.0),
            *((i, k, 0.0) for k in leos for i in range(CPPN_INPUTS)),  # no other coordinate
            *((CPPN_INPUTS, k, SEED_BIAS) for k in leos),
            *((gauss, k, 1.0) for k in leos),
        )
    return GenomeSpec(
        CPPN_INPUTS,
        n_weights + n_leo,
        names,
        OUTPUT_FUNCTION,
        config.functions,
        outputs if n_leo else (),
        seed_nodes,
        seed_links,
    )
