"""``--algo random``: fresh draws from an initializer each generation, the best kept."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from hyper_testing import metrics

from hyper_trainers.algorithms import ALGORITHMS, CMAES, CMAESConfig, HyperGP, HyperGPConfig
from hyper_trainers.algorithms.hyperneat import HyperNEAT, HyperNEATConfig
from hyper_trainers.algorithms.random_search import (
    INITIALIZERS,
    RandomSearch,
    RandomSearchConfig,
)
from hyper_trainers.cli import main
from hyper_trainers.core import layouts
from hyper_trainers.core.substrate import layered_substrate

SUBSTRATE = layered_substrate(layouts.line(4, -1), layouts.line(2, 1), layouts.line(3, 0))
CARTPOLE = "--env CartPole-v1 --algo random --pop-size 6 --seed 3 --evaluator serial".split()
GENERATIONS = 4


def random_search(initializer: str, seed: int = 0, pop_size: int = 6, **options) -> RandomSearch:
    config = RandomSearchConfig(initializer=initializer, **options)
    return RandomSearch.create(SUBSTRATE, config, pop_size, np.random.default_rng(seed))


def same(a: list, b: list, encoding) -> bool:
    """Equal genotypes, compared as the run folder writes them."""
    return json.dumps([encoding.to_json(g) for g in a]) == json.dumps(
        [encoding.to_json(g) for g in b]
    )


def run(args: list[str], out: Path, generations: int = GENERATIONS) -> Path:
    assert main([*args, "--generations", str(generations), "--out", str(out)]) == 0
    return out


def population(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    with np.load(folder / "population.npz") as npz:
        return npz["fitness"], npz["generation"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """A 4-generation CartPole run per initializer."""
    folder = tmp_path_factory.mktemp("random")
    return {
        name: run([*CARTPOLE, "--set", f"algorithm.initializer={name}"], folder / name)
        for name in INITIALIZERS
    }


# -- generation 0 is the initializer's algorithm's ------------------------------------------


@pytest.mark.parametrize(
    ("initializer", "algorithm", "config"),
    [("hypergp", HyperGP, HyperGPConfig(max_depth=4)), ("hyperneat", HyperNEAT, HyperNEATConfig())],
)
def test_generation_0_is_the_algorithms_generation_0(initializer, algorithm, config):
    options = {"max_depth": 4} if initializer == "hypergp" else {}
    for seed in range(3):
        ours = random_search(initializer, seed, pop_size=20, **options)
        theirs = algorithm.create(SUBSTRATE, config, 20, np.random.default_rng(seed))
        drawn, reference = ours.ask(), theirs.ask()
        assert same(drawn, reference, theirs.encoding)
        a, b = ours.encoding.decode(drawn, SUBSTRATE), theirs.encoding.decode(reference, SUBSTRATE)
        np.testing.assert_array_equal(a.w_in, b.w_in)
        np.testing.assert_array_equal(a.bias, b.bias)


def test_direct_generation_0_is_cmaes_generation_0():
    """The same normal draws scaled by CMA-ES's sigma0; cma stretches coordinate i of its first
    sample by 1 + O(10⁻⁵·i) to break the symmetry of its initial covariance, nothing more."""
    n = SUBSTRATE.n_parameters
    for sigma in (None, 0.2):
        options = {} if sigma is None else {"sigma": sigma}
        drawn = np.array(random_search("direct", 5, pop_size=8, **options).ask())
        cma = CMAES(n, CMAESConfig(sigma0=sigma or 0.5), 8, np.random.default_rng(5))
        np.testing.assert_allclose(drawn, np.array(cma.ask()), rtol=1e-3)
        z = np.random.default_rng(5).standard_normal((8, n))
        np.testing.assert_array_equal(drawn, (sigma or 0.5) * z)


@pytest.mark.parametrize("initializer", ["hypergp", "hyperneat"])
def test_a_runs_generation_0_is_the_algorithms(initializer, tmp_path):
    """Through the whole run path (seeded Generator, decoding, evaluation): the population
    fitness of generation 0 is the algorithm's own run's."""
    seed = ["--env", "CartPole-v1", "--pop-size", "6", "--seed", "8", "--evaluator", "serial"]
    mine = run([*seed, "--algo", "random", "--set", f"algorithm.initializer={initializer}"],
               tmp_path / "random", 1)  # fmt: skip
    theirs = run([*seed, "--algo", initializer], tmp_path / initializer, 1)
    np.testing.assert_array_equal(population(mine)[0], population(theirs)[0])
    assert metrics(mine)[0] == {
        k: v for k, v in metrics(theirs)[0].items() if k in metrics(mine)[0]
    }


@pytest.mark.parametrize("initializer", list(INITIALIZERS))
def test_generations_are_one_stream_of_initial_draws(initializer):
    """k generations of P draws are the first k·P draws of the initializer: population.npz of a
    random run is one sample of the initializer's generation 0, whatever the population size."""
    small, large = random_search(initializer, 2, pop_size=5), random_search(initializer, 2, 15)
    drawn = []
    for _ in range(3):
        drawn += small.ask()
        small.tell(np.zeros(5))
    assert same(drawn, large.ask(), small.encoding)


# -- pure random search ----------------------------------------------------------------------


@pytest.mark.parametrize("initializer", list(INITIALIZERS))
def test_draws_do_not_depend_on_what_was_told(initializer):
    a, b = random_search(initializer, 4), random_search(initializer, 4)
    rng = np.random.default_rng(0)
    for g in range(4):
        ga, gb = a.ask(), b.ask()
        assert same(ga, gb, a.encoding)
        a.tell(rng.normal(size=6))
        b.tell(np.full(6, np.nan) if g % 2 else -np.arange(6.0))
    assert a.best.fitness != b.best.fitness


def test_the_best_is_the_best_of_every_draw_so_far():
    algo, rng = random_search("direct", 1), np.random.default_rng(1)
    told, drawn = [], []
    for _ in range(8):
        drawn += algo.ask()
        fitness = rng.normal(size=6)
        fitness[rng.integers(6)] = np.nan  # ranks last
        told += list(fitness)
        algo.tell(fitness)
        i = int(np.nanargmax(told))
        assert algo.best.fitness == told[i]
        assert (algo.best.generation, algo.best.index) == divmod(i, 6)
        np.testing.assert_array_equal(algo.best.genotype, drawn[i])


@pytest.mark.parametrize("initializer", ["hypergp", "direct"])
def test_same_seed_same_draws_other_seed_other_draws(initializer):
    one, again, other = (random_search(initializer, s) for s in (7, 7, 8))
    assert same(one.ask(), again.ask(), one.encoding)
    assert not same(random_search(initializer, 7).ask(), other.ask(), one.encoding)


def test_same_seed_same_run_serial_or_parallel(runs, tmp_path):
    parallel = [a if a != "serial" else "process" for a in CARTPOLE]
    args = [*parallel, "--workers", "2", "--set", "algorithm.initializer=hypergp"]
    assert metrics(run(args, tmp_path / "process")) == metrics(runs["hypergp"])
    other = [a if a != "3" else "4" for a in CARTPOLE]
    assert metrics(run(other, tmp_path / "seed-4")) != metrics(runs["hypergp"])


# -- runs: CartPole with each initializer, resumed, replayed, shown -----------------------------


@pytest.mark.parametrize("initializer", list(INITIALIZERS))
def test_each_initializer_trains_cartpole(runs, initializer):
    folder = runs[initializer]
    rows = metrics(folder)
    fitness, generation = population(folder)
    assert len(rows) == GENERATIONS and len(fitness) == 6 * GENERATIONS
    assert generation.tolist() == np.repeat(np.arange(GENERATIONS), 6).tolist()
    # best so far never decreases and is the best of every draw up to that generation
    best_per_generation = [fitness[generation == g].max() for g in range(GENERATIONS)]
    best_so_far = [float(r["best_so_far"]) for r in rows]
    assert best_so_far == np.maximum.accumulate(best_per_generation).tolist()
    best = json.loads((folder / "best.json").read_text())
    assert best["fitness"] == fitness.max()
    state = json.loads((folder / "state.json").read_text())["algorithm"]
    assert state["initializer"] == initializer and state["draws"] == 6 * GENERATIONS
    config = json.loads((folder / "config.json").read_text())["config"]["algorithm"]
    assert (config["initializer"], config["pop_size"]) == (initializer, 6)


@pytest.mark.parametrize("initializer", list(INITIALIZERS))
def test_resume_gives_the_uninterrupted_run(runs, initializer, tmp_path):
    args = [*CARTPOLE, "--set", f"algorithm.initializer={initializer}"]
    part = run(args, tmp_path / "part", 2)
    assert main(["--resume", str(part), "--generations", str(GENERATIONS)]) == 0
    whole = runs[initializer]
    assert metrics(part) == metrics(whole)
    assert (part / "best.json").read_text() == (whole / "best.json").read_text()
    for a, b in zip(population(part), population(whole), strict=True):
        np.testing.assert_array_equal(a, b)
    checkpoint = json.loads((part / "checkpoint.json").read_text())
    assert checkpoint["algorithm"]["algorithm"]["initializer"] == initializer


def test_a_checkpoint_of_another_initializer_is_refused():
    a = random_search("hypergp")
    a.tell(np.zeros(len(a.ask())))
    data, arrays = a.checkpoint()
    data = json.loads(json.dumps(data))
    with pytest.raises(ValueError, match="field 'algorithm.best' does not fit this run"):
        random_search("direct").restore(data, arrays)
    data["algorithm"]["initializer"] = "hyperneat"  # its best is a HyperGP individual still
    with pytest.raises(ValueError, match="initializer 'hyperneat', this run from 'hypergp'"):
        random_search("hypergp").restore(data, arrays)


def replayed(capsys, *argv: str) -> tuple[float, float]:
    capsys.readouterr()
    assert main(["replay", *argv]) == 0
    match = re.search(r"fitness (\S+) over .*; logged (\S+)", capsys.readouterr().out)
    assert match
    return float(match[1]), float(match[2])


@pytest.mark.parametrize("initializer", list(INITIALIZERS))
def test_replay_every_generation(runs, initializer, capsys):
    folder = runs[initializer]
    fitness, logged = replayed(capsys, str(folder))
    assert fitness == logged == json.loads((folder / "best.json").read_text())["fitness"]
    for g in range(GENERATIONS):
        fitness, logged = replayed(capsys, str(folder), "--generation", str(g))
        saved = json.loads((folder / "generations" / f"{g:06d}.json").read_text())
        assert fitness == logged == saved["fitness"]


@pytest.mark.parametrize(
    ("initializer", "printed", "pictures"),
    [
        ("hypergp", "f_input = ", ["network.png", "network-formulas.png"]),
        ("hyperneat", "picture", ["network.png", "network-cppn.png"]),
        ("direct", "direct encoding", ["network.png"]),
    ],
)
def test_show(runs, initializer, printed, pictures, capsys, tmp_path):
    out = tmp_path / "network.png"
    capsys.readouterr()
    assert main(["show", str(runs[initializer]), "--generation", "1", "--out", str(out)]) == 0
    assert printed in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(pictures)


def test_plot_convergence_and_population(runs, tmp_path):
    for extra in ([], ["--population"]):
        out = tmp_path / f"plot{len(extra)}.png"
        assert main(["plot", str(runs["hyperneat"]), *extra, "--out", str(out)]) == 0
        assert out.stat().st_size > 10_000


def test_the_end_of_run_print_describes_the_best(tmp_path, capsys):
    run([*CARTPOLE, "--set", "algorithm.initializer=hypergp"], tmp_path / "run", 1)
    assert "f_input = " in capsys.readouterr().out


# -- options ----------------------------------------------------------------------------------


def test_defaults_are_the_initializers_algorithms():
    sizes = SUBSTRATE.sizes
    assert RandomSearch.plan(sizes, RandomSearchConfig(), None).batch == 50  # HyperGP's
    neat = RandomSearchConfig(initializer="hyperneat")
    assert RandomSearch.plan(sizes, neat, None).batch == 100  # HyperNEAT's Table 1
    direct = RandomSearchConfig(initializer="direct")
    assert RandomSearch.plan(sizes, direct, None) == CMAES.plan(sizes, CMAESConfig(), None)
    assert RandomSearch.plan(sizes, direct, 9).pop_size == 9
    assert RandomSearchConfig().settings() == HyperGPConfig()
    assert RandomSearchConfig(initializer="hyperneat").settings() == HyperNEATConfig()
    assert direct.settings() == CMAESConfig().sigma0
    assert ALGORITHMS["random"].Config is RandomSearchConfig


@pytest.mark.parametrize(
    ("sets", "message"),
    [
        (["initializer=nope"], "initializer 'nope'; choose one of hypergp, hyperneat, direct"),
        (["initializer=direct", "sigma=0"], "sigma must be positive, got 0.0"),
        (["initializer=direct", "sigma=-1"], "sigma must be positive, got -1.0"),
        (["sigma=1"], "sigma is an option of the direct initializer, not of hypergp (which reads"),
        (["initializer=hyperneat", "max_depth=2"], "max_depth is an option of the hypergp"),
        (["initializer=hyperneat", "functions=[sin]"], "functions is an option of the hypergp"),
        (["initializer=direct", "weight_amplitude=1"], "weight_amplitude is an option of the"),
        (["functions=[add, nope]"], "unknown GP function 'nope'"),
        (["initializer=hyperneat", "output_amplitude=0"], "output_amplitude must be positive"),
        (["offspring=4"], "unknown key 'algorithm.offspring'; allowed keys for 'random'"),
    ],
)  # fmt: skip
def test_bad_options_are_one_line_errors(sets, message, tmp_path, capsys):
    args = [*CARTPOLE, "--generations", "1", "--out", str(tmp_path / "run")]
    for item in sets:
        args += ["--set", f"algorithm.{item}"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "run").exists()


def test_options_of_the_chosen_initializer_reach_its_draws():
    deep = random_search("hypergp", 0, pop_size=30, max_depth=5).ask()
    assert max(ind.depth for ind in deep) == 5
    small = random_search("hyperneat", 0, weight_amplitude=0.1).ask()
    assert max(np.abs(g.weights).max() for g in small) <= 0.1
    wide = np.array(random_search("direct", 0, pop_size=50, sigma=10.0).ask())
    assert 8 < wide.std() < 12


# -- studies ----------------------------------------------------------------------------------


def test_a_study_setting_with_an_env_step_budget(tmp_path):
    study = {
        "name": "random",
        "env": "CartPole-v1",
        "seeds": 2,
        "settings": [
            {
                "name": "random-gp",
                "algorithm": {"name": "random", "initializer": "hypergp", "pop_size": 6},
                "env_steps": 300,
            }
        ],
    }
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(study))
    out = tmp_path / "out"
    assert main(["study", str(path), "--out", str(out), "--no-progress"]) == 0
    for seed in range(2):
        folder = out / "runs" / "random-gp" / f"seed-{seed}"
        steps = [int(r["env_steps"]) for r in metrics(folder)]
        assert steps[-1] >= 300 > (steps[-2] if len(steps) > 1 else 0)
        fitness, _ = population(folder)
        assert len(fitness) == 6 * len(steps)
        config = json.loads((folder / "config.json").read_text())["config"]
        assert config["algorithm"]["initializer"] == "hypergp" and config["seed"] == seed
