"""Evaluators: turn a population's network parameters into fitness, serially or in parallel.

All of them run the same :class:`~hyper_trainers.core.rollout.Rollout` on chunks of the population
and follow its seeding contract, so for one seed they return identical fitness:

* ``auto`` (the CLI's default): ``serial`` unless a short probe of the env at the population's
  size predicts ``process`` faster on the cores at hand (:mod:`.auto`, its model :mod:`.costs`).
* ``serial``: the whole population in one vector env in this process (:mod:`.serial`).
* ``process``: chunks on worker processes that survive a killed worker (:mod:`.process`).
* ``ray``: chunks as Ray tasks with retries, on a local Ray or a cluster (:mod:`.ray`).

Each is a class on :class:`~.base.Evaluator`, the base that owns the lifecycle (start, chunks,
evaluate, close) and what they share (options, the cores at hand): :mod:`.base`. The registry
that names them is here; a new evaluator is a class on the base and a line in it.
"""

from __future__ import annotations

from hyper_trainers.core.evaluators.auto import AutoEvaluator
from hyper_trainers.core.evaluators.base import Evaluator, EvaluatorOptions
from hyper_trainers.core.evaluators.process import ProcessEvaluator
from hyper_trainers.core.evaluators.ray import RayEvaluator
from hyper_trainers.core.evaluators.serial import SerialEvaluator
from hyper_trainers.core.rollout import RolloutSpec

#: Name → evaluator class; the CLI's ``--evaluator`` choices, the run config's check of the
#: evaluator options (each class's ``option_names``) and the tests come from here.
EVALUATORS: dict[str, type[Evaluator]] = {
    "auto": AutoEvaluator,
    "serial": SerialEvaluator,
    "process": ProcessEvaluator,
    "ray": RayEvaluator,
}


def make_evaluator(name: str, spec: RolloutSpec, options: EvaluatorOptions) -> Evaluator:
    """The evaluator registered as ``name`` (see :data:`EVALUATORS`), built for ``spec``."""
    try:
        evaluator = EVALUATORS[name]
    except KeyError:
        raise ValueError(
            f"unknown evaluator '{name}'; choose one of {', '.join(EVALUATORS)}"
        ) from None
    return evaluator(spec, options)
