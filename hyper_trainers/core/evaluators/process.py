"""The process evaluator: chunks of the population on a spawn-context ``ProcessPoolExecutor``.

A worker that dies (even by SIGKILL) breaks the pool, which is rebuilt and the unfinished chunks
resubmitted, up to ``max_retries`` times a generation.
"""

from __future__ import annotations

import logging
import multiprocessing
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import ClassVar

from hyper_trainers.core.evaluators.base import (
    EvaluationError,
    Evaluator,
    EvaluatorOptions,
    worker_count,
)
from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.rollout import Evaluation, RolloutSpec, run_chunk

log = logging.getLogger(__name__)


class ProcessEvaluator(Evaluator):
    """Chunks of the population on worker processes that survive a killed worker."""

    option_names: ClassVar[frozenset[str]] = frozenset({"workers", "chunk_size", "max_retries"})
    evaluates: ClassVar[str] = "on worker processes"

    def __init__(self, spec: RolloutSpec, options: EvaluatorOptions | None = None) -> None:
        super().__init__(spec, options)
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

    def run_chunks(
        self, params: NetworkParams, seed: int, bounds: list[tuple[int, int]]
    ) -> list[Evaluation]:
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
                self._stop()
                missing = len(bounds) - len(results)
                log.warning("a worker died; resubmitting %d chunk(s) on a new pool", missing)
                if failures > self.options.max_retries:
                    raise EvaluationError(
                        f"worker processes died {failures} times in one generation; giving up"
                    ) from None
        return [results[i] for i in range(len(bounds))]

    def _start(self) -> None:
        self._get_pool()

    def _stop(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
