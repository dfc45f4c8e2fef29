"""Novelty search's measure, its archive, and the objectives built from them.

Novelty (Lehman & Stanley) is the mean distance from an individual's behaviour descriptor to its
k nearest neighbours among the rest of the population and an archive of past behaviours. The
distances are taken in descriptor space scaled by the declared ranges to ``[0, 1]`` per
dimension, so that a descriptor measured in pixels does not drown one measured as a fraction:
each dimension weighs by the share of its range an individual moves, not by its unit.

Everything here is pure numpy on arrays (no genotypes, no algorithm): the algorithms compute
descriptors, call :func:`novelty` and :class:`NoveltyArchive`, and select as they always do on
the scalar that an objective below makes of fitness and novelty. See
``docs/quality_diversity_archives.md``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from hyper_trainers.core.typed_config import ConfigError

#: floats of one chunk of the population × (population + archive) × descriptor differences:
#: 2²² float64 values are 32 MiB, whatever the population and archive sizes
CHUNK_FLOATS = 1 << 22
#: most archived behaviours (a bound on memory and on each generation's distance work)
MAX_CAPACITY = 1_000_000


def ranges_array(ranges: Any, dim: int | None = None) -> np.ndarray:
    """``ranges`` as a ``(D, 2)`` float array of finite ``(low, high)`` with ``low < high``."""
    array = np.asarray(ranges, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 2 or array.shape[0] < 1:
        raise ValueError(f"ranges must be a list of (low, high) pairs, got shape {array.shape}")
    if dim is not None and array.shape[0] != dim:
        raise ValueError(f"ranges has {array.shape[0]} dimensions, the descriptors have {dim}")
    if not np.all(np.isfinite(array)) or np.any(array[:, 0] >= array[:, 1]):
        raise ValueError(f"each range must be finite with low < high, got {array.tolist()}")
    return array


def descriptor_array(values: Any, dim: int, name: str = "descriptors") -> np.ndarray:
    """``values`` as a finite ``(N, dim)`` float array (a clear ValueError otherwise)."""
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != dim:
        raise ValueError(f"{name} must have shape (N, {dim}), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite (a NaN or infinite descriptor cannot be placed)")
    return array


def scaled(descriptors: np.ndarray, ranges: np.ndarray) -> np.ndarray:
    """Descriptors mapped by their ranges onto the unit cube (values outside stay outside)."""
    return (descriptors - ranges[:, 0]) / (ranges[:, 1] - ranges[:, 0])


def _row_chunks(rows: int, columns: int, dim: int) -> Iterator[slice]:
    step = max(1, CHUNK_FLOATS // max(1, columns * dim))
    for start in range(0, rows, step):
        yield slice(start, min(rows, start + step))


def distance_rows(
    descriptors: Any, archive: Any, k: int, ranges: Any
) -> tuple[int, int, Iterator[tuple[slice, np.ndarray]]]:
    """(rows, neighbours per row, chunks): each chunk's slice of the population and its
    distances to every row of the population followed by the archive, with its own distance
    set to infinity. Checks every argument before anything is computed."""
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise ValueError(f"k must be a positive integer, got {k!r}")
    bounds = ranges_array(ranges)
    population = scaled(descriptor_array(descriptors, len(bounds)), bounds)
    others = np.concatenate(
        [population, scaled(descriptor_array(archive, len(bounds), "archive"), bounds)]
    )
    rows, columns = len(population), len(others)

    def chunks() -> Iterator[tuple[slice, np.ndarray]]:
        for chunk in _row_chunks(rows, columns, len(bounds)):
            gap = np.sqrt(np.sum((population[chunk, None, :] - others[None, :, :]) ** 2, axis=2))
            own = np.arange(chunk.start, chunk.stop)
            gap[own - chunk.start, own] = np.inf  # not its own neighbour
            yield chunk, gap

    return rows, max(0, min(int(k), columns - 1)), chunks()


def nearest(descriptors: Any, archive: Any, k: int, ranges: Any) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` nearest neighbours of each individual among the others and the archive.

    Args:
        descriptors: ``(P, D)`` the population's behaviour descriptors.
        archive: ``(A, D)`` the archived descriptors (``A`` may be 0).
        k: neighbours wanted; fewer when the population and archive hold fewer than ``k``
            others.
        ranges: ``(D, 2)`` the declared ``(low, high)`` of each dimension (distances are taken
            with each dimension scaled to its range).

    Returns:
        ``(distances, neighbours)``, both ``(P, min(k, P - 1 + A))``: Euclidean distances, nearest
        first, and each neighbour's row in the population followed by the archive (population rows
        ``0..P-1``, archive rows from ``P``). An individual is never its own neighbour; a tie in
        distance goes to the lower row, so the neighbours are a function of the inputs alone.
        Memory is bounded: the distances are computed a chunk of rows at a time.
    """
    rows, width, chunks = distance_rows(descriptors, archive, k, ranges)
    distances = np.empty((rows, width))
    neighbours = np.empty((rows, width), dtype=np.int64)
    if width == 0:
        return distances, neighbours
    for chunk, gap in chunks:
        order = np.argsort(gap, axis=1, kind="stable")[:, :width]
        neighbours[chunk] = order
        distances[chunk] = np.take_along_axis(gap, order, axis=1)
    return distances, neighbours


def novelty(descriptors: Any, archive: Any, k: int, ranges: Any) -> np.ndarray:
    """Each individual's novelty: the mean distance to its :func:`nearest` ``k`` neighbours.

    ``(P,)`` floats. With fewer than ``k`` others all of them count; an individual with no
    other at all (a population of one, an empty archive) has novelty 0, not infinity, so that a
    weighted objective stays finite. Only the distances matter here, not which neighbour is
    which, so a partial sort (linear time a row) finds them.
    """
    rows, width, chunks = distance_rows(descriptors, archive, k, ranges)
    scores = np.zeros(rows)
    if width == 0:
        return scores
    for chunk, gap in chunks:
        scores[chunk] = np.partition(gap, width - 1, axis=1)[:, :width].mean(axis=1)
    return scores


def fitness_order(fitness: Any) -> np.ndarray:
    """Fitness as floats with NaN (a failed evaluation) as −∞: it beats nothing, loses to all."""
    values = np.asarray(fitness, dtype=np.float64)
    if values.ndim != 1:
        raise ValueError(f"fitness must be one-dimensional, got shape {values.shape}")
    return np.where(np.isnan(values), -np.inf, values)


def local_competition(
    descriptors: Any,
    fitness: Any,
    archive: Any,
    archive_fitness: Any,
    k: int,
    ranges: Any,
) -> np.ndarray:
    """NSLC's local competition score (Lehman & Stanley 2011, GECCO): of each individual's ``k``
    nearest neighbours in behaviour space (population and archive, as :func:`nearest`), how many
    it beats on fitness, strictly (a tie beats no one; NaN fitness beats no one and is beaten by
    any number). ``(P,)`` integers in ``[0, k]``."""
    population = fitness_order(fitness)
    stored = fitness_order(archive_fitness)
    if len(population) != len(np.asarray(descriptors)):
        raise ValueError("fitness must hold one value per descriptor row")
    if len(stored) != len(np.asarray(archive)):
        raise ValueError("archive_fitness must hold one value per archive row")
    _, neighbours = nearest(descriptors, archive, k, ranges)
    every = np.concatenate([population, stored])
    return np.sum(population[:, None] > every[neighbours], axis=1).astype(np.int64)


def min_max(values: np.ndarray) -> np.ndarray:
    """``values`` scaled onto ``[0, 1]`` over the population; −∞ (NaN fitness) maps to 0 and a
    constant population to all 0, so the result is always finite."""
    finite = np.isfinite(values)
    if not np.any(finite):
        return np.zeros(len(values))
    low, high = values[finite].min(), values[finite].max()
    out = np.zeros(len(values))
    if high > low:
        out[finite] = (values[finite] - low) / (high - low)
    return out


def novelty_objective(fitness: np.ndarray, novelty: np.ndarray, weight: float) -> np.ndarray:
    """Pure novelty search: the objective is the novelty and fitness is not looked at."""
    del fitness, weight
    return np.asarray(novelty, dtype=np.float64).copy()


def weighted_objective(fitness: np.ndarray, novelty: np.ndarray, weight: float) -> np.ndarray:
    """``(1 − weight) · fitness + weight · novelty``, both min-max scaled over the population
    first (Cuccu & Gomez 2011's linear blend): fitness and novelty have unrelated units, so
    without the scaling the weight would mean nothing."""
    if not 0.0 <= weight <= 1.0:
        raise ValueError(f"the novelty weight must be in [0, 1], got {weight!r}")
    scores = np.asarray(novelty, dtype=np.float64)
    return (1.0 - weight) * min_max(fitness_order(fitness)) + weight * min_max(scores)


#: the objectives an algorithm's ``objective`` names: (fitness, novelty, weight) → the scalar
#: it selects on. NSLC's pair (novelty, :func:`local_competition`) is two objectives, not one.
OBJECTIVES: dict[str, Callable[[np.ndarray, np.ndarray, float], np.ndarray]] = {
    "novelty": novelty_objective,
    "fitness+novelty": weighted_objective,
}


@dataclass(frozen=True)
class NoveltyConfig:
    """How novelty is measured and how the archive grows.

    The defaults are Lehman & Stanley's (2011, maze navigation) where they gave one: ``k`` = 15,
    the threshold lowered by 5 % after a window with nothing added and raised by 20 % after a
    window with more than four added, the window being 2 500 evaluations, i.e. 10 generations of
    their 250 individuals. The initial threshold is ours: it is in scaled descriptor units (each
    dimension's range has length 1), so a tenth of a range by default.
    """

    k: int = 15
    addition: Literal["threshold", "random"] = "threshold"
    threshold: float = 0.1  # initial novelty threshold, in scaled (unit-range) descriptor units
    threshold_floor: float = 1e-6  # lowering never goes below this
    lower_factor: float = 0.95
    raise_factor: float = 1.2
    raise_above: int = 4  # more than this many added in a window raises the threshold
    window: int = 10  # generations per threshold adjustment
    probability: float = 0.02  # per individual, with addition="random"
    capacity: int = 10_000  # the oldest archived behaviour leaves once it is full

    def __post_init__(self) -> None:
        checks = {
            "k": self.k >= 1,
            "threshold": self.threshold > 0,
            "threshold_floor": 0 < self.threshold_floor <= self.threshold,
            "lower_factor": 0 < self.lower_factor < 1,
            "raise_factor": self.raise_factor > 1,
            "raise_above": self.raise_above >= 0,
            "window": self.window >= 1,
            "probability": 0 <= self.probability <= 1,
            "capacity": 1 <= self.capacity <= MAX_CAPACITY,
        }
        for key, ok in checks.items():
            if not ok:
                raise ConfigError(f"novelty.{key}={getattr(self, key)!r} is out of range")
        if self.addition not in ("threshold", "random"):
            raise ConfigError(
                f"novelty.addition must be threshold or random, got {self.addition!r}"
            )


class NoveltyArchive:
    """Past behaviours (descriptor and fitness) that novelty is measured against.

    Grows by Lehman & Stanley's dynamic threshold (an individual whose novelty exceeds the
    current threshold joins; the threshold adapts once per window of generations, see
    :class:`NoveltyConfig`) or at random (each individual joins with ``probability``, drawn from
    the caller's seeded Generator). Bounded by ``capacity``: the oldest entries leave first.
    """

    def __init__(self, config: NoveltyConfig, dim: int) -> None:
        if not isinstance(config, NoveltyConfig):
            raise TypeError(f"config must be a NoveltyConfig, got {type(config).__name__}")
        if isinstance(dim, bool) or not isinstance(dim, (int, np.integer)) or dim < 1:
            raise ValueError(f"dim must be a positive integer, got {dim!r}")
        self.config = config
        self.dim = int(dim)
        self.descriptors = np.empty((0, self.dim))
        self.fitness = np.empty(0)
        self.threshold = config.threshold
        self.window_generations = 0  # generations counted in the current window
        self.window_added = 0  # behaviours added in the current window

    def __len__(self) -> int:
        return len(self.descriptors)

    def update(
        self, descriptors: Any, fitness: Any, novelty: Any, rng: np.random.Generator
    ) -> np.ndarray:
        """Consider one generation for the archive; returns the boolean mask of those added.

        ``novelty`` is the population's novelty as measured against the archive before this call
        (so the order of the population does not matter). ``rng`` is drawn from only with
        ``addition="random"`` (one uniform per individual).
        """
        rows = descriptor_array(descriptors, self.dim)
        values = np.asarray(fitness, dtype=np.float64)
        scores = np.asarray(novelty, dtype=np.float64)
        if values.shape != (len(rows),) or scores.shape != (len(rows),):
            raise ValueError("fitness and novelty must hold one value per descriptor row")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")
        if self.config.addition == "random":
            added = rng.random(len(rows)) < self.config.probability
        else:
            added = scores > self.threshold
            self._adapt(int(added.sum()))
        keep = self.config.capacity
        self.descriptors = np.concatenate([self.descriptors, rows[added]])[-keep:]
        self.fitness = np.concatenate([self.fitness, values[added]])[-keep:]
        return added

    def _adapt(self, added: int) -> None:
        self.window_generations += 1
        self.window_added += added
        if self.window_generations < self.config.window:
            return
        if self.window_added == 0:
            lowered = self.threshold * self.config.lower_factor
            self.threshold = max(lowered, self.config.threshold_floor)
        elif self.window_added > self.config.raise_above:
            self.threshold *= self.config.raise_factor
        self.window_generations = 0
        self.window_added = 0

    def to_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """(JSON-able counters and config, arrays for the .npz) for an exact resume."""
        state = {
            "config": dataclasses.asdict(self.config),
            "dim": self.dim,
            "threshold": self.threshold,
            "window_generations": self.window_generations,
            "window_added": self.window_added,
        }
        return state, {"descriptors": self.descriptors.copy(), "fitness": self.fitness.copy()}

    @classmethod
    def from_state(cls, state: dict[str, Any], arrays: dict[str, np.ndarray]) -> NoveltyArchive:
        """The archive :meth:`to_state` saved (checked: a damaged checkpoint fails clearly)."""
        try:
            archive = cls(NoveltyConfig(**state["config"]), int(state["dim"]))
            threshold = float(state["threshold"])
            generations, added = int(state["window_generations"]), int(state["window_added"])
            rows = descriptor_array(arrays["descriptors"], archive.dim, "archive descriptors")
            values = np.asarray(arrays["fitness"], dtype=np.float64)
        except (KeyError, TypeError) as error:
            raise ValueError(f"novelty archive state is incomplete or malformed: {error}") from None
        if values.shape != (len(rows),) or len(rows) > archive.config.capacity:
            raise ValueError("novelty archive state: descriptors and fitness do not match")
        if not (threshold > 0 and 0 <= generations < archive.config.window and added >= 0):
            raise ValueError("novelty archive state: threshold or window counters out of range")
        archive.descriptors, archive.fitness = rows, values
        archive.threshold, archive.window_generations, archive.window_added = (
            threshold,
            generations,
            added,
        )
        return archive
