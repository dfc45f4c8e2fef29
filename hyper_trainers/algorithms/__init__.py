"""Algorithms by name: the CLI's ``--algo`` choices and the tests' parametrisation.

A plain name → class mapping: each class is an :class:`~hyper_trainers.core.algorithm.Algorithm`
and declares everything the system asks of it (its ``Config``, ``summary``, ``plan``, ``fit``,
``create``, ``metrics``, ...). A new algorithm is one module and one line here.
"""

from __future__ import annotations

from typing import Any

from hyper_trainers.algorithms.cmaes import CMAES, CMAESConfig
from hyper_trainers.algorithms.eshyperneat import ESHyperNEAT, ESHyperNEATConfig
from hyper_trainers.algorithms.hypergp import HyperGP, HyperGPConfig
from hyper_trainers.algorithms.hyperneat import HyperNEAT, HyperNEATConfig
from hyper_trainers.algorithms.neat import NEAT
from hyper_trainers.algorithms.random_search import RandomSearch, RandomSearchConfig
from hyper_trainers.core.algorithm import Algorithm, Candidate, Plan, SearchAlgorithm
from hyper_trainers.neat.config import NEATConfig

#: ``--algo`` name → algorithm class
ALGORITHMS: dict[str, type[Algorithm[Any]]] = {
    "cmaes": CMAES,
    "eshyperneat": ESHyperNEAT,
    "hypergp": HyperGP,
    "hyperneat": HyperNEAT,
    "neat": NEAT,
    "random": RandomSearch,
}


def get_algorithm(name: str) -> type[Algorithm[Any]]:
    """The algorithm registered as ``name``; ValueError naming the choices."""
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise ValueError(
            f"unknown algorithm '{name}'; choose one of {', '.join(ALGORITHMS)}"
        ) from None


__all__ = [
    "ALGORITHMS",
    "CMAES",
    "Algorithm",
    "CMAESConfig",
    "Candidate",
    "ESHyperNEAT",
    "ESHyperNEATConfig",
    "HyperGP",
    "HyperGPConfig",
    "HyperNEAT",
    "HyperNEATConfig",
    "NEAT",
    "NEATConfig",
    "Plan",
    "RandomSearch",
    "RandomSearchConfig",
    "SearchAlgorithm",
    "get_algorithm",
]
