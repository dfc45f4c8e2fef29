"""The report's measurements of finished runs (behaviour, transfer), spread over processes.

Each measurement replays one run's saved controller: independent, deterministic (the run's
own seeds), and a few seconds long, so the report hands them to ``workers`` spawned processes
and gets the same rows, in the same order, as measuring them one after another.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from typing import TypeVar

Item = TypeVar("Item")
Result = TypeVar("Result")


def map_in_order(
    function: Callable[[Item], Result], items: Iterable[Item], workers: int = 1
) -> list[Result]:
    """``[function(i) for i in items]``, on ``workers`` processes when more than one.

    ``function`` must be importable by name (a module-level function) and its items and
    results picklable. The first error a measurement raises is raised here, after the pool
    has been shut down with the measurements not yet started cancelled.
    """
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    todo = list(items)
    if workers == 1 or len(todo) < 2:
        return [function(i) for i in todo]
    pool = ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=get_context("spawn"))
    try:
        return list(pool.map(function, todo))
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
