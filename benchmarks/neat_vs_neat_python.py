"""Direct NEAT, ours (``--algo neat``) against neat-python 2.x, in one run.

Two tasks, 10 seeds each, both libraries with their default settings:

* **XOR** (the built-in test task, :mod:`hyper_trainers.neat.xor`): fitness 4 − Σ(out − target)²
  over the four cases, solved at 3.9 (neat-python's example threshold); feed-forward genomes.
* **CartPole-v1**: one episode per genome, solved when a genome's return reaches 500. Ours runs
  through the trainer and the env adapter; neat-python's through its ``FeedForwardNetwork`` with
  the same argmax-over-two-outputs action.

neat-python uses its shipped XOR example config (``examples/xor/config-feedforward``, below),
changed only in inputs/outputs and threshold for CartPole; ours uses
:class:`~hyper_trainers.neat.config.NEATConfig`'s defaults (Stanley & Miikkulainen 2002) with
``feed_forward`` on for XOR. Reported: median generations to solve (generation 0 is the initial
population; a run that never solves counts as never), and NEAT bookkeeping time per generation
(everything but fitness evaluation: speciation, reproduction, statistics) at population 100 on
XOR without a stopping threshold.

Run: ``python benchmarks/neat_vs_neat_python.py`` (about ten minutes; ``--help`` for options).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import neat
import numpy as np
from hypergp_paper import train

from hyper_trainers.algorithms.neat import NEAT
from hyper_trainers.neat.config import NEATConfig
from hyper_trainers.neat.xor import XOR_SOLVED, xor_fitness

#: neat-python's examples/xor/config-feedforward (the config its documentation starts from).
NEAT_PYTHON_CONFIG = """
[NEAT]
fitness_criterion     = max
fitness_threshold     = {threshold}
pop_size              = {pop_size}
reset_on_extinction   = False
no_fitness_termination = {no_termination}
seed                  = {seed}

[DefaultGenome]
activation_default      = sigmoid
activation_mutate_rate  = 0.0
activation_options      = sigmoid
aggregation_default     = sum
aggregation_mutate_rate = 0.0
aggregation_options     = sum
bias_init_mean          = 0.0
bias_init_stdev         = 1.0
bias_max_value          = 30.0
bias_min_value          = -30.0
bias_mutate_power       = 0.5
bias_mutate_rate        = 0.7
bias_replace_rate       = 0.1
compatibility_disjoint_coefficient = 1.0
compatibility_weight_coefficient   = 0.5
conn_add_prob           = 0.5
conn_delete_prob        = 0.5
enabled_default         = True
enabled_mutate_rate     = 0.01
feed_forward            = True
initial_connection      = full
node_add_prob           = 0.2
node_delete_prob        = 0.2
num_hidden              = 0
num_inputs              = {inputs}
num_outputs             = {outputs}
response_init_mean      = 1.0
response_init_stdev     = 0.0
response_max_value      = 30.0
response_min_value      = -30.0
response_mutate_power   = 0.0
response_mutate_rate    = 0.0
response_replace_rate   = 0.0
weight_init_mean        = 0.0
weight_init_stdev       = 1.0
weight_max_value        = 30
weight_min_value        = -30
weight_mutate_power     = 0.5
weight_mutate_rate      = 0.8
weight_replace_rate     = 0.1

[DefaultSpeciesSet]
compatibility_threshold = 3.0

[DefaultStagnation]
species_fitness_func = max
max_stagnation       = 20
species_elitism      = 2

[DefaultReproduction]
elitism            = 2
survival_threshold = 0.2
"""

XOR_CASES = [((0.0, 0.0), 0.0), ((0.0, 1.0), 1.0), ((1.0, 0.0), 1.0), ((1.0, 1.0), 0.0)]


def neat_python_config(path: Path, **values: Any) -> neat.Config:
    path.write_text(NEAT_PYTHON_CONFIG.format(**values))
    return neat.Config(
        neat.DefaultGenome,
        neat.DefaultReproduction,
        neat.DefaultSpeciesSet,
        neat.DefaultStagnation,
        str(path),
    )


class Clock(neat.reporting.BaseReporter):
    """Per generation: total time from start to end of generation, minus evaluation time."""

    def __init__(self) -> None:
        self.evaluating = 0.0
        self.bookkeeping: list[float] = []
        self.solved: int | None = None

    def start_generation(self, generation: int) -> None:
        self._start, self.evaluating, self.generation = time.perf_counter(), 0.0, generation

    def end_generation(self, config: Any, population: Any, species: Any) -> None:
        self.bookkeeping.append(time.perf_counter() - self._start - self.evaluating)

    def found_solution(self, config: Any, generation: int, best: Any) -> None:
        self.solved = generation


def neat_python_xor(seed: int, pop_size: int, generations: int, stop: bool, tmp: Path) -> Clock:
    config = neat_python_config(
        tmp / "xor.cfg",
        threshold=XOR_SOLVED,
        pop_size=pop_size,
        no_termination=not stop,
        seed=seed,
        inputs=2,
        outputs=1,
    )
    clock = Clock()

    def evaluate(genomes: list[tuple[int, Any]], config: neat.Config) -> None:
        start = time.perf_counter()
        for _, genome in genomes:
            net = neat.nn.FeedForwardNetwork.create(genome, config)
            genome.fitness = 4.0 - sum((net.activate(x)[0] - t) ** 2 for x, t in XOR_CASES)
        clock.evaluating += time.perf_counter() - start

    population = neat.Population(config, seed=seed)
    population.add_reporter(clock)
    population.run(evaluate, generations)
    return clock


def neat_python_cartpole(seed: int, generations: int, tmp: Path) -> int | None:
    config = neat_python_config(
        tmp / "cartpole.cfg",
        threshold=500,
        pop_size=150,
        no_termination=False,
        seed=seed,
        inputs=4,
        outputs=2,
    )
    env = gym.make("CartPole-v1")
    clock = Clock()
    counter = {"generation": 0}

    def evaluate(genomes: list[tuple[int, Any]], config: neat.Config) -> None:
        for i, (_, genome) in enumerate(genomes):
            net = neat.nn.FeedForwardNetwork.create(genome, config)
            obs, _ = env.reset(seed=seed * 1_000_003 + counter["generation"] * 1000 + i)
            total, done = 0.0, False
            while not done:
                action = int(np.argmax(net.activate(obs)))
                obs, reward, terminated, truncated, _ = env.step(action)
                total += float(reward)
                done = terminated or truncated
            genome.fitness = total
        counter["generation"] += 1

    population = neat.Population(config, seed=seed)
    population.add_reporter(clock)
    population.run(evaluate, generations)
    env.close()
    return clock.solved


def ours_xor(seed: int, pop_size: int, generations: int, stop: bool) -> tuple[int | None, list]:
    algo = NEAT.for_io(2, 1, NEATConfig(feed_forward=True), pop_size, np.random.default_rng(seed))
    bookkeeping, solved = [], None
    for generation in range(generations):
        start = time.perf_counter()
        genomes = algo.ask()
        asked = time.perf_counter()
        fitness = xor_fitness(genomes)
        evaluated = time.perf_counter()
        algo.tell(fitness)
        bookkeeping.append((asked - start) + (time.perf_counter() - evaluated))
        if solved is None and fitness.max() >= XOR_SOLVED:
            solved = generation
            if stop:
                break
    return solved, bookkeeping


def ours_cartpole(seed: int, generations: int) -> int | None:
    _, result, _ = train("CartPole-v1", {"name": "neat"}, seed, generations, target=500)
    return result.records[-1].generation if result.stop_reason == "target_fitness" else None


def median(hits: list[int | None]) -> str:
    values = sorted(float("inf") if h is None else h for h in hits)
    m = statistics.median(values)
    return "never" if m == float("inf") else f"{m:g}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--generations", type=int, default=300, help="cap per run (300)")
    p.add_argument("--timing-seeds", type=int, default=3)
    p.add_argument("--timing-generations", type=int, default=100)
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/neat_vs_neat_python"))
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    tmp = args.out
    results: dict[str, Any] = {"xor": {}, "cartpole": {}, "bookkeeping": {}}
    seeds = range(args.seeds)
    results["xor"]["ours"] = [ours_xor(s, 150, args.generations, True)[0] for s in seeds]
    print("xor ours", results["xor"]["ours"], flush=True)
    results["xor"]["neat-python"] = [
        neat_python_xor(s, 150, args.generations, True, tmp).solved for s in seeds
    ]
    print("xor neat-python", results["xor"]["neat-python"], flush=True)
    results["cartpole"]["ours"] = [ours_cartpole(s, args.generations) for s in seeds]
    print("cartpole ours", results["cartpole"]["ours"], flush=True)
    results["cartpole"]["neat-python"] = [
        neat_python_cartpole(s, args.generations, tmp) for s in seeds
    ]
    print("cartpole neat-python", results["cartpole"]["neat-python"], flush=True)
    timing = {"ours": [], "neat-python": []}
    for s in range(args.timing_seeds):
        timing["ours"] += ours_xor(s, 100, args.timing_generations, False)[1]
        timing["neat-python"] += neat_python_xor(
            s, 100, args.timing_generations, False, tmp
        ).bookkeeping
    results["bookkeeping"] = {k: 1000 * statistics.mean(v) for k, v in timing.items()}
    (tmp / "xor.cfg").unlink(missing_ok=True)
    (tmp / "cartpole.cfg").unlink(missing_ok=True)
    (args.out / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    lines = [
        "| task | library | median generations to solve | solved runs | per run |",
        "|---|---|---|---|---|",
    ]
    for task in ("xor", "cartpole"):
        for lib, hits in results[task].items():
            solved = sum(h is not None for h in hits)
            per_run = " ".join("–" if h is None else str(h) for h in hits)
            lines.append(f"| {task} | {lib} | {median(hits)} | {solved}/{len(hits)} | {per_run} |")
    b = results["bookkeeping"]
    lines += [
        "",
        "| NEAT bookkeeping per generation (XOR, population 100, "
        f"{args.timing_seeds} seeds × {args.timing_generations} generations) | ms |",
        "|---|---|",
        *(f"| {lib} | {ms:.2f} |" for lib, ms in b.items()),
    ]
    (args.out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
