"""The Ray evaluator: chunks of the population as Ray tasks with retries, on a local Ray or a
cluster (``ray_address``). Ray is imported when one is built, never before."""

from __future__ import annotations

from typing import Any, ClassVar

from hyper_trainers.core.evaluators.base import (
    EvaluationError,
    Evaluator,
    EvaluatorOptions,
    worker_count,
)
from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.ray_session import import_ray, start_ray
from hyper_trainers.core.rollout import Evaluation, RolloutSpec, run_chunk


class RayEvaluator(Evaluator):
    """Chunks of the population as Ray tasks; Ray re-runs a task whose worker died.

    Ray is started (or joined) when the evaluator is built, so that a missing Ray or an address
    that does not answer is refused before a run writes its files."""

    option_names: ClassVar[frozenset[str]] = frozenset(
        {"workers", "chunk_size", "ray_address", "max_retries"}
    )
    evaluates: ClassVar[str] = "as Ray tasks"

    def __init__(self, spec: RolloutSpec, options: EvaluatorOptions | None = None) -> None:
        super().__init__(spec, options)
        self._owns_ray = False
        self.start()

    def _start(self) -> None:
        self._ray = ray = import_ray("the 'ray' evaluator")
        self._owns_ray = start_ray(self.options.ray_address, worker_count(self.options))
        self.workers = int(ray.cluster_resources().get("CPU", 1))
        if self.options.workers:
            self.workers = min(self.workers, self.options.workers)
        self._task: Any = ray.remote(max_retries=self.options.max_retries)(run_chunk)
        self._spec_ref = ray.put(self.spec)

    def run_chunks(
        self, params: NetworkParams, seed: int, bounds: list[tuple[int, int]]
    ) -> list[Evaluation]:
        refs = [self._task.remote(self._spec_ref, params[a:b], seed, a) for a, b in bounds]
        try:
            return list(self._ray.get(refs))
        except self._ray.exceptions.RayError as error:
            first = str(error).strip().splitlines()[0]
            raise EvaluationError(f"Ray evaluation failed: {first}") from None

    def _stop(self) -> None:
        if self._owns_ray and self._ray.is_initialized():
            self._ray.shutdown()
        self._owns_ray = False
