"""The link-expression output (``algorithm.leo``) of HyperNEAT and ES-HyperNEAT: its options, the
CPPNs it builds (the locality seed included), saved genotypes, checkpoints and a run from the CLI.
The phenotypes are checked against MultiNEAT's in tests/hyper_trainers/neat/test_neat_cppn.py
(HyperNEAT) and tests/hyper_trainers/core/test_evolvable_substrate.py (ES-HyperNEAT)."""

from __future__ import annotations

import csv
import json

import gymnasium as gym
import numpy as np
import pytest
from PIL import Image

from hyper_trainers.algorithms.eshyperneat import ESHyperNEAT, ESHyperNEATConfig
from hyper_trainers.algorithms.hyperneat import (
    CPPN_INPUTS,
    HyperNEAT,
    HyperNEATConfig,
    cppn_genomes,
)
from hyper_trainers.cli import main
from hyper_trainers.core.adapter import SubstrateAdapter
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.evolution.config import TrainConfig
from hyper_trainers.neat.activations import OUTPUT_FUNCTION
from hyper_trainers.neat.cppn import FeedForward
from hyper_trainers.neat.genes import NodeKind
from hyper_trainers.neat.operators import GenomeSpec

CARTPOLE = SubstrateAdapter.from_env(gym.make("CartPole-v1")).substrate
KINDS = {"hyperneat": (HyperNEAT, HyperNEATConfig), "eshyperneat": (ESHyperNEAT, ESHyperNEATConfig)}
#: where the seed's gauss(x1 − x2) = e^(−2.5 (x1 − x2)²) exceeds 0.5
NEAR = float(np.sqrt(np.log(2) / 2.5))


def make(kind: str, seed: int, pop: int = 12, **options):
    cls, config_cls = KINDS[kind]
    config = config_cls(compatibility_threshold=3.0, **options)
    return cls.create(cls.fit(CARTPOLE, config), config, pop, np.random.default_rng(seed))


def advance(algo, generations: int) -> None:
    """A cheap deterministic task: strong connections into output 0."""
    substrate = type(algo).fit(CARTPOLE, algo.config)
    for _ in range(generations):
        params = algo.encoding.decode(algo.ask(), substrate)
        algo.tell(np.abs(params.w_in[:, 0]).sum(axis=1) + np.abs(params.w_rec[:, 0]).sum(axis=1))


def flat(genomes) -> list[str]:
    return [json.dumps(g.to_json()) for g in genomes]


def test_the_options_and_multineats_defaults():
    for _, config_cls in KINDS.values():
        c = config_cls()
        assert (c.leo, c.leo_threshold, c.leo_seed) == (False, 0.1, False)
    multineat = pytest.importorskip("multineat")
    p = multineat.Parameters()
    assert (p.Leo, p.LeoThreshold, p.LeoSeed) == (False, 0.1, False)


@pytest.mark.parametrize("name", sorted(KINDS))
def test_bad_options_name_the_key(name):
    def load(**options):
        return TrainConfig.from_dict({"algorithm": {"name": name, **options}})

    with pytest.raises(ConfigError, match=r"leo_threshold must lie in \[0, 1\)"):
        load(leo=True, leo_threshold=1.0)
    with pytest.raises(ConfigError, match="leo_seed .* needs leo: true"):
        load(leo_seed=True)
    with pytest.raises(ConfigError, match="algorithm.leo"):
        load(leo="yes")
    config = load(leo=True, leo_seed=True, leo_threshold=0.5)
    assert TrainConfig.from_dict(config.to_dict()) == config


def test_without_leo_the_cppns_are_as_before():
    # the spec of before LEO: no step, no seed, every output the bipolar sigmoid
    spec, encoding = cppn_genomes(CARTPOLE, HyperNEATConfig())
    functions = tuple(HyperNEATConfig().functions)
    names = tuple(dict.fromkeys((OUTPUT_FUNCTION, *functions)))
    assert spec == GenomeSpec(CPPN_INPUTS, 2, names, OUTPUT_FUNCTION, functions)
    assert encoding.outputs == ("input", "bias") and encoding.link_mappings(CARTPOLE) == {}
    es = make("eshyperneat", 0)
    assert es.search.spec == GenomeSpec(CPPN_INPUTS, 1, names, OUTPUT_FUNCTION, functions)


@pytest.mark.parametrize("name", sorted(KINDS))
def test_the_seeded_cppn_expresses_only_links_between_near_x(name):
    algo = make(name, 1, leo=True, leo_seed=True)
    spec = algo.search.spec
    n_weights = spec.n_outputs - 1  # CartPole has one group of links: one LEO
    gauss, leo = spec.first_hidden_key, CPPN_INPUTS + 1 + n_weights
    assert spec.first_free_key == gauss + 1 == algo.search.tracker.next_node
    genomes = algo.ask()
    first = genomes[0]
    hidden = first.nodes[first.kinds == NodeKind.HIDDEN].tolist()
    assert hidden == [gauss] and first.functions[first.activations[-1]] == "gauss"
    links = {(s, t): w for s, t, w in zip(first.sources, first.targets, first.weights, strict=True)}
    assert (links[0, gauss], links[2, gauss], links[gauss, leo]) == (1.0, -1.0, 1.0)
    assert [links[i, leo] for i in range(CPPN_INPUTS + 1)] == [0.0] * CPPN_INPUTS + [-0.5]
    assert first.n_connections == spec.n_full_links + 3
    # the weight outputs' links are random and differ between genomes; the seed's do not
    assert len({g.weights[0] for g in genomes}) == len(genomes)
    # every seeded CPPN's LEO fires exactly where |x1 − x2| < 0.53
    points = np.random.default_rng(0).uniform(-1, 1, (2000, 4))
    points = points[np.abs(np.abs(points[:, 0] - points[:, 2]) - NEAR) > 1e-6]
    for g in genomes:
        fired = FeedForward(g)(points)[:, leo - CPPN_INPUTS - 1]
        assert np.array_equal(fired, (np.abs(points[:, 0] - points[:, 2]) < NEAR).astype(float))


def test_hyperneat_decodes_the_seed_to_local_links():
    algo = make("hyperneat", 2, leo=True, leo_seed=True)
    params = algo.encoding.decode(algo.ask(), CARTPOLE)
    group = CARTPOLE.group("input")
    dx = np.abs(np.diff(CARTPOLE.query_coords("input")[:, [0, 2]], axis=1))[:, 0]
    weights = params.w_in[:, group.targets, group.sources]
    assert np.all(weights[:, dx >= NEAR] == 0) and np.all(weights[:, dx < NEAR] != 0)
    assert 0 < np.count_nonzero(dx < NEAR) < dx.size  # some links near, some far


@pytest.mark.parametrize("name", sorted(KINDS))
def test_a_cppn_of_another_kind_of_run_is_refused(name):
    with_leo, without = make(name, 3, leo=True), make(name, 3)
    genome = with_leo.ask()[0]
    saved = with_leo.encoding.to_json(genome)
    assert saved["outputs"][-1].startswith("leo")
    assert flat([with_leo.genotype_from_json(saved)]) == flat([genome])
    with pytest.raises(ValueError, match=r"this run's CPPNs have \d .*algorithm.leo"):
        without.genotype_from_json(saved)
    with pytest.raises(ValueError, match="algorithm.leo"):
        with_leo.genotype_from_json(without.encoding.to_json(without.ask()[0]))
    # the names alone are checked too: the same number of outputs, named otherwise
    renamed = {**saved, "outputs": saved["outputs"][::-1]}
    with pytest.raises(ValueError, match="algorithm.leo"):
        with_leo.genotype_from_json(renamed)


@pytest.mark.parametrize("name", sorted(KINDS))
def test_checkpoint_restore_continues_exactly(name):
    options = {"leo": True, "leo_seed": True}
    straight = make(name, 11, **options)
    advance(straight, 6)
    interrupted = make(name, 11, **options)
    advance(interrupted, 2)
    data, arrays = interrupted.checkpoint()
    fresh = make(name, 999, **options)
    fresh.restore(json.loads(json.dumps(data)), {k: np.array(v) for k, v in arrays.items()})
    advance(fresh, 4)
    assert flat(fresh.ask()) == flat(straight.ask())
    assert fresh.best.fitness == straight.best.fitness
    assert fresh.metrics() == straight.metrics()


@pytest.mark.parametrize("name", sorted(KINDS))
def test_a_run_with_leo_from_the_cli_replays_and_shows(tmp_path, name, capsys):
    out = tmp_path / name
    args = ["--env", "CartPole-v1", "--algo", name, "--pop-size", "10", "--seed", "1"]
    leo = ["--set", "algorithm.leo=true", "--set", "algorithm.leo_seed=true"]
    assert main([*args, "--generations", "3", *leo, "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert len(rows) == 3 and float(rows[-1]["best_so_far"]) > 0
    best = json.loads((out / "best.json").read_text())
    expected = ["weight", "leo"] if name == "eshyperneat" else ["input", "bias", "leo_input"]
    assert best["genotype"]["outputs"] == expected
    capsys.readouterr()
    assert main(["replay", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed.split("fitness ")[1].split()[0] == printed.split("logged ")[1].split()[0]
    assert main(["show", str(out)]) == 0
    assert "network-cppn.png" in capsys.readouterr().out
    with Image.open(out / "network-cppn.png") as image:
        assert min(image.size) > 100
    # resumed to 5 generations: the same as a straight run of 5
    straight = tmp_path / "straight"
    assert main([*args, "--generations", "5", *leo, "--out", str(straight)]) == 0
    assert main(["--resume", str(out), "--generations", "5"]) == 0
    lines = [(p / "metrics.csv").read_text().splitlines() for p in (out, straight)]
    column = lines[0][0].split(",").index("best_fitness")
    assert [r.split(",")[column] for r in lines[0]] == [r.split(",")[column] for r in lines[1]]
