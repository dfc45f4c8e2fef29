"""Every registered algorithm keeps the one contract the system calls (parametrised over the
registry: a new algorithm is checked by adding its line there)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hyper_trainers.algorithms import ALGORITHMS
from hyper_trainers.core import layouts
from hyper_trainers.core.algorithm import Algorithm, Plan
from hyper_trainers.core.substrate import layered_substrate

SUBSTRATE = layered_substrate(layouts.line(3, -1), layouts.line(2, 1), recurrent=True)
NAMES = list(ALGORITHMS)


def build(name: str, pop_size: int | None = 6, seed: int = 0) -> Algorithm:
    cls = ALGORITHMS[name]
    options = cls.Config()
    substrate = cls.fit(SUBSTRATE, options)
    return cls.create(substrate, options, pop_size, np.random.default_rng(seed))


def fitness_of(algorithm: Algorithm, genotypes) -> np.ndarray:
    """A deterministic fitness read off the decoded networks (so learning algorithms differ
    from generation to generation as on a real task)."""
    params = algorithm.encoding.decode(genotypes, type(algorithm).fit(SUBSTRATE, algorithm.config))
    return np.tanh(params.w_in.sum(axis=(1, 2)) + params.bias.sum(axis=1))


def generations(algorithm: Algorithm, n: int) -> list[int]:
    """Run ``n`` generations; the size of every ask."""
    sizes = []
    for _ in range(n):
        genotypes = algorithm.ask()
        sizes.append(len(genotypes))
        algorithm.tell(fitness_of(algorithm, genotypes))
    return sizes


@pytest.mark.parametrize("name", NAMES)
def test_the_class_declares_what_the_system_reads(name):
    cls = ALGORITHMS[name]
    assert issubclass(cls, Algorithm)
    assert isinstance(cls.summary, str) and cls.summary
    assert "__dataclass_fields__" in vars(cls.Config) or hasattr(cls.Config, "__dataclass_fields__")
    with pytest.raises(TypeError):
        cls.Config(not_an_option=1)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("pop_size", [None, 7])
def test_the_plan_is_what_the_run_allocates(name, pop_size):
    """The plan, from the sizes alone, names the population the algorithm keeps, the largest
    batch it asks to evaluate and a bound on its networks' neurons."""
    cls = ALGORITHMS[name]
    options = cls.Config()
    plan = cls.plan(SUBSTRATE.sizes, options, pop_size)
    assert isinstance(plan, Plan)
    algorithm = build(name, pop_size)
    assert algorithm.pop_size == plan.pop_size
    if pop_size is not None:
        assert plan.pop_size == pop_size
    substrate = cls.fit(SUBSTRATE, options)
    genotypes = algorithm.ask()
    first = algorithm.encoding.decode(genotypes, substrate)
    algorithm.tell(fitness_of(algorithm, genotypes))
    assert first.w_rec.shape[1] <= plan.neurons
    asked = [len(first)] + generations(algorithm, 3)
    assert max(asked) == plan.batch
    later = algorithm.encoding.decode(algorithm.ask(), substrate)
    assert later.w_rec.shape[1] <= plan.neurons or plan.grows


@pytest.mark.parametrize("name", NAMES)
def test_checkpoint_and_restore_continue_exactly(name):
    straight = build(name, seed=3)
    generations(straight, 4)
    interrupted = build(name, seed=3)
    generations(interrupted, 2)
    data, arrays = interrupted.checkpoint()
    json.dumps(data)  # JSON-able
    resumed = build(name, seed=3)
    resumed.restore(json.loads(json.dumps(data)), {k: np.array(v) for k, v in arrays.items()})
    generations(resumed, 2)
    assert resumed.generation == straight.generation == 4
    assert resumed.best.fitness == straight.best.fitness
    assert resumed.metrics().keys() == straight.metrics().keys()
    np.testing.assert_array_equal(
        fitness_of(resumed, resumed.ask()), fitness_of(straight, straight.ask())
    )


@pytest.mark.parametrize("name", NAMES)
def test_genotypes_round_trip_and_read(name):
    """What replay, show and the end-of-run print call: JSON both ways, a description, the
    neurons' places (only where the genotype places them)."""
    algorithm = build(name)
    generations(algorithm, 2)
    best = algorithm.best
    assert best is not None
    again = algorithm.genotype_from_json(
        json.loads(json.dumps(algorithm.encoding.to_json(best.genotype)))
    )
    np.testing.assert_array_equal(
        fitness_of(algorithm, [again]), fitness_of(algorithm, [best.genotype])
    )
    description = algorithm.describe(best.genotype)
    assert description is None or (isinstance(description, str) and description)
    substrate = type(algorithm).fit(SUBSTRATE, algorithm.config)
    coords = algorithm.neuron_coords(best.genotype, substrate)
    assert (coords is not None) == type(algorithm).places_neurons
    if coords is not None:
        assert coords.shape[1] == 2 and len(coords) >= substrate.n_neurons
    assert all(isinstance(v, float) for v in algorithm.metrics().values())
    assert set(algorithm.state()) >= {"generation", "best_fitness", "best_genotype"}
