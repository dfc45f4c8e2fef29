"""The one algorithm contract: everything the trainer, the run kinds and the tools call.

``ask()`` returns genotypes; the caller decodes and evaluates them and hands the fitness back
with ``tell(fitness)``. Fitness is always maximised. The public methods do the bookkeeping
(generation counter, ask/tell order, best so far) and call the subclass's ``_ask``/``_tell``.

Before anything is built, :meth:`Algorithm.plan` says what a run will allocate from the
substrate's sizes alone (one memory check covers it); :meth:`Algorithm.fit` gives the substrate
the algorithm runs on and :meth:`Algorithm.create` builds it. A genotype family's search
without an encoding (NEAT's population, GP's) is a :class:`Search`; :class:`SearchAlgorithm`
composes one with an encoding, which is all HyperNEAT, HyperGP, ES-HyperNEAT and NEAT are.
"""

from __future__ import annotations

import contextlib
from abc import ABC, abstractmethod
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Generic, Protocol, TypeVar

import numpy as np

from hyper_trainers.core.encodings import Encoding
from hyper_trainers.core.substrate import Substrate, SubstrateSizes

G = TypeVar("G")


@dataclass(frozen=True)
class Candidate(Generic[G]):
    """A genotype with the fitness it got, the generation it was evaluated in and its index in
    that generation's ``ask()`` (which fixes its episode seeds, so it can be replayed exactly)."""

    genotype: G
    fitness: float
    generation: int
    index: int = 0


@contextlib.contextmanager
def _names_field(field: str) -> Iterator[None]:
    """Turn a failure while restoring (a KeyError, an AttributeError on a value of the wrong
    type, a ValueError) into a ValueError naming the checkpoint field; a RuntimeError (restoring
    an algorithm that is not freshly built: a caller's mistake) passes unchanged."""
    try:
        yield
    except RuntimeError:
        raise
    except Exception as error:
        raise ValueError(
            f"field '{field}' does not fit this run ({type(error).__name__}: {error})"
        ) from None


@dataclass(frozen=True)
class Plan:
    """What a run of an algorithm allocates, known from the substrate's sizes alone.

    Attributes:
        pop_size: the population (the resolved ``algorithm.pop_size``).
        batch: individuals decoded and evaluated per generation (HyperGP's offspring).
        neurons: the most neurons a decoded network has (ES-HyperNEAT's grow to a cap);
            with ``grows``, those of its generation 0.
        grows: its networks gain neurons without a cap (direct NEAT's hidden nodes): the memory
            check counts them as they start.
    """

    pop_size: int
    batch: int
    neurons: int
    grows: bool = False


class Algorithm(ABC, Generic[G]):
    """What the Trainer drives, and what every tool asks of an algorithm.

    A subclass sets :attr:`Config`, :attr:`summary` and :attr:`default_population` (or
    overrides :meth:`default_pop_size`), implements :meth:`create`, ``_ask`` and ``_tell`` (and
    ``_checkpoint``/``_restore`` to resume), and overrides the rest where it differs: ``plan``
    (a batch that is not the population), ``fit`` (a substrate of its own), ``metrics``
    (columns of ``metrics.csv``), ``_state`` (``state.json``).
    ``hyper_trainers.algorithms.ALGORITHMS`` names it.
    """

    #: the options dataclass (the ``algorithm.<option>`` keys), frozen, unknown keys refused
    Config: ClassVar[type[Any]]
    #: one line for ``--help``
    summary: ClassVar[str]
    #: its genotypes place the decoded network's neurons (:meth:`neuron_coords`)
    places_neurons: ClassVar[bool] = False
    #: the population when none is given, where that is a constant
    default_population: ClassVar[int | None] = None

    encoding: Encoding[G]
    #: its options, an instance of :attr:`Config`
    config: Any
    #: genotypes per generation as the algorithm counts them (the resolved ``pop_size``)
    pop_size: int

    @classmethod
    @abstractmethod
    def create(
        cls, substrate: Substrate, options: Any, pop_size: int | None, rng: np.random.Generator
    ) -> Algorithm[G]:
        """The algorithm on ``substrate`` (already :meth:`fit`), every draw from ``rng``;
        ``pop_size`` None means :meth:`default_pop_size`."""

    @classmethod
    def default_pop_size(cls, sizes: SubstrateSizes, options: Any) -> int:
        """The population when none is given: :attr:`default_population` (CMA-ES's grows
        with the substrate's weights)."""
        if cls.default_population is None:
            raise NotImplementedError(f"{cls.__name__} sets no default_population")
        return cls.default_population

    @classmethod
    def plan(cls, sizes: SubstrateSizes, options: Any, pop_size: int | None) -> Plan:
        """What a run allocates (a pure function: nothing is built); by default a batch of
        the population, each network with the substrate's neurons."""
        pop = pop_size or cls.default_pop_size(sizes, options)
        return Plan(pop_size=pop, batch=pop, neurons=sizes.n_neurons)

    @classmethod
    def fit(cls, substrate: Substrate, options: Any) -> Substrate:
        """The substrate the algorithm runs on, from the adapter's (by default, that one)."""
        return substrate

    def metrics(self) -> dict[str, float]:
        """The algorithm's own columns of ``metrics.csv`` for the generation just told."""
        return {}

    def describe(self, genotype: G) -> str | None:
        """A genotype in words (HyperGP's formulas), or None: its encoding's."""
        return self.encoding.describe(genotype)

    def neuron_coords(self, genotype: G, substrate: Substrate) -> np.ndarray | None:
        """Where a decoded network's neurons sit when the genotype places them itself
        (ES-HyperNEAT), else None: the substrate's."""
        return self.encoding.neuron_coords(genotype, substrate)

    def __init__(self) -> None:
        self.generation = 0
        self._asked: Sequence[G] | None = None
        self._best: Candidate[G] | None = None

    def ask(self) -> Sequence[G]:
        """This generation's genotypes (``_ask``); refused twice without a ``tell``."""
        if self._asked is not None:
            raise RuntimeError("ask() called twice without tell()")
        self._asked = list(self._ask())
        return self._asked

    def tell(self, fitness: np.ndarray) -> None:
        """Record the fitness of the last ``ask()``: NaN ranks last, the best so far and the
        generation counter are updated, then ``_tell`` learns from it."""
        if self._asked is None:
            raise RuntimeError("tell() called before ask()")
        fitness = np.asarray(fitness, dtype=np.float64)
        if fitness.shape != (len(self._asked),):
            raise ValueError(f"expected {len(self._asked)} fitness values, got {fitness.shape}")
        # A NaN (a broken episode) ranks last instead of poisoning the search.
        fitness = np.where(np.isnan(fitness), -np.inf, fitness)
        i = int(np.argmax(fitness))
        if self._best is None or fitness[i] > self._best.fitness:
            self._best = Candidate(self._asked[i], float(fitness[i]), self.generation, i)
        asked, self._asked = self._asked, None
        self._tell(asked, fitness)
        self.generation += 1

    @property
    def best(self) -> Candidate[G] | None:
        """The best genotype evaluated so far."""
        return self._best

    def state(self) -> dict[str, Any]:
        """JSON-able state (generation, best so far and the algorithm's own)."""
        best = self._best
        return {
            "generation": self.generation,
            "best_fitness": None if best is None else best.fitness,
            "best_genotype": None if best is None else self.encoding.to_json(best.genotype),
            **self._state(),
        }

    def checkpoint(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """Everything a run needs to continue exactly: JSON-able data and named arrays.

        Called between generations (after ``tell``). The run folder writes the dict to JSON and
        the arrays to ``.npz``; nothing is pickled. RNG states go in the dict
        (``rng.bit_generator.state`` is JSON-able). The best-so-far candidate is saved here, by
        the encoding's ``to_json``; subclasses save the rest in ``_checkpoint``.
        """
        if self._asked is not None:
            raise RuntimeError("checkpoint() between ask() and tell()")
        data, arrays = self._checkpoint()
        best = self._best
        return {
            "generation": self.generation,
            "best": None
            if best is None
            else {
                "fitness": best.fitness,
                "generation": best.generation,
                "index": best.index,
                "genotype": self.encoding.to_json(best.genotype),
            },
            "algorithm": data,
        }, arrays

    def restore(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`checkpoint`'s output, on an algorithm freshly built the same way
        (same config and seed: some algorithms replay their history from the initial state)."""
        self.generation = int(data["generation"])
        self._asked = None
        best = data.get("best")
        with _names_field("algorithm.best"):  # a checkpoint is untrusted: name what failed
            self._best = (
                None
                if best is None
                else Candidate(
                    self.genotype_from_json(best["genotype"]),
                    float(best["fitness"]),
                    int(best["generation"]),
                    int(best.get("index", 0)),
                )
            )
        with _names_field("algorithm.algorithm"):
            self._restore(data["algorithm"], arrays)

    def genotype_from_json(self, data: Any) -> G:
        """Inverse of ``encoding.to_json``."""
        return self.encoding.from_json(data)

    def _checkpoint(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        raise NotImplementedError(f"{type(self).__name__} cannot checkpoint yet")

    def _restore(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        raise NotImplementedError(f"{type(self).__name__} cannot restore yet")

    @abstractmethod
    def _ask(self) -> Sequence[G]: ...

    @abstractmethod
    def _tell(self, genotypes: Sequence[G], fitness: np.ndarray) -> None: ...

    def _state(self) -> dict[str, Any]:
        return {}


class Search(Protocol[G]):
    """A genotype family's search without an encoding (NEAT's population, GP's): the part of
    an algorithm that proposes genotypes and learns from their fitness."""

    def ask(self) -> Sequence[G]:
        """This generation's genotypes."""
        ...

    def tell(self, genotypes: Sequence[G], fitness: np.ndarray) -> None:
        """Their fitness (NaN already ranked last as -inf)."""
        ...

    def metrics(self) -> dict[str, float]: ...

    def state(self) -> dict[str, Any]: ...

    def checkpoint(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]: ...

    def restore(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None: ...


class SearchAlgorithm(Algorithm[G]):
    """A :class:`Search` composed with an encoding: the search proposes and learns, the
    encoding decodes. HyperNEAT is NEAT's population with the CPPN encoding on the substrate,
    HyperGP GP's population with the CPPF encoding on the same substrate.

    Args:
        search: the genotype family's search.
        encoding: how its genotypes become networks.
        config: the options.
        pop_size: the population the search keeps.
    """

    def __init__(
        self, search: Search[G], encoding: Encoding[G], config: Any, pop_size: int
    ) -> None:
        super().__init__()
        self.search = search
        self.encoding = encoding
        self.config = config
        self.pop_size = pop_size

    def _ask(self) -> Sequence[G]:
        return self.search.ask()

    def _tell(self, genotypes: Sequence[G], fitness: np.ndarray) -> None:
        self.search.tell(genotypes, fitness)

    def metrics(self) -> dict[str, float]:
        return self.search.metrics()

    def _state(self) -> dict[str, Any]:
        return self.search.state()

    def _checkpoint(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        return self.search.checkpoint()

    def _restore(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        self.search.restore(data, arrays)
