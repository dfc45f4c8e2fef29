"""HyperGP (Buk, Koutník & Šnorek 2009): HyperNEAT with NEAT replaced by genetic programming.

Composition, not a new pipeline: GP's plus-selection search (:mod:`hyper_trainers.gp.population`)
evolves one expression tree per connection group of the substrate, and
:class:`~hyper_trainers.gp.CPPFEncoding` queries them on the same substrate, with the same
weight mapping, as HyperNEAT's CPPNs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from hyper_trainers.core.algorithm import Plan, SearchAlgorithm
from hyper_trainers.core.substrate import Substrate, SubstrateSizes
from hyper_trainers.core.weight_mapping import WeightMapping
from hyper_trainers.gp.config import GPConfig
from hyper_trainers.gp.encoding import CPPFEncoding
from hyper_trainers.gp.individual import Individual
from hyper_trainers.gp.population import Population

#: The paper's population (§4.1: "All 50 individuals").
DEFAULT_POP_SIZE = 50


@dataclass(frozen=True)
class HyperGPConfig(GPConfig):
    """Options of the ``hypergp`` algorithm: GP's (:class:`~hyper_trainers.gp.config.GPConfig`),
    whose defaults are the paper's mutation-only setting."""


class HyperGP(SearchAlgorithm[Individual]):
    """GP's population of individuals (one CPPF per substrate connection group) composed with
    the CPPF encoding on the substrate."""

    Config = HyperGPConfig
    summary = "HyperGP: GP-evolved CPPFs on the substrate (the paper's)"
    default_population: ClassVar[int] = DEFAULT_POP_SIZE
    search: Population

    @classmethod
    def plan(cls, sizes: SubstrateSizes, options: HyperGPConfig, pop_size: int | None) -> Plan:
        """A generation evaluates the offspring, not the population (generation 0 excepted)."""
        plan = super().plan(sizes, options, pop_size)
        return replace(plan, batch=options.batch(plan.pop_size))

    @classmethod
    def create(
        cls,
        substrate: Substrate,
        options: HyperGPConfig,
        pop_size: int | None,
        rng: np.random.Generator,
    ) -> HyperGP:
        groups = [g.name for g in substrate.groups]
        return cls.for_groups(groups, options, pop_size or cls.default_population, rng)

    @classmethod
    def for_groups(
        cls,
        groups: Sequence[str],
        config: GPConfig,
        pop_size: int,
        rng: np.random.Generator,
        mapping: WeightMapping | None = None,
    ) -> HyperGP:
        """HyperGP over one tree per named group; ``mapping``: CPPF output → weight (the
        substrate's by default)."""
        population = Population(groups, config, pop_size, rng)
        return cls(population, CPPFEncoding(mapping), config, pop_size)

    def metrics(self) -> dict[str, float]:
        """Per-generation tree statistics of the population after selection (GP's) and of the
        best so far: size is the nodes over an individual's CPPFs, depth its deepest CPPF's."""
        best = self.best
        return {
            **self.search.metrics(),
            "tree_size_best": float(best.genotype.size) if best else float("nan"),
            "tree_depth_best": float(best.genotype.depth) if best else float("nan"),
        }
