import csv
import json

import numpy as np
import pytest
from hyper_testing import requires_vivae

from hyper_trainers.algorithms import ALGORITHMS
from hyper_trainers.algorithms.hyperneat import DEFAULT_POP_SIZE, HyperNEAT, HyperNEATConfig
from hyper_trainers.algorithms.neat import NEAT
from hyper_trainers.cli import main
from hyper_trainers.core.substrate import layered_substrate, vivae_substrate
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.evolution.config import TrainConfig
from hyper_trainers.neat.activations import CPPN_FUNCTIONS
from hyper_trainers.neat.config import NEATConfig
from hyper_trainers.neat.cppn import CPPNEncoding
from hyper_trainers.neat.genome import Genome
from hyper_trainers.neat.population import next_threshold

POLAR = np.stack(
    np.meshgrid(np.linspace(15, 45, 3), np.linspace(-np.pi / 2, np.pi / 2, 5), indexing="ij"),
    axis=-1,
)
VIVAE = vivae_substrate(POLAR)
SMALL = layered_substrate(np.array([[-1.0, -1.0], [0.0, -1.0], [1.0, -1.0]]), [[-1, 1], [1, 1]])


def test_registered_with_table_1_defaults():
    assert ALGORITHMS["hyperneat"].Config is HyperNEATConfig
    assert ALGORITHMS["neat"].Config is NEATConfig
    c = HyperNEATConfig()
    table_1 = (
        c.weight_amplitude,
        c.output_amplitude,
        c.compatibility_threshold,
        c.excess_coefficient,
        c.disjoint_coefficient,
        c.weight_coefficient,
        c.activation_coefficient,
        c.mating_probability,
        c.add_link_probability,
        c.add_node_probability,
        c.elitism,
    )
    assert table_1 == (3.0, 1.0, 15.0, 2.0, 2.0, 0.5, 1.0, 0.75, 0.3, 0.1, 0.05)
    assert DEFAULT_POP_SIZE == 100 and VIVAE.mapping.amplitude == 3.0
    algo = ALGORITHMS["hyperneat"].create(VIVAE, c, None, np.random.default_rng(0))
    assert algo.pop_size == 100
    genomes = algo.ask()
    assert len(genomes) == 100 and genomes[0].n_nodes == 4 + 1 + 3  # x1 y1 x2 y2, bias, 3 outputs
    assert set(genomes[0].functions) == set(CPPN_FUNCTIONS)
    params = algo.encoding.decode(genomes[:3], VIVAE)
    assert params.w_in.shape == (3, 9, 15) and np.all(np.abs(params.w_in) <= 3.0)


def test_bad_options_name_the_key():
    with pytest.raises(ConfigError, match="algorithm.add_node_probability"):
        TrainConfig.from_dict({"algorithm": {"name": "hyperneat", "add_node_probability": "x"}})
    with pytest.raises(ConfigError, match="mating_probability must lie in"):
        TrainConfig.from_dict({"algorithm": {"name": "neat", "mating_probability": 2}})
    with pytest.raises(ConfigError, match="unknown key 'algorithm.c1'"):
        TrainConfig.from_dict({"algorithm": {"name": "hyperneat", "c1": 2}})
    with pytest.raises(ConfigError, match="unknown CPPN function 'tanh'"):
        TrainConfig.from_dict({"algorithm": {"name": "hyperneat", "functions": ["tanh"]}})
    config = TrainConfig.from_dict(
        {"algorithm": {"name": "hyperneat", "add_link_probability": 0.5}}
    )
    assert config.algorithm.options.add_link_probability == 0.5
    assert TrainConfig.from_dict(config.to_dict()) == config


def fitness_of(genomes, substrate, encoding):
    """A cheap deterministic task: make the first output neuron's input weights large."""
    params = encoding.decode(genomes, substrate)
    return params.w_in[:, substrate.output_indices[0]].sum(axis=1)


def make(kind, seed):
    rng = np.random.default_rng(seed)
    if kind == "hyperneat":
        return HyperNEAT.create(SMALL, HyperNEATConfig(compatibility_threshold=3.0), 24, rng)
    return NEAT.create(
        SMALL, NEATConfig(add_node_probability=0.2, add_link_probability=0.3), 24, rng
    )


def advance(algo, generations):
    for _ in range(generations):
        algo.tell(fitness_of(algo.ask(), SMALL, algo.encoding))


def flat(genomes):
    return [json.dumps(g.to_json()) for g in genomes]


@pytest.mark.parametrize("kind", ["hyperneat", "neat"])
def test_seeded_runs_repeat_and_learn(kind):
    a, b, c = make(kind, 5), make(kind, 5), make(kind, 6)
    for algo in (a, b, c):
        advance(algo, 8)
    assert flat(a.ask()) == flat(b.ask()) != flat(c.ask())
    assert a.best.fitness == b.best.fitness
    m = a.metrics()
    assert m["species"] >= 1 and m["genome_nodes_mean"] >= SMALL.n_inputs


@pytest.mark.parametrize("kind", ["hyperneat", "neat"])
def test_checkpoint_restore_continues_exactly(kind):
    straight = make(kind, 11)
    advance(straight, 10)
    interrupted = make(kind, 11)
    advance(interrupted, 4)
    data, arrays = interrupted.checkpoint()
    data = json.loads(json.dumps(data))  # what the run folder writes
    fresh = make(kind, 999)
    fresh.restore(data, {k: np.array(v) for k, v in arrays.items()})
    assert fresh.generation == 4 and fresh.best.fitness == interrupted.best.fitness
    advance(fresh, 6)
    assert flat(fresh.ask()) == flat(straight.ask())
    assert fresh.best.fitness == straight.best.fitness
    assert [s.key for s in fresh.search.species] == [s.key for s in straight.search.species]


@pytest.mark.parametrize("algo", ["hyperneat", "neat"])
def test_cli_on_cartpole(tmp_path, algo, capsys):
    out = tmp_path / algo
    args = ["--env", "CartPole-v1", "--algo", algo, "--pop-size", "12", "--generations", "2"]
    assert main([*args, "--seed", "3", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert len(rows) == 2 and {"species", "genome_nodes_mean", "genome_nodes_best"} <= set(rows[0])
    best = json.loads((out / "best.json").read_text())["genotype"]
    assert {"nodes", "connections"} <= set(best)
    assert "nodes" in capsys.readouterr().out


@requires_vivae
def test_cli_on_vivae_end_to_end(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["--env", "ViVAE-Road-v0", "--algo", "hyperneat", "--pop-size", "8"]
    assert main([*args, "--generations", "2", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "f_input" in printed and "f_recurrent" in printed and "f_bias" in printed
    best = json.loads((out / "best.json").read_text())["genotype"]
    assert best["outputs"] == ["input", "recurrent", "bias"]
    names = tuple(CPPN_FUNCTIONS)
    genome = Genome.from_json(best, names)
    params = CPPNEncoding(("input", "recurrent", "bias")).decode([genome], VIVAE)
    assert params.w_rec.shape == (1, 9, 9)
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert float(rows[-1]["best_so_far"]) > 0


def test_next_threshold_steps_towards_the_target():
    fixed = NEATConfig(compatibility_threshold=2.0)
    assert next_threshold(2.0, 40, fixed) == 2.0  # no target: fixed
    dynamic = NEATConfig(target_species=5, threshold_step=0.5, min_threshold=0.4)
    assert next_threshold(2.0, 9, dynamic) == 2.5  # too many species: coarser
    assert next_threshold(2.0, 1, dynamic) == 1.5  # too few: finer
    assert next_threshold(2.0, 5, dynamic) == 2.0
    assert next_threshold(0.6, 1, dynamic) == 0.4  # never below the floor
    for bad in ({"target_species": 0}, {"target_species": 2.5}, {"threshold_step": 0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            NEATConfig(**bad)


def test_dynamic_threshold_keeps_several_species_where_table_1_keeps_one():
    def species_counts(config, generations=12):
        algo = HyperNEAT.create(VIVAE, config, 60, np.random.default_rng(4))
        counts, thresholds = [], []
        for _ in range(generations):
            algo.tell(fitness_of(algo.ask(), VIVAE, algo.encoding))
            counts.append(algo.metrics()["species"])
            thresholds.append(algo.metrics().get("compatibility_threshold"))
        return counts, thresholds

    fixed, no_threshold = species_counts(HyperNEATConfig())
    assert max(fixed) <= 2 and set(no_threshold) == {None}  # Table 1's δ_t = 15: one species
    dynamic, thresholds = species_counts(HyperNEATConfig(target_species=8, threshold_step=1.5))
    assert thresholds[0] == 15.0 and thresholds[-1] < 15.0  # it came down from Table 1's
    assert max(dynamic[-4:]) >= 4  # and split the population


def test_dynamic_threshold_is_checkpointed():
    config = HyperNEATConfig(compatibility_threshold=3.0, target_species=3)
    straight = HyperNEAT.create(SMALL, config, 24, np.random.default_rng(2))
    advance(straight, 8)
    interrupted = HyperNEAT.create(SMALL, config, 24, np.random.default_rng(2))
    advance(interrupted, 3)
    data, arrays = interrupted.checkpoint()
    fresh = HyperNEAT.create(SMALL, config, 24, np.random.default_rng(99))
    fresh.restore(json.loads(json.dumps(data)), {k: np.array(v) for k, v in arrays.items()})
    assert fresh.search.threshold == interrupted.search.threshold
    advance(fresh, 5)
    assert flat(fresh.ask()) == flat(straight.ask())
    assert fresh.search.threshold == straight.search.threshold
