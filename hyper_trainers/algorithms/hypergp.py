"""HyperGP (Buk, Koutník & Šnorek 2009): HyperNEAT with NEAT replaced by genetic programming.

Composition, not a new pipeline: GP (:mod:`hyper_trainers.gp`) evolves one expression tree per
connection group of the substrate, and :class:`~hyper_trainers.gp.CPPFEncoding` queries them on
the same substrate, with the same weight mapping, as HyperNEAT's CPPNs.

Evolution (§2.2): a fixed population of ``pop_size``; each generation ``offspring`` children (a
number independent of the population size), each made by recombination with probability
``recombination_probability``, else by mutation with probability ``mutation_probability``, else
copied; parents come from tournaments; parents and offspring are pooled and the best
``pop_size`` survive. Generation 0 evaluates the random initial population.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hyper_trainers.core.algorithm import AlgorithmBase
from hyper_trainers.core.substrate import Substrate
from hyper_trainers.core.weight_mapping import WeightMapping
from hyper_trainers.gp.encoding import CPPFEncoding
from hyper_trainers.gp.functions import FUNCTIONS
from hyper_trainers.gp.individual import (
    Individual,
    mutate_individual,
    random_individuals,
    recombine_individuals,
)
from hyper_trainers.gp.operators import PrimitiveSet
from hyper_trainers.gp.selection import survivors, tournament

#: The paper's population (§4.1: "All 50 individuals").
DEFAULT_POP_SIZE = 50


@dataclass(frozen=True)
class HyperGPConfig:
    """Options of the ``hypergp`` algorithm; the defaults are the paper's mutation-only setting.

    Attributes:
        max_depth: most nested function calls per CPPF (3 in the paper).
        offspring: children per generation, independent of the population size. 100, the
            population of the paper's HyperNEAT (Table 1), so that a generation of either costs
            the same number of evaluations (see docs/hypergp.md).
        tournament_size: entrants per parent tournament (3: mild pressure, since plus-selection
            already keeps only the best).
        mutation_probability: chance a child is made by mutation.
        recombination_probability: chance a child is made by recombination; the paper's
            crossover setting is 0.75 with mutation 0.25. Children made by neither are copies.
        functions: the function set, names from ``hyper_trainers.gp.FUNCTIONS`` (eq. 1).
        constants: fixed constant atoms (the paper's −1).
        random_constant: (low, high) of the RandomReal atom (the paper's (−5, 5)).
        reevaluate_parents: evaluate the parents again every generation along with the offspring
            (for noisy fitness; ViVAE-Road-v0's default episode is deterministic, so off).
    """

    max_depth: int = 3
    offspring: int = 100
    tournament_size: int = 3
    mutation_probability: float = 1.0
    recombination_probability: float = 0.0
    functions: tuple[str, ...] = tuple(FUNCTIONS)
    constants: tuple[float, ...] = (-1.0,)
    random_constant: tuple[float, float] = (-5.0, 5.0)
    reevaluate_parents: bool = False

    def __post_init__(self) -> None:
        if self.offspring < 1:
            raise ValueError(f"offspring must be at least 1, got {self.offspring}")
        if self.tournament_size < 1:
            raise ValueError(f"tournament_size must be at least 1, got {self.tournament_size}")
        p_m, p_r = self.mutation_probability, self.recombination_probability
        if not (0.0 <= p_m <= 1.0 and 0.0 <= p_r <= 1.0 and p_m + p_r <= 1.0 + 1e-12):
            raise ValueError(
                "mutation_probability and recombination_probability must lie in [0, 1] and sum "
                f"to at most 1 (the paper's crossover setting: 0.25 and 0.75), got {p_m} and {p_r}"
            )
        self.primitives()  # validates functions, constants and depth

    def primitives(self) -> PrimitiveSet:
        return PrimitiveSet(
            functions=tuple(self.functions),
            constants=tuple(self.constants),
            random_constant=tuple(self.random_constant),  # type: ignore[arg-type]
            max_depth=self.max_depth,
        )


class HyperGP(AlgorithmBase[Individual]):
    """Plus-selection GP over individuals with one CPPF per substrate connection group.

    Args:
        groups: the substrate's connection group names (one tree each).
        config: the options.
        pop_size: the fixed population size.
        rng: every draw of the algorithm (trees, constants, parents, tie-breaks).
        mapping: CPPF output → weight (the substrate's by default).
    """

    def __init__(
        self,
        groups: Sequence[str],
        config: HyperGPConfig,
        pop_size: int,
        rng: np.random.Generator,
        mapping: WeightMapping | None = None,
    ) -> None:
        super().__init__()
        if pop_size < 1:
            raise ValueError(f"hypergp needs a population of at least 1, got {pop_size}")
        if not groups:
            raise ValueError("the substrate has no connection groups")
        self.config = config
        self.pop_size = pop_size
        self.groups = tuple(groups)
        self.encoding = CPPFEncoding(mapping)
        self.primitives = config.primitives()
        self._rng = rng
        self.population: list[Individual] = []
        self.fitness = np.zeros(0)

    @classmethod
    def create(
        cls,
        substrate: Substrate,
        config: HyperGPConfig,
        pop_size: int | None,
        rng: np.random.Generator,
    ) -> HyperGP:
        return cls([g.name for g in substrate.groups], config, pop_size or DEFAULT_POP_SIZE, rng)

    @staticmethod
    def batch(substrate: Substrate, config: HyperGPConfig, pop_size: int | None) -> int:
        """Individuals decoded per generation: the initial population, then the offspring (and
        the parents again with ``reevaluate_parents``)."""
        pop = pop_size or DEFAULT_POP_SIZE
        return max(pop, config.offspring + (pop if config.reevaluate_parents else 0))

    def _breed(self) -> Individual:
        c, rng = self.config, self._rng

        def parent() -> Individual:
            return self.population[tournament(self.fitness, c.tournament_size, rng)]

        u = rng.random()
        if u < c.recombination_probability:
            first = parent()
            return recombine_individuals(first, parent(), self.primitives, rng)
        if u < c.recombination_probability + c.mutation_probability:
            return mutate_individual(parent(), self.primitives, rng)
        return parent()

    def _ask(self) -> Sequence[Individual]:
        if not self.population:
            return random_individuals(self.groups, self.primitives, self.pop_size, self._rng)
        children = [self._breed() for _ in range(self.config.offspring)]
        return [*self.population, *children] if self.config.reevaluate_parents else children

    def _tell(self, genotypes: Sequence[Individual], fitness: np.ndarray) -> None:
        if not self.population:  # the initial population: all of it survives, ranked
            pool, pool_fitness = list(genotypes), fitness
            is_offspring = np.ones(len(pool), bool)
        elif self.config.reevaluate_parents:
            pool, pool_fitness = list(genotypes), fitness
            is_offspring = np.arange(len(pool)) >= len(self.population)
        else:
            pool = [*self.population, *genotypes]
            pool_fitness = np.concatenate([self.fitness, fitness])
            is_offspring = np.arange(len(pool)) >= len(self.population)
        keep = survivors(pool_fitness, is_offspring, self.pop_size, self._rng)
        self.population = [pool[i] for i in keep]
        self.fitness = pool_fitness[keep]

    def metrics(self) -> dict[str, float]:
        """Per-generation tree statistics of the population after selection: size is the nodes
        over an individual's CPPFs, depth its deepest CPPF's; ``best`` is the best so far."""
        sizes = np.array([ind.size for ind in self.population], float)
        depths = np.array([ind.depth for ind in self.population], float)
        best = self.best
        finite = self.fitness[np.isfinite(self.fitness)]
        return {
            "population_mean_fitness": float(finite.mean()) if finite.size else float("nan"),
            "tree_size_mean": float(sizes.mean()) if sizes.size else float("nan"),
            "tree_depth_mean": float(depths.mean()) if depths.size else float("nan"),
            "tree_size_best": float(best.genotype.size) if best else float("nan"),
            "tree_depth_best": float(best.genotype.depth) if best else float("nan"),
        }

    def _checkpoint(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        # Trees as exact JSON (constants are floats, which JSON round-trips); fitness as an array
        # so that -inf (a NaN episode) survives.
        data = {
            "population": [ind.trees_json() for ind in self.population],
            "rng": self._rng.bit_generator.state,
        }
        return data, {"fitness": np.asarray(self.fitness, dtype=np.float64)}

    def _restore(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        self.population = [Individual.from_json(ind) for ind in data["population"]]
        self.fitness = np.asarray(arrays["fitness"], dtype=np.float64)
        if len(self.fitness) != len(self.population):
            raise ValueError("population and fitness sizes differ")
        self._rng.bit_generator.state = data["rng"]

    def _state(self) -> dict[str, Any]:
        return {
            "population": [ind.trees_json() for ind in self.population],
            "fitness": self.fitness.tolist(),
        }
