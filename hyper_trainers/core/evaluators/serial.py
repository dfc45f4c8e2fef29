"""The serial evaluator: the whole population in one vector env in this process (native vector
mode when the env has a batch-independent one, else Gymnasium's sync vector env)."""

from __future__ import annotations

from hyper_trainers.core.evaluators.base import EvaluatorOptions, chunk_bounds
from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.rollout import Evaluation, Rollout, RolloutSpec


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

    @property
    def rollout(self) -> Rollout:
        """The rollout whose envs this evaluator keeps (``auto``'s probe runs in them, so the
        serial batch's env is built once)."""
        return self._rollout

    def close(self) -> None:
        self._rollout.close()

    def __enter__(self) -> SerialEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
