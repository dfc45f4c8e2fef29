"""What the evaluators share: their options, the :class:`Evaluator` base class that owns their
lifecycle (start, chunks, evaluate, close), what ``auto`` chose (:class:`Choice`), the error
they raise, and how many cores there are to run them on."""

from __future__ import annotations

import abc
import math
import os
from dataclasses import asdict, dataclass, fields
from typing import Any, ClassVar, TypeVar

from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.rollout import Evaluation, RolloutSpec
from hyper_trainers.core.typed_config import ConfigError


class EvaluationError(RuntimeError):
    """Evaluation failed for good (workers kept dying, or the env raised)."""


@dataclass(frozen=True)
class EvaluatorOptions:
    """Options of the evaluators; each declares those it reads in
    :attr:`Evaluator.option_names` (a run config setting another is refused).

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


#: the names of :class:`EvaluatorOptions`' fields, in order
OPTION_NAMES = tuple(f.name for f in fields(EvaluatorOptions))


@dataclass(frozen=True)
class Choice:
    """What ``auto`` chose and why (recorded in a run's ``config.json``)."""

    name: str
    reason: str
    cores: int
    workers: int
    population: int
    serial_seconds: float | None = None  # predicted per generation
    process_seconds: float | None = None

    def as_dict(self) -> dict[str, Any]:
        data = asdict(self)
        return {"name": "auto", "chose": data.pop("name"), **data}


_Self = TypeVar("_Self", bound="Evaluator")


class Evaluator(abc.ABC):
    """``evaluate(params, seed)`` → fitness and per-episode stats for every individual.

    The base owns the lifecycle; a subclass supplies :meth:`run_chunks` (how chunks are run:
    in this process, on a pool, as Ray tasks) and, if it has workers, :meth:`_start` and
    :meth:`_stop`, and declares the options it reads in :attr:`option_names`.

    * :meth:`start` starts the workers, once (:meth:`evaluate` calls it; an evaluator may call
      it when built, as Ray's does to refuse a bad address before the run writes its files).
      A start that fails or is interrupted is closed again before the error goes on.
    * :meth:`evaluate` cuts the population into :meth:`chunks` by the seeding contract (the
      chunk at ``offset`` resets with ``generation_seed + offset·K``, see
      :mod:`hyper_trainers.core.rollout`), runs them and concatenates their results in order.
    * :meth:`close` stops the workers; it is idempotent, and a later :meth:`evaluate` starts
      them again. ``with evaluator:`` closes it at the block's end, on an error or an interrupt
      too.
    * An interrupt (Ctrl-C's KeyboardInterrupt, SIGTERM's
      :class:`~hyper_trainers.core.interrupts.Terminated`) is neither caught nor turned into an
      :class:`EvaluationError`: it leaves :meth:`evaluate` as raised, and the run stops cleanly
      by closing the evaluator (its exit stack does, or the ``with`` block).
    * :meth:`choose` is what an evaluator decides before the run, once the population's size is
      known: ``auto`` probes and picks serial or process; the others have nothing to choose.
    """

    #: the :class:`EvaluatorOptions` fields this evaluator reads
    option_names: ClassVar[frozenset[str]] = frozenset()
    #: where it evaluates, for messages ("which evaluates in this process")
    evaluates: ClassVar[str] = ""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        unknown = sorted(cls.option_names - set(OPTION_NAMES))
        if unknown:
            raise TypeError(f"{cls.__name__}.option_names: no evaluator option {unknown[0]!r}")

    def __init__(self, spec: RolloutSpec, options: EvaluatorOptions | None = None) -> None:
        self.spec = spec
        self.options = options or EvaluatorOptions()
        #: workers the population is split over (one chunk each unless ``chunk_size`` is set)
        self.workers = 1
        self._started = False

    @property
    def started(self) -> bool:
        """Whether the workers are started (or being started) and :meth:`close` has to stop
        them."""
        return self._started

    def start(self) -> None:
        """Start the workers, unless they are started."""
        if self._started:
            return
        self._started = True  # first: close stops what a failed or interrupted start left
        try:
            self._start()
        except BaseException:
            self.close()
            raise

    def evaluate(self, params: NetworkParams, seed: int) -> Evaluation:
        """Fitness and statistics of ``params`` for the generation seed ``seed``."""
        self.start()
        return Evaluation.concatenate(self.run_chunks(params, seed, self.chunks(len(params))))

    def chunks(self, population: int) -> list[tuple[int, int]]:
        """``[(start, stop), …]``: ``chunk_size`` individuals each, else one chunk a worker."""
        return chunk_bounds(population, chunk_size_for(self.options, population, self.workers))

    @abc.abstractmethod
    def run_chunks(
        self, params: NetworkParams, seed: int, bounds: list[tuple[int, int]]
    ) -> list[Evaluation]:
        """The evaluation of each chunk ``params[a:b]`` of ``bounds``, in order, each run as
        :func:`~hyper_trainers.core.rollout.run_chunk` runs it (``offset`` = ``a``)."""

    def choose(self, population: int, generations: int | None = None) -> Choice | None:
        """Decide how to evaluate batches of ``population`` over ``generations`` before the run
        (the CLI reports and records the choice); None: nothing to choose."""
        return None

    def close(self) -> None:
        """Stop the workers (nothing if they are not started)."""
        if self._started:
            self._started = False
            self._stop()

    def _start(self) -> None:  # noqa: B027 (a hook: an evaluator without workers has none)
        """Start the workers (called by :meth:`start`: once, and again after a close)."""

    def _stop(self) -> None:  # noqa: B027 (a hook, as _start)
        """Stop the workers; also after a start that failed part way."""

    def __enter__(self: _Self) -> _Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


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
