"""MAP-Elites' archive: one elite per cell of the behaviour-descriptor space.

The archive holds, for each occupied cell, the elite's fitness, its descriptor and an integer id
into a genotype store that the caller owns, so any genotype (a CPPN, a GP tree, a weight vector)
can be an elite without the archive knowing its type: the archive holds ids, the algorithm holds
genotypes. The cells come from a tessellation: :class:`Grid` (uniform cells per dimension, as
Mouret & Clune 2015) or :class:`CVT` (centroidal Voronoi cells, Vassiliades et al. 2018).

Insertion follows pyribs's ``GridArchive.add`` and ``CVTArchive.add`` (ribs 0.12) with their
default settings, and a test holds ours to theirs, elite for elite, for the same batches
(tests/hyper_trainers/core/test_elite_archive.py::test_same_elites_as_pyribs): a candidate
replaces a cell's elite only with strictly greater fitness; among several candidates for one cell
in one batch the greatest wins, the first in the batch on a tie; each candidate's status is
judged against the archive as it was before the batch. See ``docs/quality_diversity_archives.md``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import numpy as np
from scipy.spatial import KDTree

from hyper_trainers.core.novelty import descriptor_array, ranges_array

#: most cells of an archive (each costs (D + 3) × 8 bytes: a 1000 × 1000 grid in 2-D is 40 MB)
MAX_CELLS = 10_000_000
#: most uniform samples a CVT's k-means reads (each costs D × 8 bytes, and a query per iteration)
MAX_CVT_SAMPLES = 10_000_000
#: pyribs's default: added before the division so that a descriptor a rounding error below a
#: cell's lower boundary still lands in that cell
EPSILON = 1e-6

NOT_ADDED, IMPROVED, NEW = 0, 1, 2  #: add's statuses, pyribs's AddStatus values


def positive_int(value: Any, name: str) -> int:
    """``value`` as an int ≥ 1 (bools and floats refused: a count is never 2.5)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


class Tessellation(Protocol):
    """How descriptors map to cells: a count, the map, and a state to rebuild it from."""

    kind: str
    ranges: np.ndarray
    cells: int

    def index_of(self, descriptors: np.ndarray) -> np.ndarray: ...

    def to_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]: ...


class Grid:
    """Uniform cells: ``dims[i]`` equal intervals over ``ranges[i]``, cells numbered row-major.

    A descriptor outside its range is clipped into the first or last cell, and one equal to a
    range's upper bound is in the last cell (the ranges are closed), as in pyribs.
    """

    kind = "grid"

    def __init__(self, ranges: Any, dims: Any, epsilon: float = EPSILON) -> None:
        self.ranges = ranges_array(ranges)
        counts = [positive_int(d, "cells per dimension") for d in np.atleast_1d(dims).tolist()]
        if len(counts) != len(self.ranges):
            raise ValueError(f"{len(counts)} cell counts for {len(self.ranges)} ranges")
        self.cells = int(np.prod(np.array(counts, dtype=np.float64)))
        if self.cells > MAX_CELLS:
            raise ValueError(f"{self.cells} cells is above the limit of {MAX_CELLS}")
        self.dims = np.array(counts, dtype=np.int64)
        self.epsilon = float(epsilon)
        if not 0 <= self.epsilon < 1:
            raise ValueError(f"epsilon must be in [0, 1), got {epsilon!r}")

    def index_of(self, descriptors: np.ndarray) -> np.ndarray:
        """``(N,)`` cell numbers of finite ``(N, D)`` descriptors (pyribs's ``index_of``, but
        clipped before the cast to integers, so a huge descriptor cannot wrap around)."""
        low, width = self.ranges[:, 0], self.ranges[:, 1] - self.ranges[:, 0]
        position = (self.dims * (descriptors - low) + self.epsilon) / width
        grid = np.clip(np.floor(position), 0, self.dims - 1).astype(np.int64)
        return np.asarray(np.ravel_multi_index(tuple(grid.T), tuple(self.dims)), dtype=np.int64)

    def to_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        state = {
            "kind": self.kind,
            "ranges": self.ranges.tolist(),
            "dims": self.dims.tolist(),
            "epsilon": self.epsilon,
        }
        return state, {}

    @classmethod
    def from_state(cls, state: dict[str, Any], arrays: dict[str, np.ndarray]) -> Grid:
        del arrays
        return cls(state["ranges"], state["dims"], float(state["epsilon"]))


class CVT:
    """Centroidal Voronoi cells: a descriptor's cell is its nearest centroid (in descriptor units
    scaled to the ranges, as novelty's distances); build the centroids with :meth:`fit`."""

    kind = "cvt"

    def __init__(self, ranges: Any, centroids: Any) -> None:
        self.ranges = ranges_array(ranges)
        self.centroids = descriptor_array(centroids, len(self.ranges), "centroids")
        self.cells = len(self.centroids)
        if not 1 <= self.cells <= MAX_CELLS:
            raise ValueError(f"a CVT needs 1 to {MAX_CELLS} centroids, got {self.cells}")
        self._tree = KDTree(self._unit(self.centroids))

    def _unit(self, points: np.ndarray) -> np.ndarray:
        return (points - self.ranges[:, 0]) / (self.ranges[:, 1] - self.ranges[:, 0])

    @classmethod
    def fit(
        cls,
        ranges: Any,
        cells: int,
        rng: np.random.Generator,
        samples: int = 100_000,
        iterations: int = 20,
    ) -> CVT:
        """Centroids by Lloyd's k-means over ``samples`` uniform draws in the ranges (pyribs's
        default count), started from the first ``cells`` draws; an empty cluster keeps its
        centroid. Our own few lines rather than scipy's ``kmeans2`` so that the same seed gives
        the same centroids whatever scipy's version (resume reads them from the state anyway)."""
        bounds = ranges_array(ranges)
        cells, samples = positive_int(cells, "cells"), positive_int(samples, "samples")
        iterations = positive_int(iterations, "iterations")
        if not cells <= samples <= MAX_CVT_SAMPLES:
            raise ValueError(f"samples must be in [cells, {MAX_CVT_SAMPLES}], got {samples}")
        if cells > MAX_CELLS:
            raise ValueError(f"{cells} cells is above the limit of {MAX_CELLS}")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")
        points = rng.random((samples, len(bounds)))  # in unit coordinates
        centroids = points[:cells].copy()
        for _ in range(iterations):
            _, owner = KDTree(centroids).query(points)
            counts = np.bincount(owner, minlength=cells)
            sums = np.stack([np.bincount(owner, p, minlength=cells) for p in points.T], axis=1)
            full = counts > 0
            centroids[full] = sums[full] / counts[full, None]
        return cls(bounds, bounds[:, 0] + centroids * (bounds[:, 1] - bounds[:, 0]))

    def index_of(self, descriptors: np.ndarray) -> np.ndarray:
        """``(N,)`` nearest centroid of each descriptor; one outside the ranges goes to its
        nearest centroid too, unclipped, as in pyribs's ``CVTArchive``."""
        _, owner = self._tree.query(self._unit(descriptors))
        return np.asarray(owner, dtype=np.int64)

    def to_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        return {"kind": self.kind, "ranges": self.ranges.tolist()}, {
            "centroids": self.centroids.copy()
        }

    @classmethod
    def from_state(cls, state: dict[str, Any], arrays: dict[str, np.ndarray]) -> CVT:
        return cls(state["ranges"], arrays["centroids"])


#: the tessellations a saved archive names (its state's ``kind``)
TESSELLATIONS: dict[str, Callable[[dict[str, Any], dict[str, np.ndarray]], Tessellation]] = {
    "grid": Grid.from_state,
    "cvt": CVT.from_state,
}


class Elites(NamedTuple):
    """Elites as parallel arrays: their cells, genotype ids, fitness and descriptors."""

    cells: np.ndarray  # (N,) int64
    ids: np.ndarray  # (N,) int64, into the caller's genotype store
    fitness: np.ndarray  # (N,) float64
    descriptors: np.ndarray  # (N, D) float64, as given to add (not clipped)


class EliteArchive:
    """One elite per cell of ``tessellation``; see the module docstring for the insertion rule.

    ``qd_score_offset`` is subtracted from every elite's fitness in :attr:`qd_score`, as pyribs
    does: with fitness that can be negative, pass a value at or below the lowest fitness so that
    filling a new cell never lowers the score.
    """

    def __init__(self, tessellation: Tessellation, qd_score_offset: float = 0.0) -> None:
        if not isinstance(tessellation, (Grid, CVT)):
            raise TypeError(f"tessellation must be a Grid or a CVT, got {type(tessellation)}")
        if not np.isfinite(qd_score_offset):
            raise ValueError(f"qd_score_offset must be finite, got {qd_score_offset!r}")
        self.tessellation = tessellation
        self.dim = len(tessellation.ranges)
        self.qd_score_offset = float(qd_score_offset)
        cells = tessellation.cells
        self.occupied = np.zeros(cells, dtype=bool)
        self.fitness = np.full(cells, np.nan)
        self.descriptors = np.full((cells, self.dim), np.nan)
        self.ids = np.full(cells, -1, dtype=np.int64)

    @classmethod
    def grid(cls, ranges: Any, dims: Any, qd_score_offset: float = 0.0) -> EliteArchive:
        """A grid archive: ``dims`` cells per dimension over ``ranges``."""
        return cls(Grid(ranges, dims), qd_score_offset)

    @property
    def cells(self) -> int:
        return self.tessellation.cells

    @property
    def num_elites(self) -> int:
        return int(self.occupied.sum())

    @property
    def coverage(self) -> float:
        """The share of cells that hold an elite."""
        return self.num_elites / self.cells

    @property
    def qd_score(self) -> float:
        """The sum over elites of fitness − ``qd_score_offset`` (0 when empty)."""
        held = self.fitness[self.occupied]
        return float(np.sum(held) - len(held) * self.qd_score_offset)

    def best(self) -> Elites | None:
        """The elite of greatest fitness (of the lowest cell on a tie) as an Elites of one, or
        None when empty."""
        if not self.occupied.any():
            return None
        cell = int(np.argmax(np.where(self.occupied, self.fitness, -np.inf)))
        return self._at(np.array([cell], dtype=np.int64))

    def elites(self) -> Elites:
        """Every elite, in cell order."""
        return self._at(np.flatnonzero(self.occupied).astype(np.int64))

    def sample(self, n: int, rng: np.random.Generator) -> Elites:
        """``n`` elites drawn uniformly over the occupied cells, with replacement (the parents
        of MAP-Elites' next batch)."""
        n = positive_int(n, "n")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")
        held = np.flatnonzero(self.occupied)
        if len(held) == 0:
            raise ValueError("cannot sample from an empty archive")
        return self._at(held[rng.integers(len(held), size=n)].astype(np.int64))

    def _at(self, cells: np.ndarray) -> Elites:
        return Elites(
            cells,
            self.ids[cells].copy(),
            self.fitness[cells].copy(),
            self.descriptors[cells].copy(),
        )

    def add(self, ids: Any, fitness: Any, descriptors: Any) -> np.ndarray:
        """Insert a batch; ``(N,)`` statuses: 0 not added, 1 improves its cell, 2 a new cell.

        Statuses are judged against the archive before the batch (pyribs's rule): two
        candidates that both beat a cell's elite are both 1 (or both 2 for an empty cell) though
        only the better is kept. Fitness and descriptors must be finite (a ValueError names the
        problem; nothing is inserted), ids are the caller's (non-negative integers).
        """
        rows = descriptor_array(descriptors, self.dim)
        values = np.asarray(fitness, dtype=np.float64)
        keys = np.asarray(ids)
        if values.shape != (len(rows),) or keys.shape != (len(rows),):
            raise ValueError("ids and fitness must hold one value per descriptor row")
        if not np.all(np.isfinite(values)):
            raise ValueError("fitness must be finite to enter the archive (got NaN or infinity)")
        if keys.size and (keys.dtype.kind not in "iu" or keys.min() < 0):
            raise ValueError("ids must be non-negative integers")
        cells = self.tessellation.index_of(rows)
        held = self.occupied[cells]
        beats = values > np.where(held, self.fitness[cells], -np.inf)
        status = np.where(beats, np.where(held, IMPROVED, NEW), NOT_ADDED).astype(np.int8)
        candidates = np.flatnonzero(beats)
        # by cell, then greatest fitness, then first in the batch: each cell's first row wins
        order = candidates[np.lexsort((candidates, -values[candidates], cells[candidates]))]
        first = np.ones(len(order), dtype=bool)
        first[1:] = cells[order][1:] != cells[order][:-1]
        winners = order[first]
        target = cells[winners]
        self.occupied[target] = True
        self.fitness[target] = values[winners]
        self.descriptors[target] = rows[winners]
        self.ids[target] = keys[winners]
        return status

    def to_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """(JSON: the tessellation and offset; arrays: the elites, sparse) for an exact resume."""
        tessellation, arrays = self.tessellation.to_state()
        elites = self.elites()
        state = {"tessellation": tessellation, "qd_score_offset": self.qd_score_offset}
        return state, {
            **arrays,
            "cells": elites.cells,
            "ids": elites.ids,
            "fitness": elites.fitness,
            "descriptors": elites.descriptors,
        }

    @classmethod
    def from_state(cls, state: dict[str, Any], arrays: dict[str, np.ndarray]) -> EliteArchive:
        """The archive :meth:`to_state` saved, checked before it is trusted."""
        try:
            kind = state["tessellation"]["kind"]
            if kind not in TESSELLATIONS:
                raise ValueError(f"unknown tessellation {kind!r}")
            archive = cls(
                TESSELLATIONS[kind](state["tessellation"], arrays), state["qd_score_offset"]
            )
            cells = np.asarray(arrays["cells"])
            ids, fitness = np.asarray(arrays["ids"]), np.asarray(arrays["fitness"], np.float64)
            rows = descriptor_array(arrays["descriptors"], archive.dim, "elite descriptors")
        except (KeyError, TypeError) as error:
            raise ValueError(f"elite archive state is incomplete or malformed: {error}") from None
        n = cells.size
        if not (cells.shape == ids.shape == fitness.shape == (n,) and len(rows) == n):
            raise ValueError(
                "elite archive state: cells, ids, fitness and descriptors differ in length"
            )
        if n == 0:
            return archive
        if cells.dtype.kind not in "iu" or ids.dtype.kind not in "iu":
            raise ValueError("elite archive state: cells and ids must be integers")
        if cells.min() < 0 or cells.max() >= archive.cells or len(np.unique(cells)) < n:
            raise ValueError("elite archive state: cells out of range or repeated")
        if not np.all(np.isfinite(fitness)) or ids.min() < 0:
            raise ValueError("elite archive state: non-finite fitness or negative ids")
        archive.occupied[cells] = True
        archive.fitness[cells], archive.descriptors[cells], archive.ids[cells] = fitness, rows, ids
        return archive
