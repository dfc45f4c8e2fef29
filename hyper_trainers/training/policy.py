"""A trained controller acting from Python: :func:`load_policy` (``docs/python_api.md``).

The policy is the one ``hyper-train replay`` plays, whatever kind of run made it (an evolution
run's network, through the rollout's own policy, so it acts as in training, bit for bit; a PPO
run's best model, deterministic): one observation → one action for a single env, and, from
:meth:`LoadedPolicy.batch`, a batch of observations → a batch of actions for a vector env.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym

from hyper_trainers.runs.replay import Policy, ReplayParts
from hyper_trainers.training.kinds import run_kind_of


class Acting:
    """A policy: ``policy(obs)`` → the action (a batch policy's: a batch of actions), and
    ``policy.reset()``, due at the start of every episode (a network's recurrent state)."""

    def __init__(self, act: Policy, reset: Callable[[], None]) -> None:
        self._act = act
        self._reset = reset

    def __call__(self, obs: Any) -> Any:
        return self._act(obs)

    def reset(self) -> None:
        self._reset()


class LoadedPolicy(Acting):
    """A run's controller as a single env's policy, with what the run folder says of it.

    Attributes:
        fitness: its logged fitness (None if not finite).
        seeds: the episode seeds of that score (mean fitness over them).
        measure: the run's fitness measure (``return``, an info key, …).
        max_steps: the run's episode cap (None: the env's own).
    """

    def __init__(self, parts: ReplayParts) -> None:
        super().__init__(*parts.make_policy())
        self._parts = parts
        self.fitness = parts.controller.fitness
        self.seeds = parts.controller.seeds
        self.measure = parts.measure
        self.max_steps = parts.max_steps

    def make_env(self, render_mode: str | None = None) -> gym.Env | gym.vector.VectorEnv:
        """The env the run trained in (a team run's: its vector env of one arena)."""
        return self._parts.make_env(render_mode)

    def batch(self, n: int) -> Acting:
        """A fresh policy for ``n`` envs of a vector env: their ``n`` observations, batched as
        the vector env returns them, → their ``n`` actions (a team run's: ``n`` arenas of its
        robots), each env with a state of its own; reset it when the vector env resets."""
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"batch: expected a number of envs >= 1, got {n!r}")
        assert self._parts.make_batch_policy is not None  # every run kind gives one
        return Acting(*self._parts.make_batch_policy(n))


def load_policy(folder: str | Path, generation: int | None = None) -> LoadedPolicy:
    """The best controller of the run in ``folder`` (or generation ``generation``'s best), as
    a policy; ``RunFolderError``/``ReplayError`` for a folder that is not a finished run's."""
    folder = Path(folder)
    return LoadedPolicy(run_kind_of(folder).replay(folder, generation))
