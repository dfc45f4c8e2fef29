"""The process evaluator: chunks of the population on a spawn-context ``ProcessPoolExecutor``.

A worker that dies (even by SIGKILL) breaks the pool, which is rebuilt and the unfinished chunks
resubmitted, up to ``max_retries`` times a generation.

A spawned worker starts by importing the main module, so a script that trains at its top level,
without ``if __name__ == "__main__":``, would train again in every worker, which breaks the pool
at once. Training refuses to start in such a worker (:func:`refuse_in_reimported_main`): the
worker leaves a note for its parent and exits, and the parent gives up at once in one line
(:data:`MAIN_GUARD`) instead of resubmitting.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import sys
import tempfile
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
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

#: the one line for a script whose top level trains, re-run by every spawned worker
MAIN_GUARD = (
    "the process evaluator's workers import the main script {script}, which trains again at "
    'its top level: put the training under `if __name__ == "__main__":` '
    "(docs/python_api.md), or use the serial evaluator"
)


def reimporting_main() -> bool:
    """Whether this process is a spawned worker still importing the main module (the step in
    which ``multiprocessing`` refuses to start processes)."""
    process = multiprocessing.current_process()
    return process.name != "MainProcess" and bool(getattr(process, "_inheriting", False))


def _note_for(pid: int) -> Path:
    """Where a worker of the process ``pid`` says that it re-imported a training script."""
    return Path(tempfile.gettempdir()) / f"hyper-trainers-{pid}-reimported-main"


def refuse_in_reimported_main() -> None:
    """Called before a run starts: in a spawned worker importing a script that trains at its
    top level, leave the note for the parent (or, not spawned by an evaluator, say so on
    stderr) and exit, quietly, without training or touching a run folder."""
    if not reimporting_main():
        return
    try:
        _note_for(os.getppid()).touch()
    except OSError:
        print(f"hyper-train: error: {MAIN_GUARD.format(script=_main_script())}", file=sys.stderr)
    raise SystemExit(1)


def _main_script() -> str:
    """The main module's file, as this process runs it (the worker's, while it is imported)."""
    for name in ("__mp_main__", "__main__"):
        script = getattr(sys.modules.get(name), "__file__", None)
        if script:
            return f"'{script}'"
    return "(no file)"


def _reimported_main() -> str | None:
    """The main script, if a worker of this process found it training at its top level."""
    note = _note_for(os.getpid())
    if not note.exists():
        return None
    note.unlink(missing_ok=True)
    return _main_script()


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
                script = _reimported_main()
                if script is not None:
                    self._stop()
                    raise EvaluationError(MAIN_GUARD.format(script=script)) from None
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
        refuse_in_reimported_main()
        _reimported_main()  # a stale note of an earlier process with this PID
        self._get_pool()

    def _stop(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
