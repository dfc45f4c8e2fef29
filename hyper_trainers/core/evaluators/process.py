"""The process evaluator: chunks of the population on a spawn-context ``ProcessPoolExecutor``.

A worker that dies (even by SIGKILL) breaks the pool, which is rebuilt and the unfinished chunks
resubmitted, up to ``max_retries`` times a generation.
"""

from __future__ import annotations

import logging
import multiprocessing
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool

from hyper_trainers.core.evaluators.base import (
    EvaluationError,
    EvaluatorOptions,
    chunk_bounds,
    chunk_size_for,
    worker_count,
)
from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.rollout import Evaluation, RolloutSpec, run_chunk

log = logging.getLogger(__name__)


class ProcessEvaluator:
    """Chunks of the population on worker processes that survive a killed worker."""

    def __init__(self, spec: RolloutSpec, options: EvaluatorOptions | None = None) -> None:
        self.spec = spec
        self.options = options or EvaluatorOptions()
        self.workers = worker_count(self.options)
        self._pool: ProcessPoolExecutor | None = None
        self.restarts = 0  # pools rebuilt after a worker died, over the evaluator's life

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            # spawn: workers start clean (no forked pymunk/pygame state, works on every OS).
            context = multiprocessing.get_context("spawn")
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=context)
        return self._pool

    def worker_pids(self) -> list[int]:
        """PIDs of the live worker processes (for monitoring; empty before the first call)."""
        processes = getattr(self._pool, "_processes", None) or {}
        return [p.pid for p in processes.values() if p.pid is not None]

    def evaluate(self, params: NetworkParams, seed: int) -> Evaluation:
        bounds = chunk_bounds(len(params), chunk_size_for(self.options, len(params), self.workers))
        results: dict[int, Evaluation] = {}
        failures = 0
        while len(results) < len(bounds):
            pool = self._get_pool()
            futures: dict[Future[Evaluation], int] = {}
            try:
                for i, (a, b) in enumerate(bounds):
                    if i not in results:
                        futures[pool.submit(run_chunk, self.spec, params[a:b], seed, a)] = i
                for future in as_completed(futures):
                    results[futures[future]] = future.result()
            except BrokenProcessPool:
                for future, i in futures.items():  # keep chunks that finished before the break
                    if future.done() and not future.cancelled() and future.exception() is None:
                        results[i] = future.result()
                failures += 1
                self.restarts += 1
                self._shutdown()
                missing = len(bounds) - len(results)
                log.warning("a worker died; resubmitting %d chunk(s) on a new pool", missing)
                if failures > self.options.max_retries:
                    raise EvaluationError(
                        f"worker processes died {failures} times in one generation; giving up"
                    ) from None
        return Evaluation.concatenate([results[i] for i in range(len(bounds))])

    def _shutdown(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def close(self) -> None:
        self._shutdown()

    def __enter__(self) -> ProcessEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
