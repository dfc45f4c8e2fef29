"""Speciation, stagnation and offspring allocation by explicitly shared fitness.

Speciation follows neat-python's reading of Stanley's: each existing species takes as its new
representative the genome closest to its old one, then every other genome joins the species of
the closest representative within the threshold, or founds a new species.
Fitness sharing is explicit (Stanley & Miikkulainen 2002, §3.3): a genome's adjusted fitness is
its (shifted) fitness divided by its species' size, and each species' offspring are proportional
to the sum of its members' adjusted fitness.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hyper_trainers.neat.distance import Coefficients, GenePool, distances
from hyper_trainers.neat.genome import Genome


@dataclass
class Species:
    """A species: its representative, members (indices into the current population) and its
    stagnation record."""

    key: int
    representative: Genome
    created: int
    members: list[int] = field(default_factory=list)
    best_fitness: float = -math.inf
    last_improved: int = 0

    def to_json(self) -> dict[str, Any]:
        return {
            "key": self.key,
            "created": self.created,
            "members": list(self.members),
            "best_fitness": self.best_fitness,
            "last_improved": self.last_improved,
        }


def speciate(
    genomes: Sequence[Genome],
    species: Sequence[Species],
    coefficients: Coefficients,
    threshold: float,
    generation: int,
    next_key: int,
) -> tuple[list[Species], int]:
    """Assign ``genomes`` to species; returns the surviving and new species and the next key.

    Species that find no genome die out; the survivors keep their keys and records.
    """
    pool = GenePool(genomes)
    free = np.ones(len(genomes), bool)
    rows: list[np.ndarray] = []
    alive: list[Species] = []
    for s in species:
        if not free.any():
            break
        to_old = distances(s.representative, pool, coefficients)
        j = int(np.argmin(np.where(free, to_old, np.inf)))
        free[j] = False
        # an elite copy of the old representative is the same object: same distances
        same = genomes[j] is s.representative
        s.representative, s.members = genomes[j], [j]
        alive.append(s)
        rows.append(to_old if same else distances(genomes[j], pool, coefficients))
    table = np.array(rows) if rows else np.zeros((0, len(genomes)))
    # Sequentially, each free genome joins the nearest species within the threshold or founds a
    # new one. Until the next founding the species are fixed, so every genome before it is
    # assigned at once; the loop runs once per new species.
    pending = np.flatnonzero(free)
    while pending.size:
        near = table[:, pending].min(axis=0) if len(alive) else np.full(pending.size, np.inf)
        founders = np.flatnonzero(near >= threshold)
        stop = int(founders[0]) if founders.size else pending.size
        if stop:
            joined = pending[:stop]
            for j, k in zip(joined.tolist(), table[:, joined].argmin(axis=0).tolist(), strict=True):
                alive[k].members.append(j)
        if stop == pending.size:
            break
        j = int(pending[stop])
        alive.append(Species(next_key, genomes[j], generation, [j], last_improved=generation))
        next_key += 1
        table = np.vstack([table, distances(genomes[j], pool, coefficients)[None]])
        pending = pending[stop + 1 :]
    for s in alive:
        s.members.sort()
    return alive, next_key


def update_stagnation(species: Sequence[Species], fitness: np.ndarray, generation: int) -> None:
    """Record each species' best fitness and when it last improved."""
    for s in species:
        best = float(np.max(fitness[s.members]))
        if best > s.best_fitness:
            s.best_fitness, s.last_improved = best, generation


def shared_fitness(species: Sequence[Species], fitness: np.ndarray) -> np.ndarray:
    """Each species' summed adjusted fitness: Σ_i f'_i / |S| over its members, where f' is the
    fitness shifted so the population's worst is 0 (sharing needs non-negative fitness)."""
    finite = fitness[np.isfinite(fitness)]
    low = finite.min() if finite.size else 0.0
    shifted = np.where(np.isfinite(fitness), fitness - low, 0.0)
    return np.array([shifted[s.members].sum() / len(s.members) for s in species])


def allocate(shares: np.ndarray, total: int) -> np.ndarray:
    """Split ``total`` offspring in proportion to ``shares`` (largest remainders; ties to the
    earlier species). All-zero shares split equally among all."""
    shares = np.asarray(shares, np.float64)
    if shares.size == 0:
        return np.zeros(0, np.int64)
    if not shares.sum() > 0:
        shares = np.ones_like(shares)
    exact = shares / shares.sum() * total
    counts = np.floor(exact).astype(np.int64)
    remainder = exact - counts
    order = np.argsort(-remainder, kind="stable")
    counts[order[: total - int(counts.sum())]] += 1
    return counts


def offspring_counts(
    species: Sequence[Species],
    fitness: np.ndarray,
    total: int,
    generation: int,
    stagnation_limit: int,
) -> np.ndarray:
    """Offspring per species: shared fitness, with stagnant species (no improvement for
    ``stagnation_limit`` generations) getting none, except the one holding the best genome."""
    shares = shared_fitness(species, fitness)
    champion = int(np.argmax([np.max(fitness[s.members]) for s in species]))
    stagnant = np.array([generation - s.last_improved >= stagnation_limit for s in species])
    stagnant[champion] = False
    shares = np.where(stagnant, 0.0, shares)
    if not shares.sum() > 0:  # nothing to share: every species left reproduces equally
        shares = (~stagnant).astype(float)
    return allocate(shares, total)
