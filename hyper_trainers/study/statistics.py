"""Two settings' runs compared: a Mann–Whitney U test and a bootstrap interval of the medians'
difference.

A sample is one number per run of one measure: the generation or env step at which a run first
reached a level (lower is better), or its best fitness at an env-step budget (higher is better).
A run that never reached the level has no number; it counts as **never**, the worst value there
is: ``math.inf`` where lower is better, ``-math.inf`` where higher is better. So never-runs rank
last, and never-runs tie with each other.

* **The test** is two-sided and rank-based, so it reads only the order of the runs: never ranks
  last, whatever the budget. Its p-value is exact: the share of the ways of splitting the pooled
  runs into two groups of the samples' sizes whose U is at least as far out as the observed one
  (the permutation distribution of U, ties kept as midranks; twice the smaller one-sided
  share, at most 1). Studies have few runs (3–10) and many ties (generations are small
  integers, never-runs all tie), where scipy's ``method="exact"`` ignores the ties and its
  normal approximation is coarse; its docs advise a permutation test there, which this is,
  computed by counting rank sums instead of enumerating splits (milliseconds, not seconds).
  Above :data:`EXACT_UP_TO` pooled runs it is scipy's tie-corrected normal approximation.
* **The interval** is a percentile bootstrap of median(a) − median(b): each sample resampled
  with replacement :data:`RESAMPLES` times from a generator seeded by the caller, the 2.5 %
  and 97.5 % points of the differences (``inverted_cdf``: values that occurred, no
  interpolation between them). Differences are of extended reals: never − a number is +∞
  (where lower is better: a's median run never reaches the level), a number − never is −∞,
  and never − never is 0 (both never: no difference). So a bound of ±∞ says that in more than
  2.5 % of the resamples one median was never and the other was not.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

#: bootstrap resamples per interval: the 2.5 % point is then the 250th of 10 000 differences
RESAMPLES = 10_000
#: the interval's coverage
CONFIDENCE = 0.95
#: the largest pooled sample whose p-value is exact: counting the rank sums costs about
#: pooled × smaller sample × pooled² operations (5·10⁷ at 50 + 50 runs, 0.1 s), and at 100
#: runs the normal approximation is already within about 10⁻³ of the exact p
EXACT_UP_TO = 100
#: the p-value below which a report says that two settings differ
ALPHA = 0.05
#: bootstrap rows drawn at once: bounds the memory (8 MiB of indices) at any sample size
_CHUNK_VALUES = 2**20


@dataclass(frozen=True)
class MannWhitney:
    """A two-sided Mann–Whitney U test.

    Attributes:
        u: sample a's U: the pairs (a run of a, a run of b) in which a's value is larger,
            ties counting ½ (0 … n_a·n_b; n_a·n_b / 2 when neither tends to be larger).
        p: the two-sided p-value.
        method: ``exact`` (the permutation distribution) or ``asymptotic`` (normal, corrected
            for ties and continuity).
    """

    u: float
    p: float
    method: str


@dataclass(frozen=True)
class MedianDifference:
    """median(a) − median(b) and its bootstrap interval, in extended reals (see the module)."""

    difference: float
    low: float
    high: float


@dataclass(frozen=True)
class Comparison:
    """Two samples of one measure compared.

    Attributes:
        n_a: runs in sample a.
        n_b: runs in sample b.
        never_a: runs of a that are never (±∞).
        never_b: runs of b that are never.
        median_a: a's median (±∞ when half or more of its runs are never).
        median_b: b's median.
        test: the Mann–Whitney U test.
        interval: the difference of the medians and its bootstrap interval.
    """

    n_a: int
    n_b: int
    never_a: int
    never_b: int
    median_a: float
    median_b: float
    test: MannWhitney
    interval: MedianDifference

    @property
    def differs(self) -> bool:
        """Whether the test finds a difference (p < :data:`ALPHA`)."""
        return self.test.p < ALPHA


def _sample(values: Sequence[float] | np.ndarray) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 1 or len(array) == 0:
        raise ValueError("a sample is a non-empty sequence of numbers")
    if np.isnan(array).any():
        raise ValueError("a sample holds no NaN (a never-value is ±inf)")
    return array


def difference(x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
    """x − y in extended reals, with ∞ − ∞ = 0 (never and never do not differ)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.where(x == y, 0.0, x - y)


def _exact_p(a: np.ndarray, b: np.ndarray) -> float:
    """The two-sided p-value of a's rank sum under every split of the pooled runs."""
    ranks = stats.rankdata(np.concatenate([a, b]))
    doubled = np.rint(2 * ranks).astype(np.int64)  # midranks are multiples of ½
    # count the smaller sample's sets: a's tail and b's are the same splits seen from each side
    observed = doubled[: len(a)] if len(a) <= len(b) else doubled[len(a) :]
    small = len(observed)
    total = int(doubled.sum())
    # counts[k, s]: the sets of k pooled runs whose doubled ranks sum to s (0/1 knapsack: each
    # run joins a set at most once, so every row is updated from the counts before this run)
    counts = np.zeros((small + 1, total + 1))
    counts[0, 0] = 1.0
    for rank in doubled:
        counts[1:, rank:] = counts[1:, rank:] + counts[:-1, : total + 1 - rank]
    splits = counts[small]  # whole numbers, exact in float64 below 2⁵³ (C(56, 28))
    s = int(observed.sum())
    tail = min(splits[: s + 1].sum(), splits[s:].sum())
    return float(min(1.0, 2 * tail / splits.sum()))


def mann_whitney(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> MannWhitney:
    """The two-sided Mann–Whitney U test of ``a`` against ``b`` (never-values are ±inf)."""
    x, y = _sample(a), _sample(b)
    ranks = stats.rankdata(np.concatenate([x, y]))  # ±inf rank last or first, tied among them
    result = stats.mannwhitneyu(ranks[: len(x)], ranks[len(x) :], method="asymptotic")
    u = float(result.statistic)
    if len(x) + len(y) <= EXACT_UP_TO:
        return MannWhitney(u, _exact_p(x, y), "exact")
    p = float(result.pvalue)
    return MannWhitney(u, 1.0 if math.isnan(p) else p, "asymptotic")


def check_bootstrap(resamples: int, confidence: float) -> None:
    """A bootstrap's settings: at least one resample, a confidence within (0, 1)."""
    if resamples < 1 or not 0 < confidence < 1:
        raise ValueError("resamples must be at least 1 and confidence within (0, 1)")


def _resampled_medians(x: np.ndarray, rng: np.random.Generator, resamples: int) -> np.ndarray:
    rows = max(1, _CHUNK_VALUES // len(x))
    medians = []
    for start in range(0, resamples, rows):
        picks = rng.integers(0, len(x), size=(min(rows, resamples - start), len(x)))
        medians.append(np.median(x[picks], axis=1))
    return np.concatenate(medians)


def median_difference(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    rng: np.random.Generator,
    resamples: int = RESAMPLES,
    confidence: float = CONFIDENCE,
) -> MedianDifference:
    """median(a) − median(b) and its percentile-bootstrap interval (see the module)."""
    x, y = _sample(a), _sample(b)
    check_bootstrap(resamples, confidence)
    point = float(difference(np.median(x), np.median(y)))
    differences = difference(
        _resampled_medians(x, rng, resamples), _resampled_medians(y, rng, resamples)
    )
    tail = (1 - confidence) / 2
    low, high = np.quantile(differences, [tail, 1 - tail], method="inverted_cdf")
    return MedianDifference(point, float(low), float(high))


def seeded_rng(*parts: str) -> np.random.Generator:
    """A generator seeded from ``parts`` (e.g. the study's identity, the pair, the measure): the
    same parts give the same interval, byte for byte, in every report."""
    digest = hashlib.sha256("\0".join(parts).encode()).digest()
    return np.random.default_rng(int.from_bytes(digest[:16], "little"))


def compare(
    a: Sequence[float],
    b: Sequence[float],
    rng: np.random.Generator,
    resamples: int = RESAMPLES,
) -> Comparison:
    """The test and the interval of two samples of one measure (never-values are ±inf)."""
    x, y = _sample(a), _sample(b)
    return Comparison(
        n_a=len(x),
        n_b=len(y),
        never_a=int(np.isinf(x).sum()),
        never_b=int(np.isinf(y).sum()),
        median_a=float(np.median(x)),
        median_b=float(np.median(y)),
        test=mann_whitney(x, y),
        interval=median_difference(x, y, rng, resamples),
    )


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm–Bonferroni adjusted p-values, in the order given: the k-th smallest of m times
    m − k + 1, made non-decreasing, at most 1. A test whose adjusted p is below α survives the
    family's correction at a family-wise error rate α, whichever of its nulls are true."""
    p = np.asarray(p_values, dtype=float)
    if p.ndim != 1 or np.isnan(p).any() or ((p < 0) | (p > 1)).any():
        raise ValueError("p-values are a sequence of numbers in [0, 1]")
    m = len(p)
    order = np.argsort(p, kind="stable")
    scaled = np.minimum(1.0, (m - np.arange(m)) * p[order])
    adjusted = np.empty(m)
    adjusted[order] = np.maximum.accumulate(scaled)
    return [float(v) for v in adjusted]
