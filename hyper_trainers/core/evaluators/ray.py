"""The Ray evaluator: chunks of the population as Ray tasks with retries, on a local Ray or a
cluster (``ray_address``). Ray is imported when one is built, never before."""

from __future__ import annotations

from hyper_trainers.core.evaluators.base import (
    EvaluationError,
    EvaluatorOptions,
    chunk_bounds,
    chunk_size_for,
    worker_count,
)
from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.ray_session import import_ray, start_ray
from hyper_trainers.core.rollout import Evaluation, RolloutSpec, run_chunk


class RayEvaluator:
    """Chunks of the population as Ray tasks; Ray re-runs a task whose worker died."""

    def __init__(self, spec: RolloutSpec, options: EvaluatorOptions | None = None) -> None:
        self.spec = spec
        self.options = options or EvaluatorOptions()
        self._ray = ray = import_ray("the 'ray' evaluator")
        self._owns_ray = start_ray(self.options.ray_address, worker_count(self.options))
        self.workers = int(ray.cluster_resources().get("CPU", 1))
        if self.options.workers:
            self.workers = min(self.workers, self.options.workers)
        self._task = ray.remote(max_retries=self.options.max_retries)(run_chunk)
        self._spec_ref = ray.put(spec)

    def evaluate(self, params: NetworkParams, seed: int) -> Evaluation:
        bounds = chunk_bounds(len(params), chunk_size_for(self.options, len(params), self.workers))
        refs = [self._task.remote(self._spec_ref, params[a:b], seed, a) for a, b in bounds]
        try:
            return Evaluation.concatenate(self._ray.get(refs))
        except self._ray.exceptions.RayError as error:
            first = str(error).strip().splitlines()[0]
            raise EvaluationError(f"Ray evaluation failed: {first}") from None

    def close(self) -> None:
        if self._owns_ray and self._ray.is_initialized():
            self._ray.shutdown()
        self._owns_ray = False

    def __enter__(self) -> RayEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
