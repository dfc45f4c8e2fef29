import numpy as np
import pytest

from hyper_trainers.algorithms import ALGORITHMS, CMAES, CMAESConfig
from hyper_trainers.algorithms.cmaes import default_pop_size
from hyper_trainers.core.encodings import DirectEncoding


def sphere_fitness(genotypes, optimum):
    return np.array([-np.sum((g - optimum) ** 2) for g in genotypes])


def run(seed, generations=40, n=6):
    algo = CMAES(n, CMAESConfig(sigma0=0.5), 10, np.random.default_rng(seed))
    optimum = np.linspace(-1, 1, n)
    for _ in range(generations):
        algo.tell(sphere_fitness(algo.ask(), optimum))
    return algo, optimum


def test_maximises_a_quadratic():
    algo, optimum = run(0)
    assert algo.generation == 40
    assert algo.best.fitness > -1e-3
    np.testing.assert_allclose(algo.best.genotype, optimum, atol=0.05)


def test_seeded_and_independent_of_numpy_global_state():
    legacy = np.random  # the global generator cma would use if we let it
    legacy.seed(1)  # noqa: NPY002
    a, _ = run(7, generations=5)
    legacy.seed(999)  # noqa: NPY002
    before = legacy.get_state()[1].copy()  # noqa: NPY002
    b, _ = run(7, generations=5)
    after = legacy.get_state()[1]  # noqa: NPY002
    np.testing.assert_array_equal(after, before)  # global state untouched
    np.testing.assert_array_equal(a.best.genotype, b.best.genotype)
    c, _ = run(8, generations=5)
    assert not np.array_equal(a.best.genotype, c.best.genotype)


def test_ask_tell_order_is_enforced():
    algo = CMAES(3, CMAESConfig(), 4, np.random.default_rng(0))
    with pytest.raises(RuntimeError, match="before ask"):
        algo.tell(np.zeros(4))
    asked = algo.ask()
    assert len(asked) == 4 and all(g.shape == (3,) for g in asked)
    with pytest.raises(RuntimeError, match="twice"):
        algo.ask()
    with pytest.raises(ValueError, match="expected 4 fitness"):
        algo.tell(np.zeros(3))
    algo.tell(np.array([np.nan, 1.0, -np.inf, 0.5]))  # NaN ranks last, no crash
    assert algo.best.fitness == 1.0 and algo.best.generation == 0


def test_state_is_json_able():
    import json

    algo, _ = run(0, generations=2, n=3)
    state = json.loads(json.dumps(algo.state()))
    assert state["generation"] == 2 and len(state["mean"]) == 3 and state["sigma"] > 0
    assert state["best_genotype"] == algo.best.genotype.tolist()


def test_config_validation_and_defaults():
    assert default_pop_size(225) == 4 + int(3 * np.log(225))
    with pytest.raises(ValueError, match="sigma0"):
        CMAESConfig(sigma0=0)
    with pytest.raises(ValueError, match="at least 2"):
        CMAES(3, CMAESConfig(), 1, np.random.default_rng(0))
    bounded = CMAES(4, CMAESConfig(bound=0.1, sigma0=1.0), 6, np.random.default_rng(0))
    assert all(np.abs(g).max() <= 0.1 for g in bounded.ask())


@pytest.mark.parametrize("name", list(ALGORITHMS))
def test_registered_algorithms_follow_the_protocol(name):
    from hyper_trainers.core import layouts
    from hyper_trainers.core.substrate import layered_substrate

    entry = ALGORITHMS[name]
    substrate = layered_substrate(layouts.line(3, -1), layouts.line(2, 1))
    algo = entry.create(substrate, entry.Config(), 6, np.random.default_rng(0))
    genotypes = algo.ask()
    params = algo.encoding.decode(genotypes, substrate)
    assert len(params) == len(genotypes) == 6
    algo.tell(np.arange(6.0))
    assert algo.generation == 1 and algo.best.fitness == 5.0


def test_direct_encoding_round_trip():
    from hyper_trainers.core import layouts
    from hyper_trainers.core.substrate import layered_substrate

    s = layered_substrate(layouts.line(2, -1), layouts.line(1, 1))
    g = np.array([0.5, -0.25, 2.0])
    p = DirectEncoding().decode([g], s)
    np.testing.assert_array_equal(p.w_in[0, 0], [0.5, -0.25])
    assert p.bias[0, 0] == 2.0
    assert DirectEncoding().to_json(g) == [0.5, -0.25, 2.0]
