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
from hyper_trainers.neat.operators import GenomeSpec, crossover, mutate_structure, mutate_weights_of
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
    orders = [ranked(s.members, fitness) for s in species]
    parents = [o[: max(1, math.ceil(config.survival_threshold * len(o)))] for o in orders]
    children: list[Genome] = []
    reweigh: list[int] = []  # children whose weights mutate, in one pass at the end
    score = fitness.tolist()
    for k, count in enumerate(counts.tolist()):
        if count == 0:
            continue
        order, pool = orders[k], parents[k]
        n_elite = min(count, math.ceil(config.elitism * len(order)))
        children.extend(genomes[i] for i in order[:n_elite])
        for u_first, u_mate, u_inter in rng.random((count - n_elite, 3)).tolist():
            first = pool[int(u_first * len(pool))]
            child = genomes[first]
            if u_mate < config.mating_probability:
                mates = pool
                if len(species) > 1 and u_inter < config.interspecies_mating:
                    other = int(rng.integers(len(species) - 1))
                    mates = parents[other + (other >= k)]
                second = mates[int(rng.integers(len(mates)))]
                if second != first:
                    child = crossover(
                        child, score[first], genomes[second], score[second], config, rng
                    )
            child, weights = mutate_structure(child, spec, config, tracker, rng)
            if weights:
                reweigh.append(len(children))
            children.append(child)
    mutated = mutate_weights_of([children[i] for i in reweigh], config, rng)
    for i, child in zip(reweigh, mutated, strict=True):
        children[i] = child
    return children
