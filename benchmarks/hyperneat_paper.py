"""The paper's HyperNEAT measurement (§4.3, Table 1) on ViVAE-Road-v0.

10 seeds × 300 generations of ``--algo hyperneat`` with its defaults (Table 1), the paper's
substrate and serial batched evaluation. Writes, into ``--out`` (after every run, so a partial
measurement is usable):

* ``runs.csv``: per run, the generation the best fitness first reached the target (0.83), the
  final best fitness, the final number of species and the wall time per generation;
* ``curves.csv``: per run and generation, best so far, species, mean CPPN nodes and links;
* ``best.json``: every run's best CPPN (its generation and index); ``summary.md``: the table for
  docs/hyperneat.md;
* ``runs/seed<k>/``: each run's best as a run folder that ``hyper-train replay`` and
  ``hyper_trainers.load_policy`` load; ``--export`` writes them for a result already in
  ``--out`` (from its ``best.json`` and ``runs.csv``, with the same ``--set``), training nothing;
* ``convergence.png``: best so far (the paper's Fig. 6) and species over generations.

Run: ``nohup python benchmarks/hyperneat_paper.py > hyperneat_paper.log 2>&1 &``
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
from typing import Any

import numpy as np
from hypergp_paper import (
    first_reaching,
    logged_generations,
    median_generation,
    paper_parser,
    run_config,
    train,
    write_run_folder,
)

#: §4.3: "The target fitness of 0.83 was reached in 92th generation (median)."
PAPER_MEDIAN = 92


def parse_args() -> argparse.Namespace:
    return paper_parser(
        __doc__, 300, "benchmarks/results/hyperneat_paper", "compatibility_threshold=3.0"
    ).parse_args()


def run_one(env: str, seed: int, generations: int, options: dict[str, Any]) -> dict[str, Any]:
    prepared, result, seconds = train(env, {"name": "hyperneat", **options}, seed, generations)
    assert result.best is not None
    records = result.records
    return {
        "curve": [r.best_so_far for r in records],
        "species": [r.extra["species"] for r in records],
        "nodes": [r.extra["genome_nodes_mean"] for r in records],
        "links": [r.extra["genome_connections_mean"] for r in records],
        "seconds_per_generation": seconds,
        "best": prepared.algorithm.encoding.to_json(result.best.genotype),
        "best_fitness": result.best.fitness,
        "best_generation": result.best.generation,
        "best_index": result.best.index,
    }


def write_run_folders(args: argparse.Namespace, options: dict[str, Any], best: list[Any]) -> None:
    """``runs/seed<k>/`` of every run in ``best`` (best.json's entries)."""
    for run in best:
        algorithm = {"name": "hyperneat", **options}
        config = run_config(args.env, algorithm, run["seed"], args.generations)
        genotype = {**run, "genotype": run["cppn"]}
        write_run_folder(args.out / "runs" / f"seed{run['seed']}", config, genotype)


def export(args: argparse.Namespace, options: dict[str, Any]) -> None:
    """The run folders of a result written before best.json recorded generations and indices:
    the generation from runs.csv, the index unrecorded."""
    best = json.loads((args.out / "best.json").read_text())
    generations = logged_generations(args.out)
    for run in best:
        run.setdefault("generation", generations["", run["seed"]])
        run.setdefault("index", None)
    write_run_folders(args, options, best)


def write_outputs(args: argparse.Namespace, runs: list[dict[str, Any]]) -> str:
    with (args.out / "runs.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            [
                "seed",
                "generation_reaching_target",
                "final_best",
                "best_generation",
                "final_species",
                "max_species",
                "seconds_per_generation",
            ]
        )
        for seed, run in enumerate(runs):
            hit = first_reaching(run["curve"], args.target)
            writer.writerow(
                [
                    seed,
                    "" if hit is None else hit,
                    run["best_fitness"],
                    run["best_generation"],
                    run["species"][-1],
                    max(run["species"]),
                    run["seconds_per_generation"],
                ]
            )
    with (args.out / "curves.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            ["seed", "generation", "best_so_far", "species", "nodes_mean", "links_mean"]
        )
        for seed, run in enumerate(runs):
            rows = zip(run["curve"], run["species"], run["nodes"], run["links"], strict=True)
            for g, (f, s, n, c) in enumerate(rows):
                writer.writerow([seed, g, f, s, n, c])
    best = [
        {"seed": s, "fitness": r["best_fitness"], "cppn": r["best"]}
        | {"generation": r["best_generation"], "index": r["best_index"]}
        for s, r in enumerate(runs)
    ]
    (args.out / "best.json").write_text(json.dumps(best, indent=1) + "\n")

    hits = [first_reaching(r["curve"], args.target) for r in runs]
    finals = [r["best_fitness"] for r in runs]
    species = np.array([r["species"] for r in runs])
    checkpoints = [g for g in (0, 50, 100, 200, species.shape[1] - 1) if g < species.shape[1]]
    species_text = ", ".join(f"{g}: {species[:, g].mean():.1f}" for g in checkpoints)
    nodes = statistics.mean(r["nodes"][-1] for r in runs)
    lines = [
        f"| runs | median generation to {args.target} (paper) | runs reaching it "
        "| mean final best | final best, min–max | mean species at generation … "
        "| mean CPPN nodes at the end | wall time per generation |",
        "|---|---|---|---|---|---|---|---|",
        f"| {len(runs)} × {species.shape[1]} generations | {median_generation(hits)} "
        f"({PAPER_MEDIAN}) | {sum(h is not None for h in hits)}/{len(runs)} "
        f"| {statistics.mean(finals):.3f} | {min(finals):.3f}–{max(finals):.3f} | {species_text} "
        f"| {nodes:.1f} | {statistics.mean(r['seconds_per_generation'] for r in runs):.2f} s |",
    ]
    (args.out / "summary.md").write_text("\n".join(lines) + "\n")
    plot(args, runs)
    return "\n".join(lines)


def plot(args: argparse.Namespace, runs: list[dict[str, Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 3.6))
    for seed, run in enumerate(runs):
        ax.plot(run["curve"], lw=1, label=f"seed {seed}")
        bx.plot(run["species"], lw=1)
    ax.axhline(args.target, color="k", ls=":", lw=1)
    ax.axvline(PAPER_MEDIAN, color="r", ls="--", lw=1, label="paper's median (92)")
    ax.set(xlabel="generation", ylabel="best fitness so far", title="HyperNEAT on ViVAE-Road-v0")
    bx.set(xlabel="generation", ylabel="species", title="species over time")
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(args.out / "convergence.png", dpi=120)
    plt.close(fig)


def main() -> None:
    args = parse_args()
    options = {}
    for item in args.set:
        key, _, value = item.partition("=")
        options[key] = json.loads(value)
    if args.export:
        export(args, options)
        return
    args.out.mkdir(parents=True, exist_ok=True)
    runs: list[dict[str, Any]] = []
    for seed in range(args.seeds):
        run = run_one(args.env, seed, args.generations, options)
        runs.append(run)
        hit = first_reaching(run["curve"], args.target)
        print(
            f"seed {seed}: final {run['best_fitness']:.4f}, reached {args.target} at {hit}, "
            f"species {run['species'][-1]:.0f}, {run['seconds_per_generation']:.3f} s/gen",
            flush=True,
        )
        summary = write_outputs(args, runs)
    write_run_folders(args, options, json.loads((args.out / "best.json").read_text()))
    print(summary)


if __name__ == "__main__":
    main()
