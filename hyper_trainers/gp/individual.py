"""A HyperGP individual: one CPPF per connection group of the substrate (§3.2).

For ViVAE that is the paper's three: f_i (group ``input``), f_o (``recurrent``) and f_b
(``bias``); a generic env's substrate brings its own groups (``input``, ``bias``, …).
The operators of :mod:`~hyper_trainers.gp.operators` act on one CPPF at a time: mutating or
recombining every function at once would make each child a jump rather than a step.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hyper_trainers.gp import tree as trees
from hyper_trainers.gp.operators import PrimitiveSet, mutate, random_tree, recombine
from hyper_trainers.gp.tree import Tree


@dataclass(frozen=True)
class Individual:
    """Group name → CPPF, in the substrate's group order. Treat ``trees`` as read-only."""

    trees: Mapping[str, Tree]

    @property
    def size(self) -> int:
        """Nodes over all CPPFs."""
        return sum(t.size for t in self.trees.values())

    @property
    def depth(self) -> int:
        """The deepest CPPF's depth (function levels)."""
        return max((t.depth for t in self.trees.values()), default=0)

    def with_tree(self, group: str, tree: Tree) -> Individual:
        return Individual({**self.trees, group: tree})

    def formulas(self, digits: int | None = 4) -> dict[str, str]:
        """Per group, the simplified formula as text, constants to ``digits`` significant digits
        (:func:`~hyper_trainers.gp.symbolic.formula`)."""
        from hyper_trainers.gp.symbolic import formula  # sympy loads only when one is printed

        return {g: formula(t, digits).text for g, t in self.trees.items()}

    def to_json(self) -> dict[str, Any]:
        """Per group: the simplified formula as text and as LaTeX, for reading, and the exact
        tree, which is the genotype (what ``best.json`` holds)."""
        from hyper_trainers.gp.symbolic import formula

        data = {}
        for group, t in self.trees.items():
            shown = formula(t)
            data[group] = {"formula": shown.text, "latex": shown.latex, "tree": trees.to_json(t)}
        return data

    def trees_json(self) -> dict[str, Any]:
        """Per group, the exact tree only: what checkpoints keep of a population, where nobody
        reads the formulas and printing each would cost milliseconds."""
        return {group: trees.to_json(t) for group, t in self.trees.items()}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Individual:
        """Inverse of :meth:`to_json` and of :meth:`trees_json` (bare trees per group)."""
        return cls(
            {
                group: trees.from_json(v["tree"] if isinstance(v, Mapping) else v)
                for group, v in data.items()
            }
        )


def random_individual(
    groups: Sequence[str], pset: PrimitiveSet, rng: np.random.Generator
) -> Individual:
    """One random expression per group, from the generator at the full depth bound."""
    return Individual({g: random_tree(pset, rng) for g in groups})


def random_individuals(
    groups: Sequence[str], pset: PrimitiveSet, n: int, rng: np.random.Generator
) -> list[Individual]:
    """``n`` random individuals, one after another from the generator: HyperGP's generation 0
    (and what random search with the ``hypergp`` initializer draws every generation)."""
    return [random_individual(groups, pset, rng) for _ in range(n)]


def _pick_group(individual: Individual, rng: np.random.Generator) -> str:
    groups = list(individual.trees)
    return groups[int(rng.integers(len(groups)))]


def mutate_individual(
    individual: Individual, pset: PrimitiveSet, rng: np.random.Generator
) -> Individual:
    """Mutate one CPPF, chosen uniformly among the groups."""
    group = _pick_group(individual, rng)
    return individual.with_tree(group, mutate(individual.trees[group], pset, rng))


def recombine_individuals(
    first: Individual, second: Individual, pset: PrimitiveSet, rng: np.random.Generator
) -> Individual:
    """Recombine one CPPF of ``first`` (chosen uniformly) with the same group's CPPF of
    ``second``: f_i with f_i, never f_i with f_b, since the groups mean different things."""
    group = _pick_group(first, rng)
    child = recombine(first.trees[group], second.trees[group], pset, rng)
    return first.with_tree(group, child)
