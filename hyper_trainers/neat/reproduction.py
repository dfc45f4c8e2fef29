"""One generation of NEAT reproduction, species by species.

Per species: the best ``elitism`` fraction (rounded up, so at least the champion) is copied
unchanged; the best ``survival_threshold`` fraction may parent; each other child is a crossover
of two parents with ``mating_probability`` (the second from another species with
``interspecies_mating``), otherwise a copy of one parent, and is then mutated.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hyper_trainers.neat.config import NEATConfig
from hyper_trainers.neat.genome import Genome
from hyper_trainers.neat.innovation import InnovationTracker
from hyper_trainers.neat.operators import GenomeSpec, crossover, mutate
from hyper_trainers.neat.species import Species


def ranked(members: Sequence[int], fitness: np.ndarray) -> list[int]:
    """Members best first; ties keep population order."""
    order = np.argsort(-fitness[np.asarray(members)], kind="stable")
    return [members[i] for i in order]


def reproduce(
    genomes: Sequence[Genome],
    fitness: np.ndarray,
    species: Sequence[Species],
    counts: np.ndarray,
    spec: GenomeSpec,
    config: NEATConfig,
    tracker: InnovationTracker,
    rng: np.random.Generator,
) -> list[Genome]:
    """The next population: ``counts[k]`` genomes from species ``k``, in species order."""
    tracker.new_generation()
    parents = []
    for s in species:
        order = ranked(s.members, fitness)
        parents.append(order[: max(1, math.ceil(config.survival_threshold * len(order)))])
    children: list[Genome] = []
    for k, (s, count) in enumerate(zip(species, counts.tolist(), strict=True)):
        if count == 0:
            continue
        order = ranked(s.members, fitness)
        n_elite = min(count, math.ceil(config.elitism * len(order)))
        children.extend(genomes[i] for i in order[:n_elite])
        pool = parents[k]
        for _ in range(count - n_elite):
            first = pool[int(rng.integers(len(pool)))]
            if rng.random() < config.mating_probability:
                if len(species) > 1 and rng.random() < config.interspecies_mating:
                    other = int(rng.integers(len(species) - 1))
                    mates = parents[other + (other >= k)]
                else:
                    mates = pool
                second = mates[int(rng.integers(len(mates)))]
                child = crossover(
                    genomes[first], fitness[first], genomes[second], fitness[second], config, rng
                )
            else:
                child = genomes[first]
            children.append(mutate(child, spec, config, tracker, rng))
    return children
