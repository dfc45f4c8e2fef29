"""The paper's HyperGP comparison (§4.1-4.2) on ViVAE-Road-v0: mutation only vs crossover.

10 seeds of each setting (mutation only; recombination 0.75 / mutation 0.25), 50 generations,
the paper's substrate, population 50, depth 3, serial batched evaluation (one vector env for
the whole batch). Writes, into ``--out``:

* ``runs.csv``: per run, the generation the best fitness first reached the target (0.83), the
  final best fitness and the wall time per generation;
* ``curves.csv``: best fitness so far per run and generation (the paper's Fig. 3a / 4a);
* ``best.json``: every run's best individual (formulas and trees, its generation and index);
* ``runs/<setting>/seed<k>/``: each run's best as a run folder (``config.json``, ``best.json``)
  that ``hyper-train replay`` and ``hyper_trainers.load_policy`` load; ``--export`` writes them
  for a result already in ``--out`` (from its ``best.json`` and ``runs.csv``), training nothing;
* ``summary.md``: the table for docs/hypergp.md; ``convergence.png``: the curves.

Run: ``nohup python benchmarks/hypergp_paper.py > hypergp_paper.log 2>&1 &``
(``--help`` for options); replay a run: ``hyper-train replay
benchmarks/results/hypergp_paper/runs/mutation-only/seed0``. Render a controller's path with
``examples/hypergp_trajectory.py``.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from hyper_trainers.core.trainer import Trainer
from hyper_trainers.evolution.config import TrainConfig
from hyper_trainers.evolution.prepare import prepare
from hyper_trainers.runs.atomic import atomic_write_json
from hyper_trainers.runs.folder import best_document
from hyper_trainers.study.summaries import first_reaching, median_or_never

SETTINGS: dict[str, dict[str, float]] = {
    "mutation only": {"mutation_probability": 1.0, "recombination_probability": 0.0},
    "crossover 0.75 / mutation 0.25": {
        "mutation_probability": 0.25,
        "recombination_probability": 0.75,
    },
}

#: The paper's numbers (§4.1, §4.2): median generation to 0.83, runs reaching it, mean final best.
PAPER = {
    "mutation only": ("20", "10/10", "0.875"),
    "crossover 0.75 / mutation 0.25": ("n/a (slower)", "7/10", "0.82"),
}


def paper_parser(doc: str, generations: int, out: str, example: str) -> argparse.ArgumentParser:
    """The options both paper benchmarks take (seeds, generations, target, env, --set, --out)."""
    p = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=10, help="runs per setting (10)")
    p.add_argument(
        "--generations", type=int, default=generations, help=f"generations per run ({generations})"
    )
    p.add_argument("--target", type=float, default=0.83, help="the paper's target fitness")
    p.add_argument("--env", default="ViVAE-Road-v0")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"extra algorithm option for every run, e.g. {example}",
    )
    p.add_argument("--out", type=Path, default=Path(out))
    p.add_argument(
        "--export",
        action="store_true",
        help="write the run folders of the result in --out (its best.json, runs.csv) and stop",
    )
    return p


def parse_args() -> argparse.Namespace:
    return paper_parser(
        __doc__, 50, "benchmarks/results/hypergp_paper", "offspring=25"
    ).parse_args()


def run_config(
    env: str, algorithm: dict[str, Any], seed: int, generations: int, **settings: Any
) -> TrainConfig:
    """One run's config: the CLI's defaults and any other top-level ``settings``."""
    return TrainConfig.from_dict(
        {
            "env": {"id": env},
            "algorithm": algorithm,
            "generations": generations,
            "seed": seed,
            "out": "unused",
            **settings,
        }
    )


def train(
    env: str, algorithm: dict[str, Any], seed: int, generations: int, **settings: Any
) -> tuple[Any, Any, float]:
    """One run with the CLI's defaults (and any other top-level ``settings``, e.g. ``target``):
    (prepared parts, TrainResult, seconds per generation)."""
    prepared = prepare(run_config(env, algorithm, seed, generations, **settings))
    evaluator = prepared.make_evaluator()
    try:
        trainer = Trainer(
            prepared.algorithm, evaluator, prepared.adapter.substrate, prepared.budget, seed
        )
        start = time.perf_counter()
        result = trainer.run()
        elapsed = time.perf_counter() - start
    finally:
        evaluator.close()
    return prepared, result, elapsed / len(result.records)


def run_one(env: str, options: dict[str, Any], seed: int, generations: int) -> dict[str, Any]:
    prepared, result, seconds = train(env, {"name": "hypergp", **options}, seed, generations)
    assert result.best is not None
    return {
        "curve": [r.best_so_far for r in result.records],
        "size": [r.extra["tree_size_mean"] for r in result.records],
        "seconds_per_generation": seconds,
        "best": prepared.algorithm.encoding.to_json(result.best.genotype),
        "best_fitness": result.best.fitness,
        "best_generation": result.best.generation,
        "best_index": result.best.index,
    }


def write_run_folder(folder: Path, config: TrainConfig, best: dict[str, Any]) -> None:
    """A run folder of one run's best that replay and ``load_policy`` load: ``config.json`` as
    the run's own would hold, ``best.json`` from ``best`` (``genotype``, ``fitness``,
    ``generation``, ``index``; an ``index`` of None, unrecorded, is written as 0 and said)."""
    prepared = prepare(config)
    algorithm, index = prepared.algorithm, best["index"]
    note = {} if index is not None else {"note": "index not recorded: episode seeds of index 0"}
    document = best_document(
        algorithm.encoding,
        prepared.adapter.substrate,
        algorithm.genotype_from_json(best["genotype"]),
        best["fitness"],
        best["generation"],
        index or 0,
        env=config.env.id,
        algorithm=config.algorithm.name,
        fitness_measure=config.env.fitness,
        seed=config.seed,
        **note,
    )
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_json(folder / "config.json", prepared.config_json())
    atomic_write_json(folder / "best.json", document)


def write_run_folders(
    args: argparse.Namespace, extra: dict[str, Any], best: dict[str, list[dict[str, Any]]]
) -> None:
    """``runs/<setting>/seed<k>/`` of every run in ``best`` (best.json's settings)."""
    for name, runs in best.items():
        slug = "-".join(name.replace("/", " ").split())
        for run in runs:
            algorithm = {"name": "hypergp", **SETTINGS[name], **extra}
            config = run_config(args.env, algorithm, run["seed"], args.generations)
            write_run_folder(args.out / "runs" / slug / f"seed{run['seed']}", config, run)


def export(args: argparse.Namespace, extra: dict[str, Any]) -> None:
    """The run folders of a result written before best.json recorded generations and indices:
    the generation from runs.csv, the index unrecorded."""
    best = json.loads((args.out / "best.json").read_text())
    generations = logged_generations(args.out)
    for name, runs in best.items():
        for run in runs:
            run.setdefault("generation", generations[name, run["seed"]])
            run.setdefault("index", None)
    write_run_folders(args, extra, best)


def logged_generations(out: Path) -> dict[tuple[str, int], int]:
    """runs.csv's generation of each run's best, by (setting, or "" if none, seed)."""
    with (out / "runs.csv").open(newline="") as handle:
        return {(r.get("setting", ""), int(r["seed"])): int(r["best_generation"])
                for r in csv.DictReader(handle)}  # fmt: skip


def median_generation(hits: list[int | None]) -> str:
    """The median over all runs, a run that never reached the target counting as never (∞)."""
    median = median_or_never(hits)
    return "never" if median is None else f"{median:g}"


def main() -> None:
    args = parse_args()
    extra: dict[str, Any] = {}
    for item in args.set:
        key, _, value = item.partition("=")
        extra[key] = json.loads(value)
    if args.export:
        export(args, extra)
        return
    args.out.mkdir(parents=True, exist_ok=True)
    results: dict[str, list[dict[str, Any]]] = {}
    for name, options in SETTINGS.items():
        results[name] = []
        for seed in range(args.seeds):
            run = run_one(args.env, {**options, **extra}, seed, args.generations)
            results[name].append(run)
            hit = first_reaching(run["curve"], args.target)
            print(
                f"{name:32s} seed {seed}: final {run['best_fitness']:.4f}, "
                f"reached {args.target} at {hit}, {run['seconds_per_generation']:.3f} s/gen",
                flush=True,
            )
    write_outputs(args, results)
    write_run_folders(args, extra, best_entries(results))


def best_entries(results: dict[str, list[dict[str, Any]]]) -> dict[str, list[dict[str, Any]]]:
    """best.json: per setting, every run's seed, best fitness, genotype, generation, index."""
    return {
        name: [
            {
                "seed": s,
                "fitness": r["best_fitness"],
                "genotype": r["best"],
                "generation": r["best_generation"],
                "index": r["best_index"],
            }
            for s, r in enumerate(runs)
        ]
        for name, runs in results.items()
    }


def write_outputs(args: argparse.Namespace, results: dict[str, list[dict[str, Any]]]) -> None:
    with (args.out / "runs.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            [
                "setting",
                "seed",
                "generation_reaching_target",
                "final_best",
                "best_generation",
                "seconds_per_generation",
            ]
        )
        for name, runs in results.items():
            for seed, run in enumerate(runs):
                hit = first_reaching(run["curve"], args.target)
                writer.writerow(
                    [
                        name,
                        seed,
                        "" if hit is None else hit,
                        run["best_fitness"],
                        run["best_generation"],
                        run["seconds_per_generation"],
                    ]
                )
    with (args.out / "curves.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["setting", "seed", "generation", "best_so_far", "tree_size_mean"])
        for name, runs in results.items():
            for seed, run in enumerate(runs):
                for g, (f, s) in enumerate(zip(run["curve"], run["size"], strict=True)):
                    writer.writerow([name, seed, g, f, s])
    best = best_entries(results)
    (args.out / "best.json").write_text(json.dumps(best, indent=1) + "\n")

    lines = [
        f"| setting | median generation to {args.target} (paper) | runs reaching it (paper) "
        "| mean final best (paper) | final best, min–max | wall time per generation |",
        "|---|---|---|---|---|---|",
    ]
    for name, runs in results.items():
        hits = [first_reaching(r["curve"], args.target) for r in runs]
        finals = [r["best_fitness"] for r in runs]
        paper = PAPER.get(name, ("", "", ""))
        reached = sum(h is not None for h in hits)
        seconds = statistics.mean(r["seconds_per_generation"] for r in runs)
        lines.append(
            f"| {name} | {median_generation(hits)} ({paper[0]}) | {reached}/{len(runs)} "
            f"({paper[1]}) | {statistics.mean(finals):.3f} ({paper[2]}) | "
            f"{min(finals):.3f}–{max(finals):.3f} | {seconds:.2f} s |"
        )
    (args.out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    plot(args, results)


def plot(args: argparse.Namespace, results: dict[str, list[dict[str, Any]]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(5 * len(results), 3.6), sharey=True)
    for ax, (name, runs) in zip(np.atleast_1d(axes), results.items(), strict=True):
        for run in runs:
            ax.plot(run["curve"], lw=1)
        ax.axhline(args.target, color="k", ls=":", lw=1)
        ax.set(title=f"HyperGP, {name}", xlabel="generation")
    np.atleast_1d(axes)[0].set_ylabel("best fitness so far (average speed / max)")
    fig.tight_layout()
    fig.savefig(args.out / "convergence.png", dpi=110)


if __name__ == "__main__":
    main()
