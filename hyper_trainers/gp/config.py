"""GP's options: the tree limits, the function set and the breeding probabilities."""

from __future__ import annotations

from dataclasses import dataclass

from hyper_trainers.core.bounds import MAX_TREE_DEPTH, at_most
from hyper_trainers.gp.functions import FUNCTIONS
from hyper_trainers.gp.operators import PrimitiveSet


@dataclass(frozen=True)
class GPConfig:
    """Options of GP's plus-selection search; the defaults are the paper's mutation-only
    setting (HyperGP's, :mod:`hyper_trainers.algorithms.hypergp`).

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
        at_most("algorithm.max_depth", self.max_depth, MAX_TREE_DEPTH)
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

    def batch(self, pop_size: int) -> int:
        """Individuals evaluated per generation: the initial population, then the offspring
        (and the parents again with ``reevaluate_parents``)."""
        return max(pop_size, self.offspring + (pop_size if self.reevaluate_parents else 0))
