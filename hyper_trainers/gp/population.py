"""GP's plus-selection search over individuals of one tree per connection group (§2.2).

A fixed population of ``pop_size``; each generation ``offspring`` children (a number
independent of the population size), each made by recombination with probability
``recombination_probability``, else by mutation with probability ``mutation_probability``, else
copied; parents come from tournaments; parents and offspring are pooled and the best
``pop_size`` survive. Generation 0 evaluates the random initial population. It is a
:class:`~hyper_trainers.core.algorithm.Search`: HyperGP composes it with the CPPF encoding.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hyper_trainers.gp.config import GPConfig
from hyper_trainers.gp.individual import (
    Individual,
    mutate_individual,
    random_individuals,
    recombine_individuals,
)
from hyper_trainers.gp.selection import survivors, tournament


class Population:
    """The survivors, their fitness, and the breeding of the next offspring.

    Args:
        groups: the substrate's connection group names (one tree each).
        config: the options.
        pop_size: the fixed population size.
        rng: every draw of the search (trees, constants, parents, tie-breaks).
    """

    def __init__(
        self, groups: Sequence[str], config: GPConfig, pop_size: int, rng: np.random.Generator
    ) -> None:
        if pop_size < 1:
            raise ValueError(f"hypergp needs a population of at least 1, got {pop_size}")
        if not groups:
            raise ValueError("the substrate has no connection groups")
        self.config = config
        self.pop_size = pop_size
        self.groups = tuple(groups)
        self.primitives = config.primitives()
        self._rng = rng
        self.individuals: list[Individual] = []
        self.fitness = np.zeros(0)

    def _breed(self) -> Individual:
        c, rng = self.config, self._rng

        def parent() -> Individual:
            return self.individuals[tournament(self.fitness, c.tournament_size, rng)]

        u = rng.random()
        if u < c.recombination_probability:
            first = parent()
            return recombine_individuals(first, parent(), self.primitives, rng)
        if u < c.recombination_probability + c.mutation_probability:
            return mutate_individual(parent(), self.primitives, rng)
        return parent()

    def ask(self) -> list[Individual]:
        """The random initial population, then each generation's offspring (with the parents
        first under ``reevaluate_parents``)."""
        if not self.individuals:
            return random_individuals(self.groups, self.primitives, self.pop_size, self._rng)
        children = [self._breed() for _ in range(self.config.offspring)]
        return [*self.individuals, *children] if self.config.reevaluate_parents else children

    def tell(self, genotypes: Sequence[Individual], fitness: np.ndarray) -> None:
        """Pool the parents (with their fitness, or re-evaluated) and the offspring; the best
        ``pop_size`` survive."""
        if not self.individuals:  # the initial population: all of it survives, ranked
            pool, pool_fitness = list(genotypes), fitness
            is_offspring = np.ones(len(pool), bool)
        elif self.config.reevaluate_parents:
            pool, pool_fitness = list(genotypes), fitness
            is_offspring = np.arange(len(pool)) >= len(self.individuals)
        else:
            pool = [*self.individuals, *genotypes]
            pool_fitness = np.concatenate([self.fitness, fitness])
            is_offspring = np.arange(len(pool)) >= len(self.individuals)
        keep = survivors(pool_fitness, is_offspring, self.pop_size, self._rng)
        self.individuals = [pool[i] for i in keep]
        self.fitness = pool_fitness[keep]

    def metrics(self) -> dict[str, float]:
        """The survivors' mean fitness, tree size (nodes over an individual's CPPFs) and depth
        (its deepest CPPF's)."""
        sizes = np.array([ind.size for ind in self.individuals], float)
        depths = np.array([ind.depth for ind in self.individuals], float)
        finite = self.fitness[np.isfinite(self.fitness)]
        return {
            "population_mean_fitness": float(finite.mean()) if finite.size else float("nan"),
            "tree_size_mean": float(sizes.mean()) if sizes.size else float("nan"),
            "tree_depth_mean": float(depths.mean()) if depths.size else float("nan"),
        }

    def checkpoint(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        # Trees as exact JSON (constants are floats, which JSON round-trips); fitness as an array
        # so that -inf (a NaN episode) survives.
        data = {
            "population": [ind.trees_json() for ind in self.individuals],
            "rng": self._rng.bit_generator.state,
        }
        return data, {"fitness": np.asarray(self.fitness, dtype=np.float64)}

    def restore(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        self.individuals = [Individual.from_json(ind) for ind in data["population"]]
        self.fitness = np.asarray(arrays["fitness"], dtype=np.float64)
        if len(self.fitness) != len(self.individuals):
            raise ValueError("population and fitness sizes differ")
        self._rng.bit_generator.state = data["rng"]

    def state(self) -> dict[str, Any]:
        return {
            "population": [ind.trees_json() for ind in self.individuals],
            "fitness": self.fitness.tolist(),
        }
