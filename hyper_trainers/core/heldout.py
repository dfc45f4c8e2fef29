"""Scoring a generation's best controllers on episodes selection never sees (held-out sets).

Evolved controllers can learn the episodes they are scored on (one road, one start pose) rather
than the task; a held-out set (other starts, other tracks) shows it. Each generation, the
``top`` individuals by training fitness are played on every set's episodes, all of them on the
same episodes (``RolloutSpec.shared_episodes``: seeds ``seed … seed + K - 1``, the same in every
generation), and their scores become metrics.csv columns (:func:`heldout_columns`). Nothing of
it reaches the algorithm, and its env steps are counted apart from the run's budget.

The sets are played here, in the trainer's process, through the rollout every evaluator runs:
the numbers do not depend on the evaluator or on how it splits the population.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.rollout import Rollout, RolloutSpec

#: metrics.csv's column of the held-out env steps so far (counted in no budget)
HELDOUT_STEPS = "heldout_env_steps"


@dataclass(frozen=True, eq=False)
class HeldoutEpisodes:
    """One held-out set: its name (in its columns), its episodes (a spec whose
    ``shared_episodes`` is set) and the first episode's seed."""

    name: str
    spec: RolloutSpec
    seed: int


def heldout_columns(name: str, top: int, measures: Sequence[str]) -> tuple[str, ...]:
    """The columns of the held-out set ``name``: its score of the generation's best, the median
    of the ``top`` best's scores, and the best's mean of each measure there."""
    prefix = f"heldout_{name}_"
    return (f"{prefix}best", f"{prefix}top{top}_median", *(prefix + m for m in measures))


def ranked(fitness: np.ndarray, top: int) -> np.ndarray:
    """The indices of the ``top`` fittest, fittest first (NaN last; ties in population order,
    so that the first is the generation's best as the run folder names it)."""
    f = np.where(np.isnan(fitness), -np.inf, np.asarray(fitness, dtype=np.float64))
    return np.argsort(-f, kind="stable")[:top]


class HeldoutScorer:
    """Plays the generation's ``top`` best on each held-out set; keeps the envs for reuse."""

    def __init__(self, sets: Sequence[HeldoutEpisodes], top: int) -> None:
        self.sets = tuple(sets)
        self.top = top
        self._rollout = Rollout()

    def score(self, params: NetworkParams, fitness: np.ndarray) -> tuple[dict[str, float], int]:
        """The held-out columns for a generation of networks ``params`` scored ``fitness`` in
        training, and the env steps their episodes took."""
        chosen = params[ranked(fitness, self.top)]
        row: dict[str, float] = {}
        steps = 0
        for held in self.sets:
            evaluation = self._rollout.run(held.spec, chosen, held.seed)
            steps += evaluation.env_steps
            best, median, *measures = heldout_columns(held.name, self.top, held.spec.measures)
            row[best] = float(evaluation.fitness[0])
            row[median] = float(np.median(evaluation.fitness))
            values = evaluation.measures_of(0)
            row.update(zip(measures, (values[m] for m in held.spec.measures), strict=True))
        return row, steps

    def close(self) -> None:
        self._rollout.close()
