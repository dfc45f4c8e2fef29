"""The ``auto`` evaluator (the CLI's default): serial unless a short probe of the env at the
population's size predicts process faster on the cores at hand (the model: :mod:`.costs`)."""

from __future__ import annotations

import logging
import multiprocessing
from collections.abc import Callable
from dataclasses import replace
from typing import ClassVar

from hyper_trainers.core.evaluators.base import (
    Choice,
    Evaluator,
    EvaluatorOptions,
    available_cores,
    chunk_size_for,
)
from hyper_trainers.core.evaluators.costs import Costs, decide, probe_costs
from hyper_trainers.core.evaluators.process import ProcessEvaluator
from hyper_trainers.core.evaluators.serial import SerialEvaluator
from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.rollout import Evaluation, RolloutSpec

log = logging.getLogger(__name__)


class AutoEvaluator(Evaluator):
    """The serial evaluator, or the process evaluator where a probe predicts it faster.

    The choice is made once, by :meth:`choose` (the CLI calls it before the run starts, to print
    and record it) or at the first :meth:`evaluate`, for that batch's size. Both evaluators give
    identical fitness, so the choice changes only the speed. With one core (or ``workers=1``)
    nothing is probed: serial; so too in a process that multiprocessing started (the study's
    runs), as its parent already spreads the work over the cores.

    Args:
        cores: cores at hand (None: :func:`available_cores`).
        probe: ``(spec, population, chunk, serial_batch, rollout) -> Costs`` (tests inject one).
    """

    option_names: ClassVar[frozenset[str]] = frozenset({"workers", "chunk_size", "max_retries"})
    evaluates: ClassVar[str] = "serially or on worker processes, as its probe predicts faster"

    def __init__(
        self,
        spec: RolloutSpec,
        options: EvaluatorOptions | None = None,
        *,
        cores: int | None = None,
        probe: Callable[..., Costs] | None = None,
    ) -> None:
        super().__init__(spec, options)
        # A process that multiprocessing started (a study's run pool) shares the cores with its
        # siblings: its parent already spreads the work over them.
        self._nested = cores is None and multiprocessing.parent_process() is not None
        self.cores = 1 if self._nested else cores or available_cores()
        self._probe = probe or probe_costs
        self.choice: Choice | None = None
        self.costs: Costs | None = None
        self._serial = SerialEvaluator(spec, self.options)
        self._chosen: Evaluator | None = None

    def choose(self, population: int, generations: int | None = None) -> Choice:
        """Decide for batches of ``population`` (once; later calls return the first choice)."""
        if self.choice is not None:
            return self.choice
        self.start()  # the probe runs in the serial evaluator's envs, which close() closes
        workers = min(self.options.workers or self.cores, self.cores, population)
        failed = None
        if workers >= 2:
            chunk = chunk_size_for(self.options, population, workers)
            serial_batch = min(self.options.chunk_size or population, population)
            try:
                self.costs = self._probe(
                    self.spec, population, chunk, serial_batch, self._serial.rollout
                )
            except Exception as error:  # the env's own failure: the first generation reports it
                failed = f"the probe failed ({type(error).__name__}: {error})"
        self.choice = decide(self.costs, population, self.cores, self.options, generations)
        if failed or self._nested:
            nested = "a worker of a process pool, whose parent spreads the work over the cores"
            self.choice = replace(self.choice, reason=failed or nested)
        log.info("evaluator auto chose %s: %s", self.choice.name, self.choice.reason)
        if self.choice.name == "process":
            self._serial.close()
            options = replace(self.options, workers=self.choice.workers)
            self._chosen = ProcessEvaluator(self.spec, options)
        else:
            self._chosen = self._serial
        return self.choice

    @property
    def chosen(self) -> Evaluator | None:
        """The evaluator doing the work (None before the choice)."""
        return self._chosen

    def _chosen_for(self, population: int) -> Evaluator:
        self.choose(population)
        assert self._chosen is not None, "set by choose"
        return self._chosen

    def chunks(self, population: int) -> list[tuple[int, int]]:
        return self._chosen_for(population).chunks(population)

    def run_chunks(
        self, params: NetworkParams, seed: int, bounds: list[tuple[int, int]]
    ) -> list[Evaluation]:
        chosen = self._chosen_for(len(params))
        chosen.start()
        return chosen.run_chunks(params, seed, bounds)

    def _stop(self) -> None:
        self._serial.close()
        if self._chosen is not None:
            self._chosen.close()
