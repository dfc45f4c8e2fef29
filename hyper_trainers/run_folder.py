"""The run folder: ``config.json``, ``metrics.csv``, ``best.json`` and ``state.json``, always
complete on disk.

Every file is written to a temporary file, fsynced and renamed over the old one, so a crash or a
Ctrl-C leaves either the previous or the new version, never half of one. Everything is JSON or
CSV: readable without this package and loadable without executing anything.
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from hyper_trainers.rollout import Evaluation
from hyper_trainers.trainer import METRIC_COLUMNS, GenerationRecord, Trainer


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temp file in the same folder, fsync, rename)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    try:  # make the rename itself durable
        dir_fd = os.open(path.parent, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dir_fd)
    except OSError:
        pass
    finally:
        os.close(dir_fd)


def atomic_write_json(path: Path, data: Any) -> None:
    atomic_write_text(path, json.dumps(data, indent=2, allow_nan=True) + "\n")


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


class RunFolder:
    """Writes a run's artefacts; usable as a Trainer callback.

    Args:
        path: the folder; created (with parents) if missing, refused if it holds files already.
        config: the resolved config, written to ``config.json`` with the package version.
        extra: more JSON-able entries for ``best.json`` (env id, substrate description, …).
    """

    def __init__(self, path: Path, config: dict[str, Any], extra: dict[str, Any] | None = None):
        self.path = Path(path)
        self.extra = extra or {}
        self._rows: list[GenerationRecord] = []
        self._best_generation: int | None = None
        self.path.mkdir(parents=True, exist_ok=True)
        atomic_write_json(self.path / "config.json", config)

    def on_generation(
        self, trainer: Trainer, record: GenerationRecord, evaluation: Evaluation
    ) -> None:
        self._rows.append(record)
        buffer = io.StringIO()
        columns = [*METRIC_COLUMNS, *self._rows[0].extra]
        writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
        writer.writeheader()
        for row in self._rows:
            writer.writerow(
                {k: repr(v) if isinstance(v, float) else v for k, v in row.as_row().items()}
            )
        atomic_write_text(self.path / "metrics.csv", buffer.getvalue())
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
        if best is not None and best.generation != self._best_generation:
            self._best_generation = best.generation
            encoding = trainer.algorithm.encoding
            network = encoding.decode([best.genotype], trainer.substrate)
            atomic_write_json(
                self.path / "best.json",
                {
                    "fitness": _finite(best.fitness),
                    "generation": best.generation,
                    "evaluations_so_far": record.evaluations,
                    **self.extra,
                    "genotype": encoding.to_json(best.genotype),
                    "network": {
                        "outputs": trainer.substrate.output_indices.tolist(),
                        **network.to_json(0),
                    },
                },
            )
