"""The Algorithm protocol and the bookkeeping every algorithm shares.

``ask()`` returns genotypes; the caller decodes and evaluates them and hands the fitness back
with ``tell(fitness)``. Fitness is always maximised. The public methods do the bookkeeping
(generation counter, ask/tell order, best so far) and call the subclass's ``_ask``/``_tell``.
"""

from __future__ import annotations

import contextlib
from abc import ABC, abstractmethod
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar

import numpy as np

from hyper_trainers.core.encodings import Encoding

G = TypeVar("G")


@dataclass(frozen=True)
class Candidate(Generic[G]):
    """A genotype with the fitness it got, the generation it was evaluated in and its index in
    that generation's ``ask()`` (which fixes its episode seeds, so it can be replayed exactly)."""

    genotype: G
    fitness: float
    generation: int
    index: int = 0


class Algorithm(Protocol[G]):
    """What the Trainer drives."""

    # read-only, so that an algorithm may declare a narrower encoding (ES-HyperNEAT's)
    @property
    def encoding(self) -> Encoding[G]: ...

    generation: int

    def ask(self) -> Sequence[G]:
        """This generation's genotypes, to be decoded and evaluated."""
        ...

    def tell(self, fitness: np.ndarray) -> None:
        """The fitness of the genotypes of the last ``ask()``, in their order (maximised)."""
        ...

    @property
    def best(self) -> Candidate[G] | None: ...

    def state(self) -> dict[str, Any]:
        """A JSON-able summary for ``state.json``."""
        ...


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


class AlgorithmBase(ABC, Generic[G]):
    """Shared ask/tell bookkeeping; subclasses implement ``_ask``, ``_tell`` and ``_state``."""

    encoding: Encoding[G]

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
        """Inverse of ``encoding.to_json``: the encoding's ``from_json`` (override without one)."""
        from_json = getattr(self.encoding, "from_json", None)
        if from_json is None:
            raise NotImplementedError(f"{type(self).__name__}'s encoding has no from_json")
        return from_json(data)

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
