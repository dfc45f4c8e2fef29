"""The serial evaluator: the whole population in one vector env in this process (native vector
mode when the env has a batch-independent one, else Gymnasium's sync vector env)."""

from __future__ import annotations

from typing import ClassVar

from hyper_trainers.core.evaluators.base import Evaluator, EvaluatorOptions
from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.rollout import Evaluation, Rollout, RolloutSpec


class SerialEvaluator(Evaluator):
    """The whole population as one batch in this process (``chunk_size``: batches of that
    many, one after another)."""

    option_names: ClassVar[frozenset[str]] = frozenset({"chunk_size"})
    evaluates: ClassVar[str] = "in this process"

    def __init__(self, spec: RolloutSpec, options: EvaluatorOptions | None = None) -> None:
        super().__init__(spec, options)
        self._rollout = Rollout()

    def run_chunks(
        self, params: NetworkParams, seed: int, bounds: list[tuple[int, int]]
    ) -> list[Evaluation]:
        return [self._rollout.run(self.spec, params[a:b], seed, a) for a, b in bounds]

    @property
    def rollout(self) -> Rollout:
        """The rollout whose envs this evaluator keeps (``auto``'s probe runs in them, so the
        serial batch's env is built once); asking for it starts the evaluator, so that
        :meth:`close` closes them."""
        self.start()
        return self._rollout

    def _stop(self) -> None:
        self._rollout.close()
