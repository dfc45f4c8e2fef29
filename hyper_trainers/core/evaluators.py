"""Evaluators: turn a population's network parameters into fitness, serially or in parallel.

All three run the same :class:`~hyper_trainers.core.rollout.Rollout` on chunks of the population and
follow its seeding contract, so for one seed they return identical fitness:

* ``serial``: the whole population in one vector env in this process (native vector mode when
  the env has a batch-independent one, else Gymnasium's sync vector env).
* ``process``: chunks on a spawn-context ``ProcessPoolExecutor``; a worker that dies (even by
  SIGKILL) breaks the pool, which is rebuilt and the unfinished chunks resubmitted.
* ``ray``: chunks as Ray tasks with retries, on a local Ray or a cluster (``ray_address``).
"""

from __future__ import annotations

import logging
import math
import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Protocol

from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.ray_session import import_ray, start_ray
from hyper_trainers.core.rollout import Evaluation, Rollout, RolloutSpec, run_chunk

log = logging.getLogger(__name__)


class EvaluationError(RuntimeError):
    """Evaluation failed for good (workers kept dying, or the env raised)."""


@dataclass(frozen=True)
class EvaluatorOptions:
    """Options shared by the evaluators (each ignores what it does not use).

    Attributes:
        workers: parallel workers; None means all cores (``os.cpu_count()``).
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


def _workers(options: EvaluatorOptions) -> int:
    return max(1, options.workers or os.cpu_count() or 1)


def _chunk_size(options: EvaluatorOptions, pop: int, workers: int) -> int:
    return options.chunk_size or max(1, math.ceil(pop / workers))


class SerialEvaluator:
    """The whole population as one batch in this process."""

    def __init__(self, spec: RolloutSpec, options: EvaluatorOptions | None = None) -> None:
        self.spec = spec
        self.options = options or EvaluatorOptions()
        self._rollout = Rollout()

    def evaluate(self, params: NetworkParams, seed: int) -> Evaluation:
        if self.options.chunk_size is None:
            return self._rollout.run(self.spec, params, seed, 0)
        parts = [
            self._rollout.run(self.spec, params[a:b], seed, a)
            for a, b in chunk_bounds(len(params), self.options.chunk_size)
        ]
        return Evaluation.concatenate(parts)

    def close(self) -> None:
        self._rollout.close()

    def __enter__(self) -> SerialEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ProcessEvaluator:
    """Chunks of the population on worker processes that survive a killed worker."""

    def __init__(self, spec: RolloutSpec, options: EvaluatorOptions | None = None) -> None:
        self.spec = spec
        self.options = options or EvaluatorOptions()
        self.workers = _workers(self.options)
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
        bounds = chunk_bounds(len(params), _chunk_size(self.options, len(params), self.workers))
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


class RayEvaluator:
    """Chunks of the population as Ray tasks; Ray re-runs a task whose worker died."""

    def __init__(self, spec: RolloutSpec, options: EvaluatorOptions | None = None) -> None:
        self.spec = spec
        self.options = options or EvaluatorOptions()
        self._ray = ray = import_ray("the 'ray' evaluator")
        self._owns_ray = start_ray(self.options.ray_address, _workers(self.options))
        self.workers = int(ray.cluster_resources().get("CPU", 1))
        if self.options.workers:
            self.workers = min(self.workers, self.options.workers)
        self._task = ray.remote(max_retries=self.options.max_retries)(run_chunk)
        self._spec_ref = ray.put(spec)

    def evaluate(self, params: NetworkParams, seed: int) -> Evaluation:
        bounds = chunk_bounds(len(params), _chunk_size(self.options, len(params), self.workers))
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


EvaluatorFactory = Callable[[RolloutSpec, EvaluatorOptions], Any]

#: Name → evaluator class; the CLI's ``--evaluator`` choices and the tests come from here.
EVALUATORS: dict[str, EvaluatorFactory] = {
    "serial": SerialEvaluator,
    "process": ProcessEvaluator,
    "ray": RayEvaluator,
}


def make_evaluator(name: str, spec: RolloutSpec, options: EvaluatorOptions) -> Evaluator:
    """The evaluator registered as ``name`` (see :data:`EVALUATORS`), built for ``spec``."""
    try:
        factory = EVALUATORS[name]
    except KeyError:
        raise ValueError(
            f"unknown evaluator '{name}'; choose one of {', '.join(EVALUATORS)}"
        ) from None
    return factory(spec, options)
