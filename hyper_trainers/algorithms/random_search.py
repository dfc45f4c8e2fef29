"""Random search (``--algo random``): fresh genotypes every generation, the best kept.

The baseline that separates searching from starting well: if a method's best after N
evaluations is no better than the best of N random draws from its own initial distribution, it
did not search, it started well. Random search is composition, not a new algorithm: an
*initializer* (another algorithm's generation 0, with that algorithm's encoding, options and
default population) plus the keep-the-best bookkeeping every algorithm has
(:class:`~hyper_trainers.core.algorithm.Algorithm`). ``tell`` learns nothing, so the draws
of generation g depend only on the run's seed, never on a fitness told.

Initializers (:data:`INITIALIZERS`):

* ``hypergp``: HyperGP's random individuals, one random CPPF per connection group
  (:func:`~hyper_trainers.gp.individual.random_individuals`); options ``max_depth``,
  ``functions``, ``constants``, ``random_constant``, as HyperGP's.
* ``hyperneat``: HyperNEAT's initial CPPNs, inputs and bias linked to one output per group with
  uniform weights (:func:`~hyper_trainers.neat.operators.initial_population`); options
  ``weight_amplitude`` and ``output_amplitude``, as HyperNEAT's.
* ``direct``: a Gaussian N(0, sigma²) over the substrate's weights, decoded as CMA-ES's direct
  encoding; option ``sigma`` (default CMA-ES's ``sigma0``, 0.5).

The draws come one after another from the run's Generator, as the initializer's algorithm draws
its generation 0, so with the same seed and population generation 0 of ``random`` is that
algorithm's generation 0: HyperGP's and HyperNEAT's exactly, CMA-ES's up to the 10⁻⁵-scale
stretch with which ``cma`` breaks the symmetry of its initial covariance.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any, Generic, TypeVar

import numpy as np

from hyper_trainers.algorithms.cmaes import CMAESConfig, default_pop_size
from hyper_trainers.algorithms.hypergp import DEFAULT_POP_SIZE as HYPERGP_POP_SIZE
from hyper_trainers.algorithms.hypergp import HyperGPConfig
from hyper_trainers.algorithms.hyperneat import DEFAULT_POP_SIZE as HYPERNEAT_POP_SIZE
from hyper_trainers.algorithms.hyperneat import HyperNEATConfig, cppn_genomes
from hyper_trainers.core.algorithm import Algorithm
from hyper_trainers.core.encodings import DirectEncoding, Encoding
from hyper_trainers.core.substrate import Substrate, SubstrateSizes
from hyper_trainers.gp.encoding import CPPFEncoding
from hyper_trainers.gp.individual import random_individuals
from hyper_trainers.neat.operators import initial_population

G = TypeVar("G")


@dataclass(frozen=True)
class Initializer(Generic[G]):
    """Draws genotypes as an algorithm's generation 0 does, with that algorithm's encoding.

    Attributes:
        encoding: how the drawn genotypes become networks.
        draw: ``draw(n, rng)``: n genotypes, one after another from ``rng``.
    """

    encoding: Encoding[G]
    draw: Callable[[int, np.random.Generator], list[G]]


@dataclass(frozen=True)
class InitializerEntry:
    """How to configure and build one initializer.

    Attributes:
        options: the :class:`RandomSearchConfig` fields it reads.
        settings: the given options (those not None) → its algorithm's own options, checked by
            that algorithm's options dataclass (defaults included).
        build: ``build(substrate, settings)`` → the initializer.
        pop_size: the population when none is given: its algorithm's default, from the
            substrate's sizes.
    """

    options: tuple[str, ...]
    settings: Callable[..., Any]
    build: Callable[[Substrate, Any], Initializer[Any]]
    pop_size: Callable[[SubstrateSizes], int]


def _groups(substrate: Substrate) -> list[str]:
    groups = [g.name for g in substrate.groups]
    if not groups:
        raise ValueError("the substrate has no connection groups")
    return groups


def _hypergp(substrate: Substrate, settings: HyperGPConfig) -> Initializer[Any]:
    draw = partial(random_individuals, _groups(substrate), settings.primitives())
    return Initializer(CPPFEncoding(), draw)


def _hyperneat(substrate: Substrate, settings: HyperNEATConfig) -> Initializer[Any]:
    spec, encoding = cppn_genomes(substrate, settings)
    return Initializer(encoding, partial(initial_population, spec, settings))


def _sigma(sigma: float = CMAESConfig.sigma0) -> float:
    """The direct initializer's standard deviation; CMA-ES's initial step size by default, so
    that its draws are distributed as CMA-ES's generation 0."""
    if not sigma > 0:
        raise ValueError(f"sigma must be positive, got {sigma}")
    return float(sigma)


def _direct(substrate: Substrate, sigma: float) -> Initializer[Any]:
    n = substrate.n_parameters

    def draw(k: int, rng: np.random.Generator) -> list[np.ndarray]:
        # one (k, n) call, as cma asks its randn: the same stream as CMA-ES's generation 0
        return [sigma * z for z in rng.standard_normal((k, n))]

    return Initializer(DirectEncoding(), draw)


#: initializer name → entry: the ``algorithm.initializer`` choices
INITIALIZERS: dict[str, InitializerEntry] = {
    "hypergp": InitializerEntry(
        ("max_depth", "functions", "constants", "random_constant"),
        HyperGPConfig,
        _hypergp,
        lambda sizes: HYPERGP_POP_SIZE,
    ),
    "hyperneat": InitializerEntry(
        ("weight_amplitude", "output_amplitude"),
        HyperNEATConfig,
        _hyperneat,
        lambda sizes: HYPERNEAT_POP_SIZE,
    ),
    "direct": InitializerEntry(
        ("sigma",),
        _sigma,
        _direct,
        lambda sizes: default_pop_size(sizes.n_parameters),
    ),
}


@dataclass(frozen=True)
class RandomSearchConfig:
    """Options of the ``random`` algorithm.

    Every option but ``initializer`` belongs to one initializer and defaults (None) to its
    algorithm's default; giving an option the chosen initializer does not read is refused, as
    it would do nothing.

    Attributes:
        initializer: what to draw from: ``hypergp``, ``hyperneat`` or ``direct``.
        max_depth: ``hypergp``: most nested function calls per CPPF (HyperGP's 3).
        functions: ``hypergp``: the GP function set (HyperGP's, eq. 1).
        constants: ``hypergp``: fixed constant atoms (HyperGP's −1).
        random_constant: ``hypergp``: (low, high) of the random constant atom ((−5, 5)).
        weight_amplitude: ``hyperneat``: initial CPPN weights are uniform in ± this (3.0).
        output_amplitude: ``hyperneat``: CPPN outputs are scaled by this (1.0).
        sigma: ``direct``: each weight is drawn from N(0, sigma²) (CMA-ES's ``sigma0``, 0.5).
    """

    initializer: str = "hypergp"
    max_depth: int | None = None
    functions: tuple[str, ...] | None = None
    constants: tuple[float, ...] | None = None
    random_constant: tuple[float, float] | None = None
    weight_amplitude: float | None = None
    output_amplitude: float | None = None
    sigma: float | None = None

    def __post_init__(self) -> None:
        entry = INITIALIZERS.get(self.initializer)
        if entry is None:
            raise ValueError(
                f"unknown initializer '{self.initializer}'; choose one of {', '.join(INITIALIZERS)}"
            )
        for name, other in INITIALIZERS.items():
            stray = [k for k in other.options if getattr(self, k) is not None]
            if name != self.initializer and stray:
                raise ValueError(
                    f"{stray[0]} is an option of the {name} initializer, not of "
                    f"{self.initializer} (which reads {', '.join(entry.options)})"
                )
        self.settings()  # checks the values as the initializer's algorithm does

    def settings(self) -> Any:
        """The initializer's algorithm's own options, from the ones given here."""
        entry = INITIALIZERS[self.initializer]
        given = {k: getattr(self, k) for k in entry.options if getattr(self, k) is not None}
        return entry.settings(**given)


class RandomSearch(Algorithm[Any]):
    """``pop_size`` fresh draws from an initializer per generation; the best so far is kept.

    Args:
        initializer: what each generation draws, and the encoding that decodes it.
        pop_size: draws per generation.
        rng: every draw of the run, one after another.
        name: the initializer's name (kept in checkpoints).
        config: the options it was made from.
    """

    Config = RandomSearchConfig
    summary = (
        "random search: fresh draws each generation from an initializer (algorithm.initializer: "
        "hypergp, hyperneat or direct), the best kept (a baseline)"
    )

    def __init__(
        self,
        initializer: Initializer[Any],
        pop_size: int,
        rng: np.random.Generator,
        name: str,
        config: RandomSearchConfig | None = None,
    ) -> None:
        super().__init__()
        if pop_size < 1:
            raise ValueError(f"random search needs a population of at least 1, got {pop_size}")
        self.config = config
        self.initializer = initializer
        self.encoding = initializer.encoding
        self.pop_size = pop_size
        self.name = name
        self._rng = rng

    @classmethod
    def default_pop_size(cls, sizes: SubstrateSizes, options: RandomSearchConfig) -> int:
        """The initializer's algorithm's default population."""
        return INITIALIZERS[options.initializer].pop_size(sizes)

    @classmethod
    def create(
        cls,
        substrate: Substrate,
        options: RandomSearchConfig,
        pop_size: int | None,
        rng: np.random.Generator,
    ) -> RandomSearch:
        entry = INITIALIZERS[options.initializer]
        initializer = entry.build(substrate, options.settings())
        size = pop_size or cls.default_pop_size(substrate.sizes, options)
        return cls(initializer, size, rng, options.initializer, options)

    def _ask(self) -> Sequence[Any]:
        return self.initializer.draw(self.pop_size, self._rng)

    def _tell(self, genotypes: Sequence[Any], fitness: np.ndarray) -> None:
        """Nothing to learn: keeping the best is :class:`Algorithm`'s bookkeeping."""

    def _checkpoint(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        return {"initializer": self.name, "rng": self._rng.bit_generator.state}, {}

    def _restore(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        if data["initializer"] != self.name:
            raise ValueError(
                f"checkpoint drew from initializer '{data['initializer']}', this run from "
                f"'{self.name}'"
            )
        self._rng.bit_generator.state = data["rng"]

    def _state(self) -> dict[str, Any]:
        return {"initializer": self.name, "draws": self.generation * self.pop_size}
