"""ES-HyperNEAT (``--algo eshyperneat``): options, the run's substrate, seeded and resumable
evolution, metrics, replay and CartPole."""

from __future__ import annotations

import csv
import json
from dataclasses import fields

import gymnasium as gym
import numpy as np
import pytest
from hyper_testing import requires_vivae
from PIL import Image

from hyper_trainers.algorithms import ALGORITHMS
from hyper_trainers.algorithms.eshyperneat import SIZE_COLUMNS, ESHyperNEAT, ESHyperNEATConfig
from hyper_trainers.cli import main
from hyper_trainers.core.adapter import SubstrateAdapter
from hyper_trainers.core.evolvable_substrate import SearchParams, discover
from hyper_trainers.core.substrate import vivae_substrate
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.evolution.config import TrainConfig

CARTPOLE = SubstrateAdapter.from_env(gym.make("CartPole-v1")).substrate
POLAR = np.stack(
    np.meshgrid(np.linspace(15, 45, 3), np.linspace(-np.pi / 2, np.pi / 2, 5), indexing="ij"),
    axis=-1,
)


def make(seed: int, pop: int = 16, **options) -> ESHyperNEAT:
    config = ESHyperNEATConfig(compatibility_threshold=3.0, **options)
    substrate = ESHyperNEAT.fit(CARTPOLE, config)
    return ESHyperNEAT.create(substrate, config, pop, np.random.default_rng(seed))


def fitness_of(algo: ESHyperNEAT, genomes) -> np.ndarray:
    """A cheap deterministic task: many strong connections into output 0."""
    params = algo.encoding.decode(genomes, ESHyperNEAT.fit(CARTPOLE, algo.config))
    return np.abs(params.w_rec[:, 0]).sum(axis=1) + np.abs(params.w_in[:, 0]).sum(axis=1)


def advance(algo: ESHyperNEAT, generations: int) -> None:
    for _ in range(generations):
        genomes = algo.ask()
        algo.tell(fitness_of(algo, genomes))


def test_registered_with_multineats_defaults():
    entry = ALGORITHMS["eshyperneat"]
    assert entry.Config is ESHyperNEATConfig
    c = ESHyperNEATConfig()
    search = (c.initial_depth, c.max_depth, c.division_threshold, c.variance_threshold)
    assert search == (3, 3, 0.03, 0.03)
    assert (c.band_threshold, c.iteration_level, c.weight_threshold, c.max_weight) == (
        0.3,
        1,
        0.2,
        5.0,
    )
    assert (c.center_x, c.center_y, c.width, c.height, c.cppn_bias) == (0, 0, 2.0, 2.0, 1.0)
    assert c.search() == SearchParams() and c.steps == 3
    assert c.compatibility_threshold == 15.0  # NEAT's options are HyperNEAT's (Table 1)


def test_defaults_are_multineats_own():
    multineat = pytest.importorskip("multineat")
    p, c = multineat.Parameters(), ESHyperNEATConfig()
    assert (p.InitialDepth, p.MaxDepth, p.DivisionThreshold, p.VarianceThreshold) == (
        c.initial_depth,
        c.max_depth,
        c.division_threshold,
        c.variance_threshold,
    )
    assert (p.BandThreshold, p.CPPN_Bias, p.Qtree_X, p.Qtree_Y, p.Leo) == (
        c.band_threshold,
        c.cppn_bias,
        c.center_x,
        c.center_y,
        False,
    )
    # MultiNEAT's code uses Width and Height as half sizes, so its 2.0 searches [-2, 2]²; ours
    # are full sizes (its readme's "total width"): our default 2.0 is its 1.0, [-1, 1]²
    assert (p.Width, p.Height) == (2.0, 2.0) and c.width / 2 == 1.0
    assert multineat.Substrate().m_max_weight_and_bias == c.max_weight


def test_bad_options_name_the_key():
    with pytest.raises(ConfigError, match="max_depth <= 8"):
        TrainConfig.from_dict({"algorithm": {"name": "eshyperneat", "max_depth": 9}})
    with pytest.raises(ConfigError, match="unknown key 'algorithm.depth'"):
        TrainConfig.from_dict({"algorithm": {"name": "eshyperneat", "depth": 4}})
    with pytest.raises(ConfigError, match="algorithm.band_threshold"):
        TrainConfig.from_dict({"algorithm": {"name": "eshyperneat", "band_threshold": "x"}})
    with pytest.raises(ConfigError, match="activation_steps must be at least 1"):
        TrainConfig.from_dict({"algorithm": {"name": "eshyperneat", "activation_steps": 0}})
    config = TrainConfig.from_dict({"algorithm": {"name": "eshyperneat", "iteration_level": 2}})
    assert config.algorithm.options.steps == 4
    assert TrainConfig.from_dict(config.to_dict()) == config
    names = {f.name for f in fields(ESHyperNEATConfig)}
    assert {f.name for f in fields(SearchParams)} <= names


def test_the_runs_substrate_is_the_adapters_inputs_and_outputs():
    fitted = ESHyperNEAT.fit(CARTPOLE, ESHyperNEATConfig(iteration_level=2))
    assert np.array_equal(fitted.input_coords, CARTPOLE.input_coords)
    assert fitted.n_neurons == 2 and fitted.output_indices.tolist() == [0, 1]
    assert np.array_equal(fitted.neuron_coords, CARTPOLE.neuron_coords[CARTPOLE.output_indices])
    assert fitted.activation_steps == 4
    assert [(g.name, len(g)) for g in fitted.groups] == [("input", 8), ("bias", 2)]
    # ViVAE: the sensors' (r, θ) plane; its 3 × 3 layer is left out, the two wheels stay
    vivae = ESHyperNEAT.fit(vivae_substrate(POLAR), ESHyperNEATConfig())
    assert vivae.n_inputs == 15 and vivae.neuron_coords.tolist() == [[0.0, -1.0], [0.0, 1.0]]
    assert vivae.coordinates == "polar"
    assert [(g.name, len(g)) for g in vivae.groups] == [
        ("input", 30),
        ("recurrent", 4),
        ("bias", 2),
    ]


def test_a_genome_decodes_to_what_its_cppn_discovers():
    algo = make(0)
    advance(algo, 3)
    genomes = algo.ask()
    fitted = ESHyperNEAT.fit(CARTPOLE, algo.config)
    params = algo.encoding.decode(genomes, fitted)
    sizes = [d.n_hidden for d in algo.encoding.last[1]]
    assert params.n_neurons == 2 + max(sizes) and max(sizes) > 0
    for p, genome in enumerate(genomes):
        f = algo.encoding.weight_function(genome)
        found = discover(f, fitted.input_coords, fitted.neuron_coords, algo.config.search())
        assert np.count_nonzero(params.w_in[p]) + np.count_nonzero(params.w_rec[p]) == (
            found.n_connections
        )
        assert np.all(params.w_rec[p, 2 + found.n_hidden :] == 0)  # padding has no links
        assert np.all(params.w_rec[p, :, 2 + found.n_hidden :] == 0)
    assert not params.bias.any()


def test_seeded_runs_repeat_learn_and_report_the_networks():
    a, b, c = make(5), make(5), make(6)
    for algo in (a, b, c):
        advance(algo, 6)
    flat = [[json.dumps(g.to_json()) for g in x.ask()] for x in (a, b, c)]
    assert flat[0] == flat[1] != flat[2]
    assert a.best.fitness == b.best.fitness > 0
    m = a.metrics()
    assert set(SIZE_COLUMNS) <= set(m) and m["species"] >= 1
    assert m["hidden_neurons_mean"] > 0 and m["connections_best"] > 0


def test_checkpoint_restore_continues_exactly():
    straight = make(11)
    advance(straight, 8)
    interrupted = make(11)
    advance(interrupted, 3)
    data, arrays = interrupted.checkpoint()
    data = json.loads(json.dumps(data))
    fresh = make(999)
    fresh.restore(data, {k: np.array(v) for k, v in arrays.items()})
    advance(fresh, 5)
    assert [json.dumps(g.to_json()) for g in fresh.ask()] == [
        json.dumps(g.to_json()) for g in straight.ask()
    ]
    assert fresh.best.fitness == straight.best.fitness
    assert fresh.metrics() == straight.metrics()


def test_a_cap_of_hidden_nodes_bounds_the_networks_and_the_memory(tmp_path, capsys):
    algo = make(3, max_hidden=2)
    advance(algo, 2)
    genomes = algo.ask()
    algo.encoding.decode(genomes, ESHyperNEAT.fit(CARTPOLE, algo.config))
    assert all(d.n_hidden <= 2 for d in algo.encoding.last[1])
    assert any(d.over_cap for d in algo.encoding.last[1])
    # the memory check counts the cap: a cap of a billion neurons is refused before running
    out = tmp_path / "run"
    argv = ["--env", "CartPole-v1", "--algo", "eshyperneat", "--set"]
    assert main([*argv, "algorithm.max_hidden=1000000000", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "would need" in err and err.count("\n") == 1 and not out.exists()


def run_cartpole(out, generations, *extra):
    args = ["--env", "CartPole-v1", "--algo", "eshyperneat", "--pop-size", "30", "--seed", "2"]
    assert main([*args, "--generations", str(generations), *extra, "--out", str(out)]) == 0
    return list(csv.DictReader((out / "metrics.csv").open()))


def test_cartpole_improves_and_replays(tmp_path, capsys):
    rows = run_cartpole(tmp_path / "run", 4)
    mean = [float(r["mean_fitness"]) for r in rows]
    assert mean[-1] > 3 * mean[0]  # 30.9 → 188.7 with this seed
    assert float(rows[-1]["best_so_far"]) == 500.0
    assert set(SIZE_COLUMNS) <= set(rows[0]) and float(rows[0]["hidden_neurons_best"]) > 0
    best = json.loads((tmp_path / "run" / "best.json").read_text())
    assert len(best["network"]["w_in"]) > 2  # hidden neurons after the two outputs
    assert best["genotype"]["outputs"] == ["weight"]
    # the replay of the best (decoded alone, unpadded) and of every generation's best
    # (scored padded to its generation's largest network) gives the logged fitness exactly
    for extra in ([], *[["--generation", str(g)] for g in range(4)]):
        capsys.readouterr()
        assert main(["replay", str(tmp_path / "run"), *extra]) == 0
        out = capsys.readouterr().out
        fitness, logged = out.split("fitness ")[1].split()[0], out.split("logged ")[1].split()[0]
        assert fitness == logged, out
    # show draws the discovered substrate and the CPPN
    assert main(["show", str(tmp_path / "run")]) == 0
    printed = capsys.readouterr().out
    assert "network.png" in printed and "network-cppn.png" in printed
    with Image.open(tmp_path / "run" / "network.png") as image:
        pixels = np.asarray(image.convert("RGB"))
    red = (pixels[..., 0] > 150) & (pixels[..., 2] < 90)
    blue = (pixels[..., 2] > 150) & (pixels[..., 0] < 90)
    assert red.sum() > 100 and blue.sum() > 100  # connections of both signs


@pytest.mark.slow
def test_cartpole_is_solved_on_every_seed(tmp_path):
    for seed in range(3):
        out = tmp_path / f"s{seed}"
        argv = ["--env", "CartPole-v1", "--algo", "eshyperneat", "--seed", str(seed)]
        assert main([*argv, "--target", "500", "--generations", "20", "--out", str(out)]) == 0
        rows = list(csv.DictReader((out / "metrics.csv").open()))
        assert float(rows[-1]["best_so_far"]) == 500.0


@requires_vivae
def test_vivae_runs_on_the_polar_plane(tmp_path):
    out = tmp_path / "run"
    args = ["--env", "ViVAE-Road-v0", "--algo", "eshyperneat", "--pop-size", "6"]
    kwargs = ["--set", "env.kwargs={max_episode_steps: 60}"]
    assert main([*args, "--generations", "2", *kwargs, "--out", str(out)]) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["substrate"]["neurons"] == 2 and config["substrate"]["inputs"] == 15
    assert config["substrate"]["activation_steps"] == 3
