"""The training loop: ask → decode → evaluate → tell, once per generation, until a budget ends.

Callbacks (the run folder, the progress bar) see each generation's record after it is complete
and can stop the run by returning False.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol

import numpy as np

from hyper_trainers.algorithms.base import Algorithm, Candidate
from hyper_trainers.evaluators import Evaluator
from hyper_trainers.rollout import Evaluation, generation_seed
from hyper_trainers.substrate import Substrate


@dataclass(frozen=True)
class Budget:
    """When to stop; the first limit reached ends the run (None = no such limit).

    Attributes:
        generations: generations to run.
        env_steps: total env steps (over all individuals and episodes).
        target_fitness: stop once the best fitness so far reaches this value.
    """

    generations: int | None = None
    env_steps: int | None = None
    target_fitness: float | None = None


@dataclass(frozen=True)
class GenerationRecord:
    """One row of ``metrics.csv``; counters are cumulative over the run. ``extra`` holds the
    algorithm's own metrics (its optional ``metrics()`` method, e.g. HyperGP's tree sizes),
    written as further columns."""

    generation: int
    best_fitness: float
    mean_fitness: float
    median_fitness: float
    std_fitness: float
    best_so_far: float
    evaluations: int
    env_steps: int
    wall_time_s: float
    extra: Mapping[str, float] = field(default_factory=dict)

    def as_row(self) -> dict[str, Any]:
        row = {k: v for k, v in asdict(self).items() if k != "extra"}
        return {**row, **self.extra}


METRIC_COLUMNS: tuple[str, ...] = tuple(
    f for f in GenerationRecord.__dataclass_fields__ if f != "extra"
)


class Callback(Protocol):
    def on_generation(
        self, trainer: Trainer, record: GenerationRecord, evaluation: Evaluation
    ) -> bool | None:
        """Called after every generation; return False to stop the run."""


@dataclass(frozen=True)
class TrainResult:
    records: tuple[GenerationRecord, ...]
    best: Candidate[Any] | None
    stop_reason: str


class Trainer:
    """Runs an algorithm on a substrate with an evaluator.

    Args:
        algorithm: proposes genotypes and learns from their fitness.
        evaluator: turns network parameters into fitness.
        substrate: what the algorithm's encoding decodes onto.
        budget: when to stop.
        seed: the run seed; generation g's episodes derive from (seed, g).
        callbacks: notified after each generation.
    """

    def __init__(
        self,
        algorithm: Algorithm[Any],
        evaluator: Evaluator,
        substrate: Substrate,
        budget: Budget,
        seed: int,
        callbacks: Sequence[Callback] = (),
    ) -> None:
        if (
            budget.generations is None
            and budget.env_steps is None
            and budget.target_fitness is None
        ):
            raise ValueError("the budget must limit generations, env steps or target fitness")
        self.algorithm = algorithm
        self.evaluator = evaluator
        self.substrate = substrate
        self.budget = budget
        self.seed = seed
        self.callbacks = list(callbacks)
        self.records: list[GenerationRecord] = []
        self.evaluations = 0
        self.env_steps = 0
        self._start = time.perf_counter()

    def step(self) -> tuple[GenerationRecord, Evaluation]:
        """Run one generation."""
        generation = self.algorithm.generation
        genotypes = self.algorithm.ask()
        params = self.algorithm.encoding.decode(genotypes, self.substrate)
        evaluation = self.evaluator.evaluate(params, generation_seed(self.seed, generation))
        self.algorithm.tell(evaluation.fitness)
        self.evaluations += evaluation.episode_fitness.size
        self.env_steps += evaluation.env_steps
        f = evaluation.fitness
        best = self.algorithm.best
        metrics = getattr(self.algorithm, "metrics", None)
        record = GenerationRecord(
            generation=generation,
            best_fitness=float(np.max(f)),
            mean_fitness=float(np.mean(f)),
            median_fitness=float(np.median(f)),
            std_fitness=float(np.std(f)),
            best_so_far=float(best.fitness) if best is not None else float(np.max(f)),
            evaluations=self.evaluations,
            env_steps=self.env_steps,
            wall_time_s=time.perf_counter() - self._start,
            extra=dict(metrics()) if metrics is not None else {},
        )
        self.records.append(record)
        return record, evaluation

    def _exhausted(self, record: GenerationRecord) -> str | None:
        b = self.budget
        if b.target_fitness is not None and record.best_so_far >= b.target_fitness:
            return "target_fitness"
        if b.generations is not None and len(self.records) >= b.generations:
            return "generations"
        if b.env_steps is not None and self.env_steps >= b.env_steps:
            return "env_steps"
        return None

    def run(self) -> TrainResult:
        """Run generations until the budget is spent or a callback stops the run."""
        self._start = time.perf_counter()
        reason = "generations"
        while True:
            record, evaluation = self.step()
            stop = [cb.on_generation(self, record, evaluation) for cb in self.callbacks]
            exhausted = self._exhausted(record)
            if exhausted is not None:
                reason = exhausted
                break
            if any(s is False for s in stop):
                reason = "callback"
                break
        return TrainResult(tuple(self.records), self.algorithm.best, reason)
