"""``hyper_trainers.study.statistics`` on hand-made samples with known answers, and the study
file's ``compare`` key."""

from __future__ import annotations

import itertools
import json
import math
from math import comb, inf

import numpy as np
import pytest
from scipy import stats

from hyper_trainers.cli import main
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.study.config import ALL_PAIRS_UP_TO, StudySpec, load_study
from hyper_trainers.study.statistics import (
    EXACT_UP_TO,
    compare,
    difference,
    mann_whitney,
    median_difference,
    seeded_rng,
)


def test_identical_samples_do_not_differ():
    a = [3.0, 1.0, 4.0, 1.0, 5.0]
    c = compare(a, list(a), seeded_rng("same"))
    assert c.test.p == 1.0 and c.test.u == 12.5 and not c.differs
    assert c.interval.difference == 0.0
    assert c.interval.low <= 0.0 <= c.interval.high


def test_fully_separated_samples_have_the_exact_p():
    """5 against 5, every a below every b: U = 0, and only 2 of the C(10, 5) = 252 splits are
    that far out (all a lowest, all a highest)."""
    low, high = [1.0, 2.0, 3.0, 4.0, 5.0], [6.0, 7.0, 8.0, 9.0, 10.0]
    test = mann_whitney(low, high)
    assert test.method == "exact" and test.u == 0.0
    assert test.p == pytest.approx(2 / 252, rel=1e-12)
    assert mann_whitney(high, low).u == 25.0
    assert test.p == pytest.approx(stats.mannwhitneyu(low, high, method="exact").pvalue)


def test_ties_are_midranks_in_an_exact_permutation_p():
    """a = 1, 1, 2 and b = 2, 3, 3: midranks 1.5 1.5 | 3.5 3.5 | 5.5 5.5, a's sum 6.5, the
    smallest possible; 2 of the 20 splits reach it (both 1.5s and either 3.5), so p = 2 · 2/20."""
    test = mann_whitney([1, 1, 2], [2, 3, 3])
    assert test.u == 0.5
    assert test.p == pytest.approx(0.2, rel=1e-12)


def _u(a, b) -> float:
    """U by its definition: the pairs in which a's value is larger, ties ½."""
    return sum((x > y) + (x == y) / 2 for x in a for y in b)


@pytest.mark.parametrize("seed", range(4))
def test_the_exact_p_is_every_split_enumerated(seed):
    """On tied samples with never-values, the rank-sum count gives the permutation test's p:
    U of every way to split the pooled runs into groups of a's and b's sizes, two-sided as
    twice the smaller tail."""
    rng = np.random.default_rng(seed)
    a = rng.integers(0, 4, 6).astype(float)
    b = rng.integers(1, 5, 5).astype(float)
    a[rng.random(6) < 0.3] = inf
    b[0] = inf
    pooled = np.concatenate([a, b])
    observed = _u(a, b)
    splits = []
    for chosen in itertools.combinations(range(len(pooled)), len(a)):
        rest = [i for i in range(len(pooled)) if i not in chosen]
        splits.append(_u(pooled[list(chosen)], pooled[rest]))
    below = sum(u <= observed for u in splits) / len(splits)
    above = sum(u >= observed for u in splits) / len(splits)
    ours = mann_whitney(a, b)
    assert ours.u == observed
    assert ours.p == pytest.approx(min(1.0, 2 * min(below, above)), rel=1e-12)


def test_never_ranks_last_and_never_runs_tie():
    """a = 1, 2, never and b = never × 3: ranks 1, 2 and four tied at 4.5; a's sum 7.5 is the
    smallest of the sums (7.5 in 4 of 20 splits), so p = 2 · 4/20."""
    test = mann_whitney([1, 2, inf], [inf, inf, inf])
    assert test.u == 1.5 and test.p == pytest.approx(0.4, rel=1e-12)
    # a's never against b's 10¹²: never is the larger (1, not the ½ of a tie)
    assert mann_whitney([1, 2, inf], [inf, inf, 10**12]).u == 2.0
    # the median of b is never, a's is 2: the difference is −∞; a resample of a is never-median
    # in 7/27 of the cases (two or three never-runs picked), never − never = 0
    i = median_difference([1, 2, inf], [inf, inf, inf], seeded_rng("never"))
    assert i.difference == -inf and (i.low, i.high) == (-inf, 0.0)


def test_all_never_against_all_never_is_no_difference():
    c = compare([inf] * 4, [inf] * 6, seeded_rng("nothing"))
    assert c.test.p == 1.0 and c.test.u == 12.0 and not c.differs
    assert (c.never_a, c.never_b) == (4, 6) and c.median_a == c.median_b == inf
    assert (c.interval.difference, c.interval.low, c.interval.high) == (0.0, 0.0, 0.0)


def test_all_never_against_all_reaching():
    c = compare([inf] * 5, [3, 4, 4, 6, 9], seeded_rng("one side"))
    assert c.test.u == 25.0 and c.test.p == pytest.approx(2 / comb(10, 5))
    assert (c.interval.difference, c.interval.low, c.interval.high) == (inf, inf, inf)


def test_best_at_a_budget_is_higher_is_better_with_minus_inf_for_none():
    a = [0.5, 0.6, 0.7, 0.8, 0.9]
    b = [x + 1 for x in a]
    c = compare(a, b, seeded_rng("fitness"))
    assert c.test.p == pytest.approx(2 / 252) and c.interval.difference == pytest.approx(-1)
    # a run without a value at the budget (-inf) ranks below every run with one
    assert mann_whitney([-inf, 0.1], [0.2, 0.3]).u == 0.0


def test_difference_is_of_extended_reals():
    x = np.array([inf, inf, 3.0, -inf, 2.0])
    y = np.array([inf, 1.0, inf, -inf, 5.0])
    assert difference(x, y).tolist() == [0.0, inf, -inf, 0.0, -3.0]


def test_the_interval_is_reproducible_and_covers_the_true_difference():
    a = np.arange(20.0) + 10  # medians 19.5 and 9.5: the difference is 10
    b = np.arange(20.0)
    first = median_difference(a, b, seeded_rng("study", "a", "b", "m"))
    again = median_difference(a, b, seeded_rng("study", "a", "b", "m"))
    assert first == again  # the same parts, the same bounds (bit for bit)
    other = median_difference(a, b, seeded_rng("study", "a", "b", "other measure"))
    assert other.difference == first.difference == 10.0
    assert (other.low, other.high) != (first.low, first.high)  # independent resamples
    assert first.low < 10.0 < first.high and first.low > 0  # and it excludes no shift
    # the stream is numpy's: a generator from the same seed redraws the same intervals
    assert seeded_rng("x").integers(0, 10**9) == seeded_rng("x").integers(0, 10**9)
    assert seeded_rng("x", "y").integers(0, 10**9) != seeded_rng("xy").integers(0, 10**9)


def test_the_interval_counts_resamples_from_the_tails():
    """With 40 resamples the 95 % interval is the 1st and 39th of the sorted differences."""
    a, b = [1.0, 5.0, 9.0], [0.0, 2.0]
    i = median_difference(a, b, np.random.default_rng(7), resamples=40)
    rng = np.random.default_rng(7)
    ma = np.median(np.asarray(a)[rng.integers(0, 3, (40, 3))], axis=1)
    mb = np.median(np.asarray(b)[rng.integers(0, 2, (40, 2))], axis=1)
    d = np.sort(ma - mb)
    assert (i.low, i.high) == (d[0], d[38])


def test_large_samples_use_the_normal_approximation():
    rng = np.random.default_rng(0)
    a = rng.integers(0, 30, 60).astype(float)
    b = rng.integers(2, 32, EXACT_UP_TO + 1 - 60).astype(float)
    test = mann_whitney(a, b)
    assert test.method == "asymptotic"
    assert test.p == pytest.approx(stats.mannwhitneyu(a, b, method="asymptotic").pvalue)
    assert mann_whitney(a[:50], b[:50]).method == "exact"


@pytest.mark.parametrize("bad", [[], [1.0, math.nan], [[1.0, 2.0]]])
def test_a_sample_is_numbers_or_never(bad):
    with pytest.raises(ValueError, match="sample"):
        mann_whitney(bad, [1.0, 2.0])


# the study file's compare key

BASE = {"name": "s", "env": "CartPole-v1", "seeds": 2}


def _study(names: list[str], **keys) -> dict:
    settings = [
        {"name": n, "algorithm": {"name": "cmaes", "pop_size": 6}, "generations": 2} for n in names
    ]
    return {**BASE, "settings": settings, **keys}


def test_without_compare_every_pair_of_a_small_study():
    small = StudySpec.from_dict(_study(["a", "b", "c"]))
    assert small.pairs() == (("a", "b"), ("a", "c"), ("b", "c"))
    names = [f"s{i}" for i in range(ALL_PAIRS_UP_TO + 1)]
    assert StudySpec.from_dict(_study(names)).pairs() == ()  # too many: name them
    chosen = StudySpec.from_dict(_study(names, compare=[["s3", "s0"]]))
    assert chosen.pairs() == (("s3", "s0"),)
    assert StudySpec.from_dict(_study(["a", "b"], compare=[])).pairs() == ()


@pytest.mark.parametrize(
    ("compare", "message"),
    [
        ([["a", "nope"]], "compare: no setting named 'nope' (in [a, nope])"),
        ([["a", "a"]], "compare: [a, a] compares a setting with itself"),
        ([["a", "b"], ["b", "a"]], "compare: [b, a] is given twice"),
        ([["a", "b", "c"]], "compare: expected 2 values, got 3"),
        (["a"], "compare: expected a list, got 'a'"),
        ([["a", 3]], "compare: expected a string, got 3"),
        ([["a", "b"]] * 1001, "compare has 1001 entries; the limit is 1000"),
    ],
)
def test_bad_compare_is_one_line(tmp_path, capsys, compare, message):
    path = tmp_path / "study.json"
    path.write_text(json.dumps(_study(["a", "b", "c"], compare=compare)))
    out = tmp_path / "out"
    assert main(["study", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and str(path) in err[0], err
    assert not out.exists()


def test_compare_is_not_part_of_the_identity():
    """The pairs change only the report: a study folder keeps its runs when they change."""
    data = _study(["a", "b", "c"])
    plain = StudySpec.from_dict(data)
    assert StudySpec.from_dict({**data, "compare": [["c", "a"]]}).identity() == plain.identity()
    paper = load_study("paper")
    assert (
        paper.compare
        and StudySpec.from_dict(
            {**paper.to_dict(), "compare": None, "family": None, "primary": None}
        ).identity()
        == paper.identity()
    )
    with pytest.raises(ConfigError):  # while the runs' own keys are still checked
        StudySpec.from_dict({**data, "compare": [["a", "z"]]})


def test_the_bundled_studies_compare_what_docs_results_discusses():
    for name in ("paper", "road"):
        pairs = set(load_study(name).pairs())
        assert ("hypergp-mutation", "hyperneat") in pairs  # the paper's headline
        assert ("hypergp-mutation", "hypergp-crossover") in pairs
        assert ("cmaes", "ppo") in pairs
    assert ("hyperneat", "hyperneat-dynamic") in load_study("paper").pairs()
