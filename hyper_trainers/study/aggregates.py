"""Aggregate measures of a setting's runs with their intervals, after rliable (Agarwal et al.,
"Deep RL at the edge of the statistical precipice", NeurIPS 2021): the interquartile mean
(IQM), the probability of improvement, performance profiles and IQM curves over env steps.

Why: with 5–30 runs a setting, a median jumps between runs and a mean follows its one outlier;
the IQM (the mean of the middle half of the runs) is between the two, and with the intervals
below it says how far a setting's runs could be from what another sample would show. The
probability of improvement P(a better than b) says how often one setting's run beats the
other's, which is what a reader of a Mann–Whitney test wants to know, as a number with an
interval rather than a p-value.

* **IQM** is rliable's ``aggregate_iqm``: ``scipy.stats.trim_mean(scores, 0.25)`` over all runs
  (and tasks), ⌊n/4⌋ runs cut at each end. A run that never reached a level is +∞ there (lower
  is better), so the IQM is ∞ when a never-run falls in the middle half.
* **Intervals** are rliable's stratified percentile bootstrap: each resample draws each task's
  runs with replacement within that task (a study has one task, the env, so this is the plain
  bootstrap of runs), the statistic of every resample, and the 2.5 % and 97.5 % points of them
  (linear interpolation, as ``numpy.percentile``, rliable's ``method='percentile'``). Two
  settings' runs are resampled independently (rliable's ``StratifiedIndependentBootstrap``).
  Unlike rliable, which draws from NumPy's global state, every draw here comes from the
  caller's seeded Generator, and resamples are drawn in chunks, so memory stays bounded.
* **Probability of improvement** is rliable's ``probability_of_improvement``: U / (n·m) of a
  one-sided Mann–Whitney U, ties counting ½, averaged over tasks; here "improvement" follows the
  measure (a higher fitness, a lower time to a level), so 0.5 is "neither tends to be better".
* **Performance profiles**: the share of runs whose score is above τ, for each τ (rliable's
  ``run_score_deviation``, strictly above), with its bootstrap band.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from hyper_trainers.study.statistics import CONFIDENCE, check_bootstrap

#: bootstrap resamples per interval, as rliable's examples use (2 000 to 50 000)
RESAMPLES = 10_000
#: scores drawn at once by a bootstrap: bounds the memory (8 MiB of float64) at any size
_CHUNK_VALUES = 2**20

#: a statistic of resampled scores: (resamples, runs, tasks) → (resamples, …)
Statistic = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Estimate:
    """A point estimate and its bootstrap interval."""

    value: float
    low: float
    high: float


def _scores(values: Sequence[float] | np.ndarray) -> np.ndarray:
    """Runs × tasks: a 1-D sample is one task."""
    array = np.asarray(values, dtype=float)
    if array.ndim == 1:
        array = array[:, None]
    if array.ndim != 2 or array.shape[0] == 0 or array.shape[1] == 0:
        raise ValueError("scores are a non-empty sample (runs) or matrix (runs × tasks)")
    if np.isnan(array).any():
        raise ValueError("scores hold no NaN (a never-value is ±inf)")
    return array


def trimmed(sorted_runs: np.ndarray) -> np.ndarray:
    """The IQM of each row of ``(…, values)`` already sorted on its last axis: the mean of
    what is left when ⌊n/4⌋ values are cut at each end (``scipy.stats.trim_mean``)."""
    n = sorted_runs.shape[-1]
    cut = int(0.25 * n)
    middle = sorted_runs[..., cut : n - cut]
    with np.errstate(invalid="ignore"):
        return np.mean(middle, axis=-1)


def _iqm_of(resampled: np.ndarray) -> np.ndarray:
    flat = resampled.reshape(resampled.shape[0], -1)
    return trimmed(np.sort(flat, axis=1))


def iqm(scores: Sequence[float] | np.ndarray) -> float:
    """The interquartile mean of every run (and task): rliable's ``aggregate_iqm``."""
    return float(_iqm_of(_scores(scores)[None])[0])


def _resamples(
    scores: np.ndarray, rng: np.random.Generator, resamples: int, statistic: Statistic
) -> np.ndarray:
    """``statistic`` of ``resamples`` stratified bootstrap resamples of ``scores`` (runs drawn
    within each task), in chunks."""
    runs, tasks = scores.shape
    rows = max(1, _CHUNK_VALUES // scores.size)
    found = []
    for start in range(0, resamples, rows):
        picks = rng.integers(0, runs, size=(min(rows, resamples - start), runs, tasks))
        found.append(statistic(scores[picks, np.arange(tasks)]))
    return np.concatenate(found)


def _interval(values: np.ndarray, confidence: float) -> tuple[np.ndarray, np.ndarray]:
    """The percentile interval over axis 0 (linear interpolation, as rliable's); where both
    neighbours of a bound are the same infinity (never-runs), that infinity, not ∞ − ∞."""
    tail = (1 - confidence) / 2
    points = [100 * tail, 100 * (1 - tail)]
    with np.errstate(invalid="ignore"):
        bounds = np.percentile(values, points, axis=0)
    lower = np.percentile(values, points, axis=0, method="lower")
    bounds = np.where(np.isnan(bounds), lower, bounds)
    return bounds[0], bounds[1]


def iqm_interval(
    scores: Sequence[float] | np.ndarray,
    rng: np.random.Generator,
    resamples: int = RESAMPLES,
    confidence: float = CONFIDENCE,
) -> Estimate:
    """The IQM and its stratified-bootstrap percentile interval."""
    check_bootstrap(resamples, confidence)
    x = _scores(scores)
    low, high = _interval(_resamples(x, rng, resamples, _iqm_of), confidence)
    return Estimate(iqm(x), float(low), float(high))


def _improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(a run of x is above a run of y), ties ½, per resample, averaged over tasks:
    ``x`` (resamples, n, tasks), ``y`` (resamples, m, tasks)."""
    above = (x[:, :, None, :] > y[:, None, :, :]).mean(axis=(1, 2))
    tied = (x[:, :, None, :] == y[:, None, :, :]).mean(axis=(1, 2))
    return np.asarray((above + 0.5 * tied).mean(axis=-1))


def probability_of_improvement(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    rng: np.random.Generator,
    lower_is_better: bool = False,
    resamples: int = RESAMPLES,
    confidence: float = CONFIDENCE,
) -> Estimate:
    """P(a's run is better than b's) = U / (n·m) and its interval, a's and b's runs resampled
    independently (both stratified by task). With ``lower_is_better`` (a time to a level) a
    run is better when it is lower."""
    check_bootstrap(resamples, confidence)
    sign = -1.0 if lower_is_better else 1.0
    x, y = sign * _scores(a), sign * _scores(b)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"a has {x.shape[1]} task(s) and b {y.shape[1]}")
    point = float(_improvement(x[None], y[None])[0])
    # one chunk holds a's and b's resamples and the n × m comparison of each
    rows = max(1, _CHUNK_VALUES // (x.shape[0] * y.shape[0] * x.shape[1]))
    found = []
    for start in range(0, resamples, rows):
        count = min(rows, resamples - start)
        tasks = np.arange(x.shape[1])
        xs = x[rng.integers(0, x.shape[0], size=(count, *x.shape)), tasks]
        ys = y[rng.integers(0, y.shape[0], size=(count, *y.shape)), tasks]
        found.append(_improvement(xs, ys))
    low, high = _interval(np.concatenate(found), confidence)
    return Estimate(point, float(low), float(high))


@dataclass(frozen=True)
class Profile:
    """A performance profile: for each τ, the share of runs scoring above it, and its band."""

    taus: np.ndarray
    share: np.ndarray
    low: np.ndarray
    high: np.ndarray


def performance_profile(
    scores: Sequence[float] | np.ndarray,
    taus: Sequence[float] | np.ndarray,
    rng: np.random.Generator,
    resamples: int = RESAMPLES,
    confidence: float = CONFIDENCE,
) -> Profile:
    """The share of runs (over tasks) scoring strictly above each τ, with its bootstrap band."""
    check_bootstrap(resamples, confidence)
    x = _scores(scores)
    grid = np.asarray(taus, dtype=float)

    def above(resampled: np.ndarray) -> np.ndarray:
        flat = resampled.reshape(resampled.shape[0], -1)
        return np.asarray((flat[:, :, None] > grid).mean(axis=1))

    share = above(x[None])[0]
    low, high = _interval(_resamples(x, rng, resamples, above), confidence)
    return Profile(grid, share, low, high)


def step_values(x: np.ndarray, y: np.ndarray, at: np.ndarray) -> np.ndarray:
    """A run's best so far at each of ``at``: the value of its last row at or before it
    (NaN before its first row)."""
    index = np.searchsorted(x, at, side="right") - 1
    return np.where(index >= 0, y[np.maximum(index, 0)], np.nan)


@dataclass(frozen=True)
class Curve:
    """The IQM over runs of the best so far at each env-step count, and its band."""

    env_steps: np.ndarray
    iqm: np.ndarray
    low: np.ndarray
    high: np.ndarray


def iqm_curve(
    runs: Sequence[tuple[np.ndarray, np.ndarray]],
    rng: np.random.Generator,
    points: int = 60,
    resamples: int = 2_000,
    confidence: float = CONFIDENCE,
) -> Curve:
    """The IQM of the runs' best so far against env steps (``runs``: each run's env steps and
    best so far, as metrics.csv has them) at ``points`` log-spaced counts from where every run
    has a value to where the first run ends, with each count's bootstrap interval (the same
    resampled runs at every count, so the band is of curves)."""
    check_bootstrap(resamples, confidence)
    if not runs or points < 2:
        raise ValueError("an IQM curve needs at least one run and two points")
    start = max(float(x[0]) for x, _ in runs)
    end = min(float(x[-1]) for x, _ in runs)
    at = np.unique(np.geomspace(max(start, 1.0), max(end, start, 1.0), points))
    values = np.stack([step_values(np.asarray(x), np.asarray(y), at) for x, y in runs])
    iqms = trimmed(np.sort(values.T, axis=-1))  # (counts,)
    rows = max(1, _CHUNK_VALUES // values.size)
    found = []
    for first in range(0, resamples, rows):
        picks = rng.integers(0, len(runs), size=(min(rows, resamples - first), len(runs)))
        found.append(trimmed(np.sort(np.swapaxes(values[picks], 1, 2), axis=-1)))
    low, high = _interval(np.concatenate(found), confidence)
    return Curve(at, iqms, low, high)
