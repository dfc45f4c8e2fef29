import numpy as np
import pytest
from neat_testing import FUNCTIONS, genome

from hyper_trainers.neat.config import NEATConfig
from hyper_trainers.neat.distance import Coefficients
from hyper_trainers.neat.innovation import InnovationTracker
from hyper_trainers.neat.operators import GenomeSpec
from hyper_trainers.neat.population import Population
from hyper_trainers.neat.reproduction import reproduce
from hyper_trainers.neat.species import (
    Species,
    allocate,
    offspring_counts,
    shared_fitness,
    speciate,
    update_stagnation,
)

C = Coefficients(1.0, 1.0, 0.4, 0.0, 20)
SPEC = GenomeSpec(1, 1, FUNCTIONS, "sig", FUNCTIONS)


def two_clusters():
    near = [genome([(0, 0, 2, w), (1, 1, 2, 0.0)]) for w in (0.0, 0.1, 0.2)]
    far = [
        genome([(5, 0, 3, w), (6, 3, 2, 1.0), (7, 1, 3, 0.0)], hidden=[(3, "sig")])
        for w in (0.0, 0.3)
    ]
    return [near[0], far[0], near[1], far[1], near[2]]


def test_speciation_groups_compatible_genomes_and_keeps_species_keys():
    genomes = two_clusters()
    species, next_key = speciate(genomes, [], C, 3.0, 0, 0)
    assert [s.members for s in species] == [[0, 2, 4], [1, 3]] and next_key == 2
    assert [s.key for s in species] == [0, 1]
    # next generation: the old species find their closest genomes first, keys survive
    again, next_key = speciate(list(reversed(genomes)), species, C, 3.0, 1, next_key)
    assert [(s.key, s.members) for s in again] == [(0, [0, 2, 4]), (1, [1, 3])]
    # a tight threshold makes every distinct genome its own species
    alone, _ = speciate(genomes, [], C, 0.01, 0, 0)
    assert len(alone) == 5


def test_explicit_fitness_sharing_and_allocation():
    species, _ = speciate(two_clusters(), [], C, 3.0, 0, 0)
    fitness = np.array([3.0, 5.0, 1.0, 1.0, 2.0])  # shifted by the minimum 1: 2 4 0 0 1
    shares = shared_fitness(species, fitness)
    assert shares == pytest.approx([(2 + 0 + 1) / 3, (4 + 0) / 2])
    assert allocate(shares, 10).tolist() == [3, 7]
    assert allocate(np.array([1.0, 1.0, 1.0]), 10).tolist() == [4, 3, 3]
    assert allocate(np.zeros(2), 5).tolist() == [3, 2]
    assert allocate(np.array([0.0, 2.0, 1.0]), 7).sum() == 7


def test_stagnant_species_get_no_offspring_but_the_best_species_is_spared():
    species, _ = speciate(two_clusters(), [], C, 3.0, 0, 0)
    fitness = np.array([3.0, 5.0, 1.0, 1.0, 2.0])
    update_stagnation(species, fitness, 0)
    assert [s.best_fitness for s in species] == [3.0, 5.0]
    assert offspring_counts(species, fitness, 10, 14, 15).tolist() == [3, 7]
    assert offspring_counts(species, fitness, 10, 15, 15).tolist() == [0, 10]
    update_stagnation(species, fitness + np.array([1, 0, 0, 0, 0]), 20)
    assert species[0].last_improved == 20 and species[1].last_improved == 0


def test_reproduction_keeps_champions_and_fills_each_species_quota(rng):
    genomes = two_clusters()
    species, _ = speciate(genomes, [], C, 3.0, 0, 0)
    fitness = np.array([3.0, 5.0, 1.0, 1.0, 2.0])
    config = NEATConfig(elitism=0.05)
    tracker = InnovationTracker(10, 10)
    children = reproduce(genomes, fitness, species, np.array([4, 6]), SPEC, config, tracker, rng)
    assert len(children) == 10
    assert children[0] is genomes[0] and children[4] is genomes[1]  # each species' champion
    for child in children:
        child.check()
    # a 40 % elitism keeps ceil(0.4 · 3) = 2 of the first species
    kept = reproduce(
        genomes, fitness, species, np.array([4, 6]), SPEC, NEATConfig(elitism=0.4), tracker, rng
    )
    assert kept[0] is genomes[0] and kept[1] is genomes[4]


def run_population(seed, generations=6):
    spec = GenomeSpec(2, 1, FUNCTIONS, "sig", FUNCTIONS)
    config = NEATConfig(add_node_probability=0.2, add_link_probability=0.3, feed_forward=True)
    pop = Population(spec, config, 30, np.random.default_rng(seed))
    for _ in range(generations):
        pop.advance(np.array([g.weights.sum() for g in pop.genomes]))
    return pop


def test_population_is_seeded_and_keeps_its_size():
    a, b, c = run_population(3), run_population(3), run_population(4)
    assert len(a.genomes) == 30 and a.generation == 6
    assert all(
        np.array_equal(x.weights, y.weights) for x, y in zip(a.genomes, b.genomes, strict=True)
    )
    assert [s.key for s in a.species] == [s.key for s in b.species]
    assert not all(
        np.array_equal(x.weights, y.weights) for x, y in zip(a.genomes, c.genomes, strict=True)
    )
    assert max(g.n_nodes for g in a.genomes) > 4  # structure grew
    assert sum(len(s.members) for s in a.species) <= 30


def test_species_json_is_plain():
    s = Species(3, genome([]), 2, [0, 1], 1.5, 2)
    assert s.to_json() == {
        "key": 3,
        "created": 2,
        "members": [0, 1],
        "best_fitness": 1.5,
        "last_improved": 2,
    }


def test_neat_solves_xor_in_a_few_seconds():
    from hyper_trainers.algorithms.neat import NEAT
    from hyper_trainers.neat.xor import XOR_SOLVED, xor_fitness

    algo = NEAT.for_io(2, 1, NEATConfig(feed_forward=True), 150, np.random.default_rng(0))
    for _ in range(150):
        fitness = xor_fitness(algo.ask())
        algo.tell(fitness)
        if fitness.max() >= XOR_SOLVED:
            break
    assert algo.best.fitness >= XOR_SOLVED
    assert algo.best.genotype.n_nodes > 4  # XOR needs a hidden node
