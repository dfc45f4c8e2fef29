"""Algorithms by name: the CLI's ``--algo`` choices and the tests' parametrisation.

An entry pairs the algorithm's options dataclass with a factory
``create(substrate, options, pop_size, rng) -> Algorithm`` (``pop_size`` None means the
algorithm's default). HyperNEAT and HyperGP register here with their own genotypes and an
indirect encoding; random search draws from theirs (or CMA-ES's direct encoding's) generation
0; the substrate, network, evaluators and Trainer stay as they are.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from hyper_trainers.algorithms.cmaes import CMAES, CMAESConfig
from hyper_trainers.algorithms.eshyperneat import ESHyperNEAT, ESHyperNEATConfig
from hyper_trainers.algorithms.hypergp import HyperGP, HyperGPConfig
from hyper_trainers.algorithms.hyperneat import HyperNEAT, HyperNEATConfig
from hyper_trainers.algorithms.neat import NEAT
from hyper_trainers.algorithms.random_search import RandomSearch, RandomSearchConfig
from hyper_trainers.core.algorithm import Algorithm, AlgorithmBase, Candidate
from hyper_trainers.core.substrate import Substrate
from hyper_trainers.neat.config import NEATConfig

if TYPE_CHECKING:
    from _typeshed import DataclassInstance


@dataclass(frozen=True)
class AlgorithmEntry:
    """How to configure and build one algorithm."""

    config: type[DataclassInstance]
    create: Callable[[Substrate, Any, int | None, np.random.Generator], Algorithm[Any]]
    summary: str
    #: individuals decoded per generation, ``batch(substrate, options, pop_size)``: what the
    #: memory check sizes the decoded networks by, before ``create`` allocates anything
    batch: Callable[[Substrate, Any, int | None], int]
    #: the substrate the algorithm runs on, ``fit(adapter's substrate, options)``; None: as is
    fit: Callable[[Substrate, Any], Substrate] | None = None
    #: the most neurons a decoded network has, ``neurons(substrate, options)``, for the memory
    #: check; None: the substrate's (algorithms whose networks grow count their cap here)
    neurons: Callable[[Substrate, Any], int] | None = None


ALGORITHMS: dict[str, AlgorithmEntry] = {
    "cmaes": AlgorithmEntry(
        CMAESConfig,
        CMAES.create,
        "CMA-ES on the substrate's weights (direct encoding)",
        CMAES.batch,
    ),
    "eshyperneat": AlgorithmEntry(
        ESHyperNEATConfig,
        ESHyperNEAT.create,
        "ES-HyperNEAT: NEAT-evolved CPPNs that also place the hidden neurons",
        ESHyperNEAT.batch,
        ESHyperNEAT.fit,
        ESHyperNEAT.neurons,
    ),
    "hypergp": AlgorithmEntry(
        HyperGPConfig,
        HyperGP.create,
        "HyperGP: GP-evolved CPPFs on the substrate (the paper's)",
        HyperGP.batch,
    ),
    "hyperneat": AlgorithmEntry(
        HyperNEATConfig,
        HyperNEAT.create,
        "HyperNEAT: NEAT-evolved CPPNs on the substrate (§3.4)",
        HyperNEAT.batch,
    ),
    "neat": AlgorithmEntry(
        NEATConfig,
        NEAT.create,
        "NEAT: the evolved genome is the controller (direct encoding)",
        NEAT.batch,
    ),
    "random": AlgorithmEntry(
        RandomSearchConfig,
        RandomSearch.create,
        "random search: fresh draws each generation from an initializer (algorithm.initializer: "
        "hypergp, hyperneat or direct), the best kept (a baseline)",
        RandomSearch.batch,
    ),
}


def get_algorithm(name: str) -> AlgorithmEntry:
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise ValueError(
            f"unknown algorithm '{name}'; choose one of {', '.join(ALGORITHMS)}"
        ) from None


__all__ = [
    "ALGORITHMS",
    "Algorithm",
    "AlgorithmBase",
    "AlgorithmEntry",
    "CMAES",
    "CMAESConfig",
    "Candidate",
    "RandomSearch",
    "RandomSearchConfig",
    "get_algorithm",
]
