import csv
import json

import numpy as np
import pytest
from gp_strategies import trees
from hyper_testing import requires_vivae
from hypothesis import given, settings
from hypothesis import strategies as st

from hyper_trainers.algorithms import ALGORITHMS
from hyper_trainers.algorithms.hypergp import DEFAULT_POP_SIZE, HyperGP, HyperGPConfig
from hyper_trainers.cli import main
from hyper_trainers.core.substrate import layered_substrate, vivae_substrate
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.evolution.config import TrainConfig
from hyper_trainers.gp import Call, Const, Individual, Var, evaluate
from hyper_trainers.gp.selection import survivors, tournament

#: The default ViVAE sensor grid's polar positions (3 rings × 5 angles), without the env.
POLAR = np.stack(
    np.meshgrid(np.linspace(15, 45, 3), np.linspace(-np.pi / 2, np.pi / 2, 5), indexing="ij"),
    axis=-1,
)
VIVAE = vivae_substrate(POLAR)
GROUPS = ("input", "recurrent", "bias")
POINTS = np.random.default_rng(0).uniform(-1, 1, (32, 4))
TARGET = np.sin(POINTS[:, 0]) * POINTS[:, 2]
GROUP_FUNCTIONS = ["f_input", "f_recurrent", "f_bias"]


def regression_fitness(genotypes):
    """A cheap deterministic task: fit sin(x1)·x3 with the ``input`` tree."""
    errors = [evaluate(g.trees["input"], POINTS) - TARGET for g in genotypes]
    return -np.mean(np.square(errors), axis=1)


def make(seed=0, pop_size=10, **options):
    return HyperGP.for_groups(
        GROUPS, HyperGPConfig(**options), pop_size, np.random.default_rng(seed)
    )


def run(algo, generations):
    for _ in range(generations):
        algo.tell(regression_fitness(algo.ask()))
    return algo


def test_registered_with_the_paper_defaults():
    entry = ALGORITHMS["hypergp"]
    assert entry.Config is HyperGPConfig and DEFAULT_POP_SIZE == 50
    c = HyperGPConfig()
    assert (c.max_depth, c.mutation_probability, c.recombination_probability) == (3, 1.0, 0.0)
    algo = entry.create(VIVAE, c, None, np.random.default_rng(0))
    assert algo.pop_size == 50 and algo.search.groups == GROUPS
    assert [set(g.trees) for g in algo.ask()] == [set(GROUPS)] * 50


def test_config_through_the_run_config():
    config = TrainConfig.from_dict(
        {
            "algorithm": {
                "name": "hypergp",
                "recombination_probability": 0.75,
                "mutation_probability": 0.25,
                "functions": ["add", "sin"],
            }
        }
    )
    assert config.algorithm.options.functions == ("add", "sin")
    assert TrainConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ConfigError, match="unknown key 'algorithm.crossover'.*tournament_size"):
        TrainConfig.from_dict({"algorithm": {"name": "hypergp", "crossover": 0.75}})
    with pytest.raises(ConfigError, match="sum to at most 1.*0.25 and 0.75"):
        TrainConfig.from_dict({"algorithm": {"name": "hypergp", "recombination_probability": 0.75}})
    with pytest.raises(ConfigError, match="unknown GP function 'tan'"):
        TrainConfig.from_dict({"algorithm": {"name": "hypergp", "functions": ["tan"]}})
    with pytest.raises(ConfigError, match="offspring must be at least 1"):
        TrainConfig.from_dict({"algorithm": {"name": "hypergp", "offspring": 0}})


@pytest.mark.parametrize("pop_size", [4, 10, 30])
def test_offspring_count_does_not_depend_on_population_size(pop_size):
    algo = make(pop_size=pop_size, offspring=7)
    assert len(algo.ask()) == pop_size  # generation 0: the random initial population
    algo.tell(np.zeros(pop_size))
    assert len(algo.ask()) == 7
    algo.tell(np.zeros(7))
    assert len(algo.search.individuals) == pop_size


def test_reevaluating_parents_asks_for_the_whole_pool():
    algo = make(pop_size=6, offspring=4, reevaluate_parents=True)
    algo.ask()
    algo.tell(np.arange(6.0))
    asked = algo.ask()
    assert len(asked) == 10 and asked[:6] == algo.search.individuals
    algo.tell(np.zeros(10))  # parents' new fitness replaces the old
    assert np.all(algo.search.fitness == 0.0)


@pytest.mark.parametrize("p_r, p_m", [(0.0, 1.0), (0.75, 0.25), (1.0, 0.0)])
def test_plus_selection_is_elitist_and_keeps_the_population_ranked(p_r, p_m):
    algo = make(seed=3, recombination_probability=p_r, mutation_probability=p_m)
    history = []
    for _ in range(15):
        run(algo, 1)
        assert np.all(np.diff(algo.search.fitness) <= 0)  # ranked, best first
        assert algo.search.fitness[0] == algo.best.fitness
        assert all(g.depth <= 3 for g in algo.search.individuals)
        history.append(algo.best.fitness)
    assert np.all(np.diff(history) >= 0)
    assert history[-1] > history[0]  # it learns


def test_mutation_only_finds_the_target():
    algo = run(make(seed=2, pop_size=20, offspring=20), 100)
    assert algo.best.fitness > -1e-3  # sin(x1*x3) ≈ sin(x1)*x3 on [-1, 1]


def test_seeded_determinism():
    a, b, c = (run(make(seed=s), 5) for s in (4, 4, 5))
    assert a.search.individuals == b.search.individuals and np.array_equal(
        a.search.fitness, b.search.fitness
    )
    assert a.state() == b.state()
    assert a.search.individuals != c.search.individuals


def test_tournament_picks_the_fittest_entrant_and_breaks_ties_at_random():
    rng = np.random.default_rng(0)
    fitness = np.array([0.0, 5.0, 5.0, 1.0])
    assert tournament(fitness, 4, rng) in (1, 2)
    wins = np.bincount([tournament(fitness, 4, rng) for _ in range(400)], minlength=4)
    assert wins[0] == wins[3] == 0 and 150 < wins[1] < 250
    uniform = np.bincount([tournament(fitness, 1, rng) for _ in range(800)], minlength=4)
    assert uniform.min() > 150
    assert tournament(fitness, 10, rng) in (1, 2)  # larger than the population: all enter


def test_survivors_rank_by_fitness_then_prefer_offspring_then_seeded_random():
    fitness = np.array([1.0, 2.0, 2.0, 0.5, 2.0, -np.inf])
    offspring = np.array([False, False, False, True, True, True])
    keep = survivors(fitness, offspring, 4, np.random.default_rng(0))
    assert keep[0] == 4 and set(keep[1:3]) == {1, 2} and keep[3] == 0
    orders = {tuple(survivors(fitness, offspring, 3, np.random.default_rng(s))) for s in range(20)}
    assert orders == {(4, 1, 2), (4, 2, 1)}


def test_decoding_follows_the_substrate_and_the_weight_mapping():
    # f_i = 0.5 everywhere, f_o = x1 (the source's first coordinate), f_b = x3 (0 for biases).
    ind = Individual({"input": Const(0.5), "recurrent": Var(0), "bias": Var(2)})
    params = HyperGP.for_groups(
        GROUPS, HyperGPConfig(), 2, np.random.default_rng(0)
    ).encoding.decode([ind], VIVAE)
    np.testing.assert_allclose(params.w_in, (0.5 - 0.2) / 0.8 * 3.0)
    np.testing.assert_array_equal(params.bias, 0.0)
    x1 = VIVAE.neuron_coords[:, 0]
    expected = np.where(np.abs(x1) > 0.2, np.sign(x1) * (np.abs(x1) - 0.2) / 0.8 * 3.0, 0.0)
    np.testing.assert_allclose(params.w_rec[0], np.broadcast_to(expected, (9, 9)))


@settings(max_examples=60, deadline=None)
@given(input_tree=trees(), recurrent=trees(), bias=trees())
def test_no_nan_or_inf_ever_reaches_a_network(input_tree, recurrent, bias):
    ind = Individual({"input": input_tree, "recurrent": recurrent, "bias": bias})
    params = make().encoding.decode([ind, ind], VIVAE)
    for array in (params.w_in, params.w_rec, params.bias):
        assert np.all(np.isfinite(array)) and np.all(np.abs(array) <= 3.0)


@given(tree=trees(max_leaves=8))
def test_generic_substrates_get_one_tree_per_group(tree):
    substrate = layered_substrate(np.zeros((4, 2)), np.ones((2, 2)), np.zeros((3, 2)))
    algo = HyperGP.create(substrate, HyperGPConfig(), 3, np.random.default_rng(0))
    assert algo.search.groups == ("input", "hidden_output", "bias")
    ind = Individual(dict.fromkeys(algo.search.groups, tree))
    assert np.all(np.isfinite(algo.encoding.decode([ind], substrate).w_rec))


def test_metrics_and_readable_output():
    algo = run(make(), 2)
    m = algo.metrics()
    trees_ = {f"tree_{q}_{w}" for q in ("size", "depth") for w in ("mean", "best")}
    assert set(m) == {"population_mean_fitness", *trees_}
    assert m["tree_size_best"] == algo.best.genotype.size and 1 <= m["tree_depth_mean"] <= 3
    text = algo.encoding.describe(algo.best.genotype)
    assert [line.split(" = ")[0].strip() for line in text.splitlines()] == GROUP_FUNCTIONS
    data = json.loads(json.dumps(algo.encoding.to_json(algo.best.genotype)))
    assert Individual.from_json(data) == algo.best.genotype
    assert set(data["bias"]) == {"formula", "latex", "tree"}


def _check_run_folder(out, groups):
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert {"tree_size_mean", "tree_depth_best"} <= rows[0].keys()
    best = json.loads((out / "best.json").read_text())
    assert list(best["genotype"]) == list(groups)
    ind = Individual.from_json(best["genotype"])
    return rows, best, ind


@requires_vivae
def test_cli_vivae_end_to_end(tmp_path, capsys):
    out = tmp_path / "run"
    args = (
        "--env ViVAE-Road-v0 --algo hypergp --pop-size 6 --generations 3 "
        "--set algorithm.offspring=4 --seed 2"
    ).split()
    assert main([*args, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "best fitness" in printed and str(out) in printed
    assert [line.split("=")[0].strip() for line in printed.splitlines()[1:]] == GROUP_FUNCTIONS
    rows, best, ind = _check_run_folder(out, GROUPS)
    assert [int(r["evaluations"]) for r in rows] == [6, 10, 14]
    assert best["fitness"] == max(float(r["best_so_far"]) for r in rows)
    # best.json's formulas decode to the network it holds
    network = ALGORITHMS["hypergp"].create(VIVAE, HyperGPConfig(), 2, np.random.default_rng(0))
    params = network.encoding.decode([ind], VIVAE)
    np.testing.assert_allclose(params.w_in[0], best["network"]["w_in"])
    # the same seed reproduces the run
    again = tmp_path / "again"
    assert main([*args, "--out", str(again)]) == 0
    strip = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows]
    assert strip == [
        {k: v for k, v in r.items() if k != "wall_time_s"}
        for r in csv.DictReader((again / "metrics.csv").open())
    ]


@pytest.mark.parametrize(
    "env, groups", [("CartPole-v1", ("input", "bias")), ("Pendulum-v1", ("input", "bias"))]
)
def test_cli_generic_envs_through_the_adapter(tmp_path, env, groups):
    out = tmp_path / "run"
    args = [
        *f"--env {env} --algo hypergp --pop-size 6 --generations 2".split(),
        *"--set algorithm.offspring=4 --set algorithm.recombination_probability=0.75".split(),
        *["--set", "algorithm.mutation_probability=0.25", "--out", str(out)],
    ]
    assert main(args) == 0
    rows, best, _ = _check_run_folder(out, groups)
    assert len(rows) == 2 and np.isfinite(best["fitness"])


def test_recurrent_generic_substrate_gets_its_group(tmp_path):
    out = tmp_path / "run"
    args = "--env CartPole-v1 --algo hypergp --pop-size 4 --generations 1".split()
    args += ["--set", "substrate.recurrent=true", "--out", str(out)]
    assert main(args) == 0
    _check_run_folder(out, ("input", "recurrent", "bias"))


@given(st.just(None))
def test_individual_size_and_depth(_):
    ind = Individual({"a": Call("sin", (Var(0),)), "b": Const(1.0)})
    assert (ind.size, ind.depth) == (3, 1)


def test_substrate_weight_mapping_settings_reach_the_decoded_network():
    from hyper_trainers.evolution.config import TrainConfig
    from hyper_trainers.evolution.prepare import prepare

    def decoded(threshold: float, amplitude: float):
        config = TrainConfig.from_dict(
            {
                "env": {"id": "CartPole-v1"},
                "algorithm": {"name": "hypergp", "pop_size": 6},
                "substrate": {"weight_threshold": threshold, "weight_amplitude": amplitude},
            }
        )
        prepared = prepare(config)
        genotypes = prepared.algorithm.ask()
        return prepared.algorithm.encoding.decode(genotypes, prepared.adapter.substrate)

    default, strict = decoded(0.2, 3.0), decoded(0.9, 3.0)
    loud = decoded(0.2, 6.0)
    # The same seeded genotypes: a higher threshold zeroes more weights, a larger amplitude
    # doubles every surviving one.
    assert np.count_nonzero(strict.w_in) < np.count_nonzero(default.w_in)
    np.testing.assert_allclose(loud.w_in, 2 * default.w_in)
    assert np.abs(loud.w_in).max() <= 6.0
