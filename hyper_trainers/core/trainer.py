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

from hyper_trainers.core.algorithm import Algorithm, Candidate
from hyper_trainers.core.evaluators.base import Evaluator
from hyper_trainers.core.heldout import HELDOUT_STEPS, HeldoutScorer, ranked
from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.rollout import Evaluation, generation_seed
from hyper_trainers.core.substrate import Substrate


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
    algorithm's own metrics (its ``metrics()``, e.g. HyperGP's tree sizes), the generation's
    best's measures (``best_<measure>``) and descriptors (``best_desc_<name>``, with
    ``env.descriptors``) and its held-out scores (``heldout_…``,
    :mod:`hyper_trainers.core.heldout`), written as further columns."""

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
        heldout: scores each generation's best on held-out episodes (None: none); their env
            steps are counted apart (``heldout_env_steps``), in no budget.
    """

    def __init__(
        self,
        algorithm: Algorithm[Any],
        evaluator: Evaluator,
        substrate: Substrate,
        budget: Budget,
        seed: int,
        callbacks: Sequence[Callback] = (),
        heldout: HeldoutScorer | None = None,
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
        self.heldout = heldout
        self.heldout_env_steps = 0  # the held-out episodes' (in no budget)
        #: every generation's population fitness, in ask() order (plots, checkpoints)
        self.population_fitness: list[np.ndarray] = []
        self.last_genotypes: Sequence[Any] = ()  # the latest generation's, in ask() order
        self.last_descriptors = np.zeros((0, 0))  # their behaviour descriptors, (P, D)
        self._elapsed_before = 0.0  # wall time of the run's earlier sessions (resume)
        self._start = time.perf_counter()

    @property
    def wall_time_s(self) -> float:
        """Wall time of the run so far, over all its sessions."""
        return self._elapsed_before + time.perf_counter() - self._start

    def checkpoint(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The run's whole state between generations: counters, records, population fitness and
        the algorithm's own (JSON-able data and named arrays; see
        :mod:`hyper_trainers.runs.checkpoint`).
        Episode seeds derive from (seed, generation), so no evaluator state is needed."""
        algorithm, algorithm_arrays = self.algorithm.checkpoint()
        sizes = np.array([len(f) for f in self.population_fitness], dtype=np.int64)
        flat = np.concatenate(self.population_fitness) if self.population_fitness else np.zeros(0)
        data = {
            "seed": self.seed,
            "generation": self.algorithm.generation,
            "evaluations": self.evaluations,
            "env_steps": self.env_steps,
            "wall_time_s": self.wall_time_s,
            "records": [r.as_row() for r in self.records],
            "algorithm": algorithm,
        }
        arrays = {
            "population/fitness": flat,
            "population/sizes": sizes,
            **{f"algorithm/{k}": v for k, v in algorithm_arrays.items()},
        }
        return data, arrays

    def restore(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`checkpoint` (on a trainer whose algorithm is freshly built)."""
        if int(data["seed"]) != self.seed:
            raise ValueError(f"checkpoint seed {data['seed']} differs from the run's {self.seed}")
        prefix = "algorithm/"
        self.algorithm.restore(
            data["algorithm"],
            {k[len(prefix) :]: v for k, v in arrays.items() if k.startswith(prefix)},
        )
        self.evaluations = int(data["evaluations"])
        self.env_steps = int(data["env_steps"])
        self._elapsed_before = float(data["wall_time_s"])
        self._start = time.perf_counter()
        fields = set(METRIC_COLUMNS)
        self.records = [
            GenerationRecord(
                **{k: v for k, v in row.items() if k in fields},
                extra={k: v for k, v in row.items() if k not in fields},
            )
            for row in data["records"]
        ]
        last = self.records[-1].extra if self.records else {}
        self.heldout_env_steps = int(last.get(HELDOUT_STEPS, 0))
        sizes = np.asarray(arrays["population/sizes"], dtype=np.int64)
        self.population_fitness = (
            np.split(np.asarray(arrays["population/fitness"], np.float64), np.cumsum(sizes)[:-1])
            if sizes.size
            else []
        )
        if not (len(self.records) == len(self.population_fitness) == self.algorithm.generation):
            raise ValueError("checkpoint records, populations and generation disagree")

    def step(self) -> tuple[GenerationRecord, Evaluation]:
        """Run one generation."""
        generation = self.algorithm.generation
        genotypes = self.algorithm.ask()
        self.last_genotypes = genotypes
        params = self.algorithm.encoding.decode(genotypes, self.substrate)
        evaluation = self.evaluator.evaluate(params, generation_seed(self.seed, generation))
        self.algorithm.tell(evaluation.fitness)
        # What a quality-diversity algorithm's archive takes beside the fitness: (P, D), the
        # individuals of ``last_genotypes`` in order (D = 0 without env.descriptors).
        self.last_descriptors = evaluation.descriptors
        self.evaluations += evaluation.episode_fitness.size
        self.env_steps += evaluation.env_steps
        f = evaluation.fitness
        self.population_fitness.append(np.array(f, dtype=np.float64))
        best = self.algorithm.best
        extra = {**self.algorithm.metrics(), **self._reported(params, evaluation)}
        record = GenerationRecord(
            generation=generation,
            best_fitness=float(np.max(f)),
            mean_fitness=float(np.mean(f)),
            median_fitness=float(np.median(f)),
            std_fitness=float(np.std(f)),
            best_so_far=float(best.fitness) if best is not None else float(np.max(f)),
            evaluations=self.evaluations,
            env_steps=self.env_steps,
            wall_time_s=self.wall_time_s,  # the held-out episodes' time included
            extra=extra,
        )
        self.records.append(record)
        return record, evaluation

    def _reported(self, params: NetworkParams, evaluation: Evaluation) -> dict[str, float]:
        """The generation's best's measures and descriptors and, with held-out sets, its and
        the top's scores there and the held-out env steps so far."""
        f = evaluation.fitness
        best = int(ranked(f, 1)[0])
        row = {f"best_{k}": v for k, v in evaluation.measures_of(best).items()}
        values = evaluation.descriptors[best].tolist()
        row.update(
            {
                f"best_desc_{k}": v
                for k, v in zip(evaluation.episode_descriptors, values, strict=True)
            }
        )
        if self.heldout is not None:
            scores, steps = self.heldout.score(params, f)
            self.heldout_env_steps += steps
            row.update(scores)
            row[HELDOUT_STEPS] = self.heldout_env_steps
        return row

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
        if self.records:  # resumed: the budget may already be spent
            done = self._exhausted(self.records[-1])
            if done is not None:
                return TrainResult(tuple(self.records), self.algorithm.best, done)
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
