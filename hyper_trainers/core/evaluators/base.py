"""What the evaluators share: their options and protocol, the error they raise, how a
population is cut into chunks, and how many cores there are to run them on."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Protocol

from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.rollout import Evaluation
from hyper_trainers.core.typed_config import ConfigError


class EvaluationError(RuntimeError):
    """Evaluation failed for good (workers kept dying, or the env raised)."""


@dataclass(frozen=True)
class EvaluatorOptions:
    """Options shared by the evaluators (each ignores what it does not use).

    Attributes:
        workers: parallel workers; None means every core this process may use
            (:func:`available_cores`).
        chunk_size: individuals per task; None splits the population into one chunk per worker.
        ray_address: address of a running Ray cluster (``"auto"``, ``"ray://host:10001"``);
            None starts a local Ray.
        max_retries: how many times a lost chunk is resubmitted before giving up.
    """

    workers: int | None = None
    chunk_size: int | None = None
    ray_address: str | None = None
    max_retries: int = 3


class Evaluator(Protocol):
    """``evaluate(params, seed)`` → fitness and per-episode stats for every individual."""

    def evaluate(self, params: NetworkParams, seed: int) -> Evaluation: ...

    def close(self) -> None: ...


def chunk_bounds(pop: int, chunk_size: int) -> list[tuple[int, int]]:
    """[(start, stop), …] covering range(pop) in chunks of at most ``chunk_size``."""
    return [(a, min(a + chunk_size, pop)) for a in range(0, pop, max(1, chunk_size))]


#: Environment variable capping the cores an evaluator counts on (a study's Ray tasks set it
#: to 1: each run is one task on one CPU, as in the local pool).
CORES_VARIABLE = "HYPER_TRAIN_CORES"


def available_cores() -> int:
    """Cores this process may run on: ``$HYPER_TRAIN_CORES`` if set, else its CPU affinity
    where the OS has one (a container or ``taskset`` may allow fewer than ``os.cpu_count()``)."""
    override = os.environ.get(CORES_VARIABLE)
    if override is not None:
        if not override.strip().isdigit() or int(override) < 1:
            raise ConfigError(f"{CORES_VARIABLE} must be a positive integer, got {override!r}")
        return int(override)
    count = getattr(os, "process_cpu_count", None)  # Python >= 3.13
    if count is not None:
        return max(1, count() or 1)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # macOS, Windows
        return max(1, os.cpu_count() or 1)


def worker_count(options: EvaluatorOptions) -> int:
    """The workers a parallel evaluator runs: ``options.workers``, else every core at hand."""
    return max(1, options.workers or available_cores())


def chunk_size_for(options: EvaluatorOptions, pop: int, workers: int) -> int:
    """Individuals per chunk: ``options.chunk_size``, else one chunk per worker."""
    return options.chunk_size or max(1, math.ceil(pop / workers))
