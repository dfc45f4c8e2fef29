"""What random search's draws show, and random search as a reference on other settings' curves.

A random-search run (``algorithm: {name: random}``) draws every individual afresh from its
initializer, so its evaluated individuals are independent draws from one distribution, and a
run's best so far says less than the draws themselves: the share of draws past a fitness level
estimates the chance p that one draw gets there, whatever the runs' lengths. Pooled over a setting's
runs (every individual of every generation, from ``population.npz``), per level (the study's
target and each milestone):

* the share k / n of the n draws that scored at least the level (a draw whose episode broke,
  NaN, is a draw that did not), with its exact (Clopper–Pearson) 95 % interval, which holds at
  any n and at k = 0, where it is [0, upper];
* n½ = ln ½ / ln(1 − p): the draws for an even chance that at least one is past the level
  (rounded up, the median of the draws random search takes to first pass it; 1 at p = ½, 0
  when every draw is past), and n½ times the env steps one draw costs (the runs' env steps
  over their draws, an individual's episodes together). Its interval comes from the share's
  ends; with no draw past the level, n½ is more than the upper end's.

``random_draws.csv`` holds these (:data:`COLUMNS`); :func:`same_evaluations` is random search's
median best so far at another setting's generations, for that setting's convergence figure.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from hyper_trainers.runs import plots
from hyper_trainers.runs.atomic import atomic_write_csv
from hyper_trainers.study.config import SettingSpec, StudySpec, run_folder
from hyper_trainers.study.statistics import CONFIDENCE

#: the algorithm whose settings' draws are reported
RANDOM = "random"

#: ``random_draws.csv``'s columns, one row per random setting and level; ``inf`` is "more than
#: any number" (no draw past the level: the share's lower end is 0)
COLUMNS = (
    "setting",
    "level",
    "runs",  # finished runs pooled (those with a population.npz)
    "draws",  # individuals evaluated, all runs
    "past_level",  # draws whose fitness is at least the level
    "share",  # past_level / draws
    "share_low",  # its exact 95 % (Clopper–Pearson) interval
    "share_high",
    "env_steps_per_draw",  # the runs' env steps over their draws
    "draws_for_even_chance",  # n½ = ln ½ / ln(1 − share)
    "draws_for_even_chance_low",  # from share_high
    "draws_for_even_chance_high",  # from share_low
    "env_steps_for_even_chance",  # n½ × env_steps_per_draw, and its interval
    "env_steps_for_even_chance_low",
    "env_steps_for_even_chance_high",
)


def is_random(setting: SettingSpec) -> bool:
    """Whether ``setting`` is random search: its runs' individuals are independent draws."""
    return setting.algo == RANDOM


@dataclass(frozen=True)
class Draws:
    """A setting's draws pooled over its finished runs.

    Attributes:
        fitness: every draw's fitness, run after run, each in ask() order.
        env_steps: the runs' env steps together.
        runs: how many runs were pooled.
    """

    fitness: np.ndarray
    env_steps: int
    runs: int


def read_draws(folders: Sequence[Path]) -> Draws:
    """The draws of the runs in ``folders`` that have a ``population.npz`` (the others have not
    finished a generation: skipped, as the study writes its report only once every run has).
    A population that is not one, or whose generations are not its ``metrics.csv``'s rows,
    raises :class:`~hyper_trainers.runs.plots.PlotError` naming the file."""
    fitness: list[np.ndarray] = []
    env_steps = runs = 0
    for folder in folders:
        path = Path(folder) / "population.npz"
        if not path.exists():
            continue
        runs += 1
        generations = plots.read_population(folder)
        metrics = plots.read_metrics(folder)
        if len(generations) != len(metrics["generation"]):
            raise plots.PlotError(
                f"'{path}' holds {len(generations)} generations and metrics.csv "
                f"{len(metrics['generation'])}: the run folder is damaged"
            )
        fitness += generations
        env_steps += int(metrics["env_steps"][-1])
    flat = np.concatenate(fitness).astype(np.float64) if fitness else np.zeros(0)
    return Draws(flat, env_steps, runs)


def share_interval(k: int, n: int) -> tuple[float, float]:
    """The exact (Clopper–Pearson) interval of a share of k in n, at :data:`CONFIDENCE`."""
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=CONFIDENCE, method="exact")
    return float(ci.low), float(ci.high)


def draws_for_even_chance(p: float) -> float:
    """n½ = ln ½ / ln(1 − p): after this many draws, each past a level with chance p, at least
    one is past it with chance ½; ∞ at p = 0, 0 at p = 1."""
    if p <= 0:
        return math.inf
    if p >= 1:
        return 0.0
    return math.log(0.5) / math.log1p(-p)


def level_row(setting: str, level: float, draws: Draws) -> dict[str, Any]:
    """One row of ``random_draws.csv``."""
    n = draws.fitness.size
    k = int(np.sum(draws.fitness >= level))  # NaN compares False: a broken draw is not past
    low, high = share_interval(k, n)
    per_draw = draws.env_steps / n
    needed = [draws_for_even_chance(p) for p in (k / n, high, low)]
    return {
        "setting": setting,
        "level": level,
        "runs": draws.runs,
        "draws": n,
        "past_level": k,
        "share": k / n,
        "share_low": low,
        "share_high": high,
        "env_steps_per_draw": per_draw,
        "draws_for_even_chance": needed[0],
        "draws_for_even_chance_low": needed[1],
        "draws_for_even_chance_high": needed[2],
        "env_steps_for_even_chance": needed[0] * per_draw,
        "env_steps_for_even_chance_low": needed[1] * per_draw,
        "env_steps_for_even_chance_high": needed[2] * per_draw,
    }


def random_draws(study: StudySpec, out: Path) -> list[dict[str, Any]]:
    """``random_draws.csv``'s rows: each random setting with a finished run, on the target and
    each milestone; none when the study has no random setting."""
    levels = list(dict.fromkeys((study.target, *study.milestones)))
    found = []
    for setting in filter(is_random, study.settings):
        folders = [run_folder(out, setting.name, s) for s in range(study.seeds_of(setting))]
        draws = read_draws(folders)
        if draws.fitness.size:
            found += [level_row(setting.name, level, draws) for level in levels]
    return found


def write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> Path:
    """``random_draws.csv`` (:data:`COLUMNS`)."""
    return atomic_write_csv(Path(path), rows, COLUMNS)


def same_evaluations(
    reference: Sequence[dict[str, np.ndarray]], runs: Sequence[dict[str, np.ndarray]]
) -> tuple[np.ndarray, np.ndarray]:
    """``reference``'s median best so far (random search's runs' metrics) after as many
    evaluations as ``runs`` (another setting's) had made by each of their generations:
    (generations, values), for ``runs``' convergence figure.

    The reference's median is the step function of its runs' best so far against their
    evaluations (:func:`plots.median_curve`, where at least half of them got that far); it is
    read at the median over ``runs`` of the evaluations made by each generation, the same for
    every run when the population size is fixed. Generations before the reference's first
    evaluations, or past its last, have no value and are left out."""
    x, y = plots.median_curve(
        [m["evaluations"] for m in reference], [m["best_so_far"] for m in reference], steps=True
    )
    generations, evaluations = plots.median_curve(
        [m["generation"] for m in runs], [m["evaluations"] for m in runs], steps=False
    )
    at = np.searchsorted(x, evaluations, side="right") - 1
    known = (at >= 0) & (evaluations <= x[-1])
    return generations[known], y[at[known]]
