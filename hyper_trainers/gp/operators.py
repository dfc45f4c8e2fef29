"""The GP operators of §2.1: random expression generator, mutation and recombination.

All three keep the depth bound: a tree never has more than ``max_depth`` nested function calls.
Every draw comes from the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hyper_trainers.gp.functions import FUNCTIONS, get_function
from hyper_trainers.gp.tree import Call, Const, Path, Tree, Var, replace, walk


@dataclass(frozen=True)
class PrimitiveSet:
    """What trees are made of, and how deep they may be (§3.3).

    Attributes:
        functions: names from :data:`~hyper_trainers.gp.functions.FUNCTIONS` (eq. 1 by default).
        n_variables: CPPF inputs x1…xk (4: the substrate's x1, y1, x2, y2).
        constants: fixed constant atoms (the paper's −1).
        random_constant: (low, high) of the RandomReal atom, drawn once when the atom is created;
            None leaves it out.
        max_depth: the most nested function calls a tree may have (3 in the paper).
    """

    functions: tuple[str, ...] = tuple(FUNCTIONS)
    n_variables: int = 4
    constants: tuple[float, ...] = (-1.0,)
    random_constant: tuple[float, float] | None = (-5.0, 5.0)
    max_depth: int = 3

    def __post_init__(self) -> None:
        if not self.functions:
            raise ValueError("the function set must not be empty")
        for name in self.functions:
            get_function(name)
        if len(set(self.functions)) != len(self.functions):
            raise ValueError(f"functions listed twice: {list(self.functions)}")
        if self.n_variables < 0 or self.max_depth < 1:
            raise ValueError("n_variables must be >= 0 and max_depth >= 1")
        if self.random_constant is not None:
            low, high = self.random_constant
            if not (np.isfinite(low) and np.isfinite(high) and low < high):
                raise ValueError(f"random_constant must be a finite (low, high), got {low, high}")
        if self.n_atoms == 0:
            raise ValueError("no atoms: give variables, constants or a random constant")

    @property
    def n_atoms(self) -> int:
        return self.n_variables + len(self.constants) + (self.random_constant is not None)

    def atom(self, rng: np.random.Generator) -> Tree:
        """A uniformly chosen atom: x1…xk, a fixed constant, or a fresh random constant."""
        k = int(rng.integers(self.n_atoms))
        if k < self.n_variables:
            return Var(k)
        k -= self.n_variables
        if k < len(self.constants):
            return Const(float(self.constants[k]))
        assert self.random_constant is not None
        return Const(float(rng.uniform(*self.random_constant)))

    def call(self, rng: np.random.Generator, depth: int) -> Call:
        """A uniformly chosen function whose arguments are :meth:`grow` trees of ``depth - 1``."""
        name = self.functions[int(rng.integers(len(self.functions)))]
        arity = get_function(name).arity
        return Call(name, tuple(self.grow(rng, depth - 1) for _ in range(arity)))

    def grow(self, rng: np.random.Generator, depth: int) -> Tree:
        """The generator's recursive step: functions and atoms alike are drawn uniformly from
        their joint list, atoms only once no depth is left."""
        if depth <= 0:
            return self.atom(rng)
        k = int(rng.integers(len(self.functions) + self.n_atoms))
        return self.call(rng, depth) if k < len(self.functions) else self.atom(rng)


def random_tree(pset: PrimitiveSet, rng: np.random.Generator, depth: int | None = None) -> Tree:
    """The random expression generator: the root is a random function, then functions or atoms
    recursively, the depth decremented at each level. ``depth`` defaults to the bound; with
    depth 0 the expression is a single atom."""
    depth = pset.max_depth if depth is None else depth
    return pset.call(rng, depth) if depth >= 1 else pset.atom(rng)


def _random_position(tree: Tree, rng: np.random.Generator) -> Path:
    """A uniformly chosen subexpression's path (every node equally likely, the root included)."""
    positions = [path for path, _ in walk(tree)]
    return positions[int(rng.integers(len(positions)))]


def mutate(tree: Tree, pset: PrimitiveSet, rng: np.random.Generator) -> Tree:
    """Replace a uniformly chosen subexpression (at level l) by a random expression from the
    generator with depth ``max_depth - l``, so the result keeps the bound.

    Like the generator, the replacement is rooted in a function whenever depth is left, so
    mutation tends to grow trees towards the bound (the paper's "quite complex functions").
    """
    path = _random_position(tree, rng)
    room = max(pset.max_depth - len(path), 0)
    return replace(tree, path, random_tree(pset, rng, room))


def recombine(first: Tree, second: Tree, pset: PrimitiveSet, rng: np.random.Generator) -> Tree:
    """Replace a uniformly chosen subexpression of ``first`` (at level l) by a uniformly chosen
    subexpression of ``second`` that fits, i.e. has depth ≤ ``max_depth - l``.

    One of ``second``'s atoms always fits, so the choice never fails.
    """
    path = _random_position(first, rng)
    room = pset.max_depth - len(path)
    donors: Sequence[Tree] = [t for _, t in walk(second) if t.depth <= room]
    if not donors:  # only if ``first`` already broke the bound below this level
        donors = [t for _, t in walk(second) if t.depth == 0]
    return replace(first, path, donors[int(rng.integers(len(donors)))])
