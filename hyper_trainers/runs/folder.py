"""The run folder, always complete on disk (see docs/runs.md):

* ``config.json``: the resolved config, package version and seed (re-runnable with ``--config``);
* ``metrics.csv``: one row per generation;
* ``best.json``: the best controller so far (genotype, network weights, fitness, generation);
* ``generations/<g>.json``: generation g's best controller (for ``replay --generation``);
* ``population.npz``: every generation's population fitness (for the heatmap plot);
* ``state.json``: a readable summary of the algorithm's state;
* ``checkpoint.json`` + ``checkpoint-<g>.npz``: what ``--resume`` continues from
  (:mod:`hyper_trainers.runs.checkpoint`).

Every file is written to a temporary file, fsynced and renamed over the old one, so a crash or a
Ctrl-C leaves either the previous or the new version, never half of one. Everything is JSON or
CSV: readable without this package and loadable without executing anything.
"""

from __future__ import annotations

import contextlib
import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

from hyper_trainers.core.rollout import Evaluation
from hyper_trainers.core.trainer import METRIC_COLUMNS, GenerationRecord, Trainer
from hyper_trainers.runs.atomic import (
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    remove_temp_files,
)
from hyper_trainers.runs.checkpoint import write_checkpoint
from hyper_trainers.runs.claim import LOCK_NAME, FolderError, claim_folder
from hyper_trainers.version import PACKAGE, __version__


def occupied(out: Path) -> bool:
    """Whether a new run may not start in ``out``: it exists and is a file or a non-empty
    folder (a run never writes over what it did not make; the claim's lock file aside)."""
    return out.exists() and (not out.is_dir() or any(p.name != LOCK_NAME for p in out.iterdir()))


def claim_new_folder(out: Path) -> contextlib.ExitStack:
    """A claim on ``out`` for a new run, on a stack the run closes to release it: claimed,
    then looked at, so of two runs starting at the same moment one or the other is refused;
    refused with FolderError if ``out`` holds anything already."""
    stack = contextlib.ExitStack()
    try:
        stack.enter_context(claim_folder(out))
        if occupied(out):
            raise FolderError(
                f"run folder '{out}' already exists and is not empty; choose another "
                "(--out, or out= in Python)"
            )
    except BaseException:
        stack.close()
        raise
    return stack


def write_population(path: Path, population_fitness: list[np.ndarray]) -> None:
    """``population.npz``: ``fitness`` (all generations, flat, in ask() order), ``generation``
    (the generation of each entry) and ``sizes`` (the population size of each generation)."""
    sizes = np.array([len(f) for f in population_fitness], dtype=np.int64)
    buffer = io.BytesIO()
    np.savez(
        buffer,
        fitness=np.concatenate(population_fitness) if sizes.size else np.zeros(0),
        generation=np.repeat(np.arange(sizes.size), sizes),
        sizes=sizes,
    )
    atomic_write_bytes(path, buffer.getvalue())


def write_metrics(path: Path, rows: list[GenerationRecord]) -> None:
    """``metrics.csv`` from the records (floats as repr: exact), atomically; nothing if empty."""
    if not rows:
        return
    buffer = io.StringIO()
    columns = [*METRIC_COLUMNS, *rows[0].extra]
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow(
            {k: repr(v) if isinstance(v, float) else v for k, v in row.as_row().items()}
        )
    atomic_write_text(path, buffer.getvalue())


def config_document(config: dict[str, Any], seed: int, **extra: Any) -> dict[str, Any]:
    """What ``config.json`` holds, whatever kind of run: this package and its version, the
    seed, the resolved config, then the kind's own entries (the substrate, PPO's evaluation
    seeds)."""
    return {"package": PACKAGE, "version": __version__, "seed": seed, "config": config, **extra}


class RunFiles:
    """The files every run folder holds, whatever trained it, and their one writer:
    ``config.json`` (at creation), ``metrics.csv`` (a row per generation, or per evaluation of
    PPO) and ``best.json``; each written atomically."""

    def __init__(self, path: Path, config_json: dict[str, Any]) -> None:
        self.path = Path(path)
        self.rows: list[GenerationRecord] = []
        self.path.mkdir(parents=True, exist_ok=True)
        atomic_write_json(self.path / "config.json", config_json)

    def add_row(self, record: GenerationRecord) -> None:
        self.rows.append(record)
        write_metrics(self.path / "metrics.csv", self.rows)

    def set_rows(self, rows: list[GenerationRecord]) -> None:
        self.rows = list(rows)
        write_metrics(self.path / "metrics.csv", self.rows)

    def write_best(self, best: dict[str, Any]) -> None:
        atomic_write_json(self.path / "best.json", best)


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def best_document(
    encoding: Any,
    substrate: Any,
    genotype: Any,
    fitness: float,
    generation: int,
    index: int,
    **extra: Any,
) -> dict[str, Any]:
    """What an evolution run's ``best.json`` holds: the best's fitness, generation and index in
    it (its episode seeds), ``extra``, its genotype and the network it decodes to on
    ``substrate`` (what replay acts through)."""
    network = encoding.decode([genotype], substrate)
    return {
        "fitness": _finite(fitness),
        "generation": generation,
        "index": index,
        **extra,
        "genotype": encoding.to_json(genotype),
        "network": {"outputs": substrate.output_indices.tolist(), **network.to_json(0)},
    }


class RunFolder:
    """Writes a run's artefacts; usable as a Trainer callback.

    Args:
        path: the folder; created (with parents) if missing, refused if it holds files already.
        config: the resolved config, written to ``config.json`` with the package version.
        extra: more JSON-able entries for ``best.json`` (env id, substrate description, …).
        checkpoint_every: write a checkpoint every this many generations (0 = never); the last
            generation of a run is always checkpointed by :meth:`close`.
        run_id: identifies the run in its checkpoints (``--resume`` refuses another run's).
    """

    def __init__(
        self,
        path: Path,
        config: dict[str, Any],
        extra: dict[str, Any] | None = None,
        checkpoint_every: int = 1,
        run_id: str | None = None,
    ):
        self.path = Path(path)
        self.extra = extra or {}
        self.checkpoint_every = checkpoint_every
        self.run_id = run_id
        self._files = RunFiles(self.path, config)
        self._best_generation: int | None = None
        self._checkpointed: int | None = None
        (self.path / "generations").mkdir(exist_ok=True)

    def resume(self, trainer: Trainer) -> None:
        """Rewrite the files that may be ahead of the restored trainer (a generation finished
        after the last checkpoint) from its state, and drop leftover temp files and the arrays
        of a checkpoint that was interrupted before its ``checkpoint.json`` named them."""
        remove_temp_files(self.path)
        named = trainer.algorithm.generation if trainer.records else None
        for npz in self.path.glob("checkpoint-*.npz"):
            if named is None or npz.name != f"checkpoint-{named:06d}.npz":
                npz.unlink(missing_ok=True)
        if not trainer.records:  # killed before the first checkpoint: start the folder afresh
            for name in ("metrics.csv", "best.json", "state.json", "population.npz"):
                (self.path / name).unlink(missing_ok=True)
        self._checkpointed = trainer.algorithm.generation
        self._files.set_rows(list(trainer.records))
        write_population(self.path / "population.npz", trainer.population_fitness)
        for stale in (self.path / "generations").glob("*.json"):
            if stale.stem.isdigit() and int(stale.stem) >= len(trainer.records):
                stale.unlink()
        self._write_best(trainer, trainer.records[-1] if trainer.records else None)

    def checkpoint(self, trainer: Trainer) -> None:
        data, arrays = trainer.checkpoint()
        data["run"] = self.run_id
        write_checkpoint(self.path, data, arrays)
        self._checkpointed = trainer.algorithm.generation

    def close(self, trainer: Trainer) -> None:
        """End of a run: checkpoint the last generation if it is not yet."""
        if self.checkpoint_every and self._checkpointed != trainer.algorithm.generation:
            self.checkpoint(trainer)

    def on_generation(
        self, trainer: Trainer, record: GenerationRecord, evaluation: Evaluation
    ) -> None:
        self._files.add_row(record)
        write_population(self.path / "population.npz", trainer.population_fitness)
        f = np.where(np.isnan(evaluation.fitness), -np.inf, evaluation.fitness)
        i = int(np.argmax(f))
        encoding = trainer.algorithm.encoding
        atomic_write_json(
            self.path / "generations" / f"{record.generation:06d}.json",
            {
                "generation": record.generation,
                "index": i,
                "fitness": _finite(float(f[i])),
                "genotype": encoding.to_json(trainer.last_genotypes[i]),
            },
        )
        self._write_best(trainer, record)
        if self.checkpoint_every and (record.generation + 1) % self.checkpoint_every == 0:
            self.checkpoint(trainer)

    def _write_best(self, trainer: Trainer, record: GenerationRecord | None) -> None:
        if record is None:
            return
        atomic_write_json(
            self.path / "state.json",
            {
                "generation": record.generation,
                "evaluations": record.evaluations,
                "env_steps": record.env_steps,
                "algorithm": trainer.algorithm.state(),
            },
        )
        best = trainer.algorithm.best
        if best is not None and (
            best.generation != self._best_generation or not (self.path / "best.json").exists()
        ):
            self._best_generation = best.generation
            evaluations = (
                trainer.records[best.generation].evaluations
                if best.generation < len(trainer.records)
                else record.evaluations
            )
            self._files.write_best(
                best_document(
                    trainer.algorithm.encoding,
                    trainer.substrate,
                    best.genotype,
                    best.fitness,
                    best.generation,
                    best.index,
                    evaluations_so_far=evaluations,
                    **self.extra,
                )
            )
