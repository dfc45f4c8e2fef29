"""Evaluators: turn a population's network parameters into fitness, serially or in parallel.

All of them run the same :class:`~hyper_trainers.core.rollout.Rollout` on chunks of the population
and follow its seeding contract, so for one seed they return identical fitness:

* ``auto`` (the CLI's default): ``serial`` unless a short probe of the env at the population's
  size predicts ``process`` faster on the cores at hand (:mod:`.auto`, its model :mod:`.costs`).
* ``serial``: the whole population in one vector env in this process (:mod:`.serial`).
* ``process``: chunks on worker processes that survive a killed worker (:mod:`.process`).
* ``ray``: chunks as Ray tasks with retries, on a local Ray or a cluster (:mod:`.ray`).

What they share (options, protocol, chunking, the cores at hand) is in :mod:`.base`; the
registry that names them is here.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from hyper_trainers.core.evaluators.auto import AutoEvaluator
from hyper_trainers.core.evaluators.base import Evaluator, EvaluatorOptions
from hyper_trainers.core.evaluators.process import ProcessEvaluator
from hyper_trainers.core.evaluators.ray import RayEvaluator
from hyper_trainers.core.evaluators.serial import SerialEvaluator
from hyper_trainers.core.rollout import RolloutSpec

EvaluatorFactory = Callable[[RolloutSpec, EvaluatorOptions], Any]

#: Name → evaluator class; the CLI's ``--evaluator`` choices and the tests come from here.
EVALUATORS: dict[str, EvaluatorFactory] = {
    "auto": AutoEvaluator,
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
