"""Selection for HyperGP (§2.2): tournament parent choice and plus-selection of survivors.

Ties are broken by seeded draws, never by position in a list, so that a run is reproducible and
no individual is favoured by where it happens to sit.
"""

from __future__ import annotations

import numpy as np


def tournament(fitness: np.ndarray, size: int, rng: np.random.Generator) -> int:
    """The index of the fittest of ``size`` distinct, uniformly drawn individuals.

    Among equally fit entrants the first drawn wins: since the draw order is random, ties are
    broken uniformly at random.
    """
    fitness = np.asarray(fitness, dtype=np.float64)
    entrants = rng.choice(fitness.size, size=min(size, fitness.size), replace=False)
    return int(entrants[int(np.argmax(fitness[entrants]))])


def survivors(
    fitness: np.ndarray, is_offspring: np.ndarray, count: int, rng: np.random.Generator
) -> np.ndarray:
    """Indices of the ``count`` best of a pool, best first.

    Ranked by fitness; on equal fitness an offspring goes before a parent (so a population on a
    plateau keeps drifting to new, equally good expressions instead of freezing: neutral drift,
    as in Cartesian GP's rule); remaining ties are ordered by a seeded random key.
    """
    fitness = np.asarray(fitness, dtype=np.float64)
    order = np.lexsort((rng.random(fitness.size), ~np.asarray(is_offspring, bool), -fitness))
    return order[:count]
