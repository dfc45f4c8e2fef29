"""Genetic programming for HyperGP: functions, expression trees, operators, individuals, the
plus-selection search (:mod:`.population`, options :mod:`.config`) and the CPPF encoding.
HyperGP itself (:mod:`hyper_trainers.algorithms.hypergp`) composes the search and the encoding.

Formulas (trees as simplified sympy expressions, text and LaTeX) are
:mod:`hyper_trainers.gp.symbolic`, not imported here: it loads sympy, which only printing needs."""

from hyper_trainers.gp.encoding import CPPFEncoding
from hyper_trainers.gp.functions import FUNCTIONS, LIMIT, Function, sanitize
from hyper_trainers.gp.individual import (
    Individual,
    mutate_individual,
    random_individual,
    random_individuals,
    recombine_individuals,
)
from hyper_trainers.gp.operators import PrimitiveSet, mutate, random_tree, recombine
from hyper_trainers.gp.tree import (
    Call,
    Const,
    Tree,
    Var,
    evaluate,
    from_json,
    to_json,
    walk,
)

__all__ = [
    "FUNCTIONS",
    "LIMIT",
    "CPPFEncoding",
    "Call",
    "Const",
    "Function",
    "Individual",
    "PrimitiveSet",
    "Tree",
    "Var",
    "evaluate",
    "from_json",
    "mutate",
    "mutate_individual",
    "random_individual",
    "random_individuals",
    "random_tree",
    "recombine",
    "recombine_individuals",
    "sanitize",
    "to_json",
    "walk",
]
