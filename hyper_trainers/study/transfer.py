"""Evaluating a run's best genotype, unchanged, at another sensor resolution.

The paper's case for indirect encodings: the genotype describes weights as functions of the
neurons' coordinates, so the same CPPFs or CPPN can wire a substrate with more sensors. Here a
run's ``best.json`` genotype is decoded onto the ``vivae`` substrate of another sensor grid (the
inputs follow the grid; the 3 × 3 neuron layer, and so the wheel neurons, stay) and played on the
episodes it was scored on. At the training grid this reproduces the logged fitness bit for bit,
which the tests check. A direct encoding cannot do this: its genotype *is* the weight vector, so
only its size at each grid is reported.

Each neuron sums its inputs, so a finer grid multiplies a neuron's input drive by the number of
sensors even where the weight functions are the same. ``density`` scaling treats the input
weights as a density over the sensor field instead, dividing them by the grid's number of inputs
relative to the training grid's: the genotype is still unchanged, only the substrate's rule for
turning function values into weights knows the sensor density.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from hyper_trainers.core.rollout import Rollout
from hyper_trainers.core.typed_config import merge
from hyper_trainers.evolution.replay import load_controller
from hyper_trainers.runs.atomic import atomic_write_csv
from hyper_trainers.runs.saved import read_json, run_config
from hyper_trainers.study.config import SCALINGS, StudySpec, run_folder
from hyper_trainers.study.parallel import map_in_order

#: transfer.csv's columns
COLUMNS = (
    "setting",
    "seed",
    "scaling",
    "grid",
    "inputs",
    "network_parameters",
    "genotype_size",
    "fitness",
    "trained_fitness",
)


def grid_name(grid: Sequence[int]) -> str:
    """``(7, 15)`` → ``"7x15"``."""
    return f"{grid[0]}x{grid[1]}"


def prepared_at(folder: Path, grid: Sequence[int] | None) -> Any:
    """The run's parts rebuilt from its ``config.json``, with the sensor grid replaced."""
    from hyper_trainers.evolution.config import TrainConfig
    from hyper_trainers.evolution.prepare import prepare

    config = run_config(folder)
    if grid is not None:
        config = merge(config, {"env": {"kwargs": {"sensor_grid": [int(g) for g in grid]}}})
    return prepare(TrainConfig.from_dict({**config, "out": str(folder)}))


def evaluate_at(
    folder: Path, grids: Sequence[Sequence[int]], scalings: Sequence[str] = ("none",)
) -> list[dict[str, Any]]:
    """The run's best genotype at each grid and scaling: fitness, inputs, network size and
    genotype size."""
    folder = Path(folder)
    best = read_json(folder / "best.json")
    trained = prepared_at(folder, None)
    trained_inputs = trained.adapter.substrate.n_inputs
    seeds = load_controller(folder, trained).seeds
    rows = []
    rollout = Rollout()
    try:
        for grid in grids:
            prepared = prepared_at(folder, grid)
            algorithm, substrate = prepared.algorithm, prepared.adapter.substrate
            genotype = algorithm.genotype_from_json(best["genotype"])
            params = algorithm.encoding.decode([genotype], substrate)
            for scaling in scalings:
                if scaling not in SCALINGS:
                    raise ValueError(f"unknown scaling '{scaling}'; choose from {SCALINGS}")
                scale = trained_inputs / substrate.n_inputs if scaling == "density" else 1.0
                scaled = replace(params, w_in=params.w_in * scale) if scale != 1.0 else params
                fitness = rollout.run(prepared.spec, scaled, seeds[0]).fitness[0]
                rows.append(
                    {
                        "scaling": scaling,
                        "grid": grid_name(grid),
                        "inputs": substrate.n_inputs,
                        "network_parameters": substrate.n_parameters,
                        "genotype_size": algorithm.encoding.size(genotype),
                        "fitness": float(fitness),
                        "trained_fitness": float(best["fitness"]),
                    }
                )
    finally:
        rollout.close()
    return rows


def direct_sizes(folder: Path, grids: Sequence[Sequence[int]]) -> list[dict[str, Any]]:
    """A direct encoding at each grid: its genotype is the network, so it only has a size."""
    best = read_json(Path(folder) / "best.json")
    rows = []
    for grid in grids:
        substrate = prepared_at(folder, grid).adapter.substrate
        rows.append(
            {
                "scaling": "",
                "grid": grid_name(grid),
                "inputs": substrate.n_inputs,
                "network_parameters": substrate.n_parameters,
                "genotype_size": substrate.n_parameters,
                "fitness": "",
                "trained_fitness": float(best["fitness"]),
            }
        )
    return rows


def run_transfer(study: StudySpec, out: Path, workers: int = 1) -> list[dict[str, Any]]:
    """Every run of the transfer settings at every grid (and the direct encoding's sizes), on
    ``workers`` processes."""
    spec = study.transfer
    assert spec is not None
    names = [*spec.settings, *([spec.direct] if spec.direct else [])]
    runs = [
        (study, out, name, seed)
        for name in names
        for seed in range(study.seeds_of(study.setting(name)))
    ]
    return [row for rows in map_in_order(_transfer_run, runs, workers) for row in rows]


def _transfer_run(run: tuple[StudySpec, Path, str, int]) -> list[dict[str, Any]]:
    """One run's rows of ``transfer.csv``."""
    study, out, name, seed = run
    spec = study.transfer
    assert spec is not None
    folder = run_folder(out, name, seed)
    if name == spec.direct:
        measured = direct_sizes(folder, spec.grids)
    else:
        measured = evaluate_at(folder, spec.grids, spec.scalings)
    return [{"setting": name, "seed": seed, **row} for row in measured]


def write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> Path:
    """``transfer.csv``: one row per run, scaling and grid (:data:`COLUMNS`)."""
    atomic_write_csv(Path(path), rows, COLUMNS)
    return Path(path)


def inputs_of(rows: Sequence[dict[str, Any]], grid: str) -> Any:
    """The sensor inputs at ``grid`` (``"7x15"``) as ``transfer.csv``'s rows say; "?" for a
    grid they lack."""
    return next((r["inputs"] for r in rows if r["grid"] == grid), "?")
