"""The study's statistics that hold: Holm within a pre-registered family, rliable's aggregates
(IQM, stratified-bootstrap intervals, probability of improvement, performance profiles, IQM
curves), generations compared only like with like, and the pilot's levels."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest
from scipy import stats

from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.study import aggregates
from hyper_trainers.study.comparisons import PRIMARY, comparisons, measures
from hyper_trainers.study.config import StudySpec
from hyper_trainers.study.pilot import rare_level
from hyper_trainers.study.statistics import holm

SETTINGS = [
    {"name": "gp", "algorithm": {"name": "hypergp"}, "generations": 5},
    {"name": "neat", "algorithm": {"name": "hyperneat"}, "generations": 5},
    {"name": "cma", "algorithm": {"name": "cmaes"}, "generations": 5},
]
STUDY = {
    "name": "s",
    "settings": SETTINGS,
    "compare_at": 1000,
    "compare": [["gp", "neat"], ["gp", "cma"], ["neat", "cma"]],
}


def study(**changes) -> StudySpec:
    return StudySpec.from_dict({**STUDY, **changes})


# --- Holm ------------------------------------------------------------------------------------


def test_holm_by_hand():
    """m = 4: sorted 0.01, 0.02, 0.03, 0.2 → 0.04, max(0.06, 0.04), max(0.06, 0.06), 0.2; in
    the order given."""
    assert holm([0.03, 0.01, 0.2, 0.02]) == pytest.approx([0.06, 0.04, 0.2, 0.06])
    assert holm([0.5, 0.9]) == [1.0, 1.0]  # capped at 1
    assert holm([]) == []
    with pytest.raises(ValueError, match=r"in \[0, 1\]"):
        holm([0.2, 1.5])


def test_holm_is_statsmodels_holm():
    multitest = pytest.importorskip("statsmodels.stats.multitest")
    rng = np.random.default_rng(3)
    for m in (1, 2, 7, 45):
        p = rng.uniform(size=m) ** 3
        p[: m // 3] = p[0]  # ties
        expected = multitest.multipletests(p, method="holm")[1]
        assert holm(p.tolist()) == pytest.approx(expected.tolist(), abs=1e-15)


# --- rliable's aggregates --------------------------------------------------------------------


def test_iqm_and_improvement_are_rliable_s():
    metrics = pytest.importorskip("rliable.metrics")
    rng = np.random.default_rng(0)
    for n, m in ((5, 5), (10, 30), (13, 7)):
        x, y = rng.normal(size=n), rng.normal(size=m) + 0.3
        y[:2] = x[:2]  # ties between the samples
        assert aggregates.iqm(x) == pytest.approx(metrics.aggregate_iqm(x[:, None]), abs=1e-15)
        got = aggregates.probability_of_improvement(x, y, rng, resamples=10)
        assert got.value == pytest.approx(
            metrics.probability_of_improvement(x[:, None], y[:, None]), abs=1e-15
        )
    tasks = rng.normal(size=(8, 3))  # over tasks: rliable's flattened IQM
    assert aggregates.iqm(tasks) == pytest.approx(metrics.aggregate_iqm(tasks), abs=1e-15)


def test_iqm_by_hand_and_with_never_runs():
    # 10 runs: ⌊10/4⌋ = 2 cut at each end, the mean of the middle 6
    assert aggregates.iqm([9, 1, 2, 3, 4, 5, 6, 7, 8, 100]) == pytest.approx(5.5)
    # a never-run (+∞: lower is better) in the middle half makes the IQM never; at the end, not
    assert aggregates.iqm([1, 2, 3, 4, math.inf, math.inf, math.inf]) == math.inf
    assert aggregates.iqm([1, 2, 3, 4, 5, 6, 7, math.inf]) == pytest.approx(4.5)


def test_iqm_interval_is_the_percentile_bootstrap():
    """One task: the stratified bootstrap is scipy's plain percentile bootstrap; the bounds
    agree within bootstrap noise."""
    rng = np.random.default_rng(1)
    x = rng.gamma(2.0, size=25)
    ours = aggregates.iqm_interval(x, np.random.default_rng(2), resamples=20_000)
    theirs = stats.bootstrap(
        (x,),
        lambda v, axis: stats.trim_mean(v, 0.25, axis=axis),
        method="percentile",
        n_resamples=20_000,
        rng=np.random.default_rng(4),
    ).confidence_interval
    spread = float(np.std(x)) / math.sqrt(len(x))
    # bootstrap noise of a 2.5 % point of 20 000 resamples: about 0.03 of the spread
    assert ours.low == pytest.approx(theirs.low, abs=0.1 * spread)
    assert ours.high == pytest.approx(theirs.high, abs=0.1 * spread)
    assert ours.low < ours.value < ours.high
    again = aggregates.iqm_interval(x, np.random.default_rng(2), resamples=20_000)
    assert again == ours  # seeded: the same interval, bit for bit


def test_the_bootstrap_is_stratified_by_task():
    """Task 0's runs are 0…9, task 1's 100…109: every resample draws each task's runs within
    that task, so the IQM of a resample is always between the two tasks' blocks' means."""
    scores = np.stack([np.arange(10.0), 100 + np.arange(10.0)], axis=1)
    seen = aggregates._resamples(
        scores, np.random.default_rng(0), 500, lambda r: r.reshape(len(r), -1)
    )
    columns = seen.reshape(500, 10, 2)
    assert (columns[:, :, 0] < 10).all() and (columns[:, :, 1] >= 100).all()


def test_improvement_follows_the_measure_and_its_interval_covers():
    rng = np.random.default_rng(5)
    fast, slow = [1.0, 2.0, 3.0], [4.0, 5.0, math.inf]  # env steps: lower is better
    got = aggregates.probability_of_improvement(fast, slow, rng, lower_is_better=True)
    assert got.value == 1.0 and got.low == got.high == 1.0
    got = aggregates.probability_of_improvement(fast, slow, rng)  # read as fitness
    assert got.value == 0.0
    x, y = rng.normal(size=20), rng.normal(size=20) + 1.0
    got = aggregates.probability_of_improvement(y, x, rng)
    assert got.low < got.value < got.high and got.low > 0.5


def test_performance_profile_and_band():
    scores = np.array([0.1, 0.5, 0.5, 0.9])
    profile = aggregates.performance_profile(scores, [0.0, 0.5, 0.95], np.random.default_rng(0))
    assert profile.share.tolist() == [1.0, 0.25, 0.0]  # strictly above τ, as rliable
    assert (profile.low <= profile.share).all() and (profile.share <= profile.high).all()
    assert profile.low[0] == profile.high[0] == 1.0


def test_iqm_curve_reads_each_run_s_best_so_far():
    runs = [
        (np.array([10.0, 20, 40, 80]), np.array([0.1, 0.2, 0.5, 0.6])),
        (np.array([10.0, 30, 60, 80]), np.array([0.2, 0.3, 0.4, 0.7])),
        (np.array([20.0, 40, 80]), np.array([0.0, 0.6, 0.9])),
        (np.array([10.0, 50, 90]), np.array([0.3, 0.35, 0.8])),
    ]
    curve = aggregates.iqm_curve(runs, np.random.default_rng(0), points=7, resamples=300)
    assert curve.env_steps[0] == 20 and curve.env_steps[-1] == 80  # every run has a value
    for k, at in enumerate(curve.env_steps):
        values = [y[np.searchsorted(x, at, side="right") - 1] for x, y in runs]
        assert curve.iqm[k] == pytest.approx(stats.trim_mean(values, 0.25))
    assert (curve.low <= curve.iqm + 1e-12).all() and (curve.iqm <= curve.high + 1e-12).all()


def test_bootstraps_are_bounded_in_memory():
    x = np.random.default_rng(0).normal(size=20_000)
    tracemalloc.start()
    aggregates.iqm_interval(x, np.random.default_rng(1), resamples=200)
    aggregates.probability_of_improvement(x[:300], x[300:600], np.random.default_rng(2), False, 200)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 64 * 2**20  # chunks of 2²⁰ values, not 200 × 20 000 at once


# --- the study file's primary endpoint and family --------------------------------------------


def test_primary_and_family_are_checked():
    s = study(primary={"measure": "env_steps", "level": 0.83})
    assert s.primary is not None and s.primary.name == "env_steps_to_0.83"
    assert s.family_pairs() == s.pairs()  # default: every compared pair
    s = study(primary={"measure": "best", "budget": 1000}, family=[["neat", "gp"]])
    assert s.family_pairs() == (("gp", "neat"),)  # as compare orders it
    assert study().family_pairs() == ()
    bad = [
        ({"primary": {"measure": "speed", "level": 0.83}}, "primary.measure 'speed' unknown"),
        ({"primary": {"measure": "env_steps"}}, "give 'level'"),
        ({"primary": {"measure": "best", "level": 0.8}}, "give 'budget'"),
        ({"primary": {"measure": "env_steps", "level": 0.9}}, "neither the target"),
        ({"primary": {"measure": "best", "budget": 5}}, "is not compare_at"),
        ({"primary": {"measure": "env_steps", "level": 0.83, "alpha": 1}}, "alpha"),
        ({"family": [["gp", "neat"]]}, "needs a 'primary'"),
        (
            {"primary": {"measure": "env_steps", "level": 0.83}, "family": [["gp", "gp2"]]},
            "not a compared pair",
        ),
        (
            {
                "primary": {"measure": "env_steps", "level": 0.83},
                "family": [["gp", "neat"], ["neat", "gp"]],
            },
            "given twice",
        ),
    ]
    for changes, message in bad:
        with pytest.raises(ConfigError, match=message):
            study(**changes)


def runs_rows(per_generation: dict[str, int | str]) -> list[dict]:
    """Five runs a setting; gp is fastest to 0.83, cma slowest."""
    base = {"gp": 100, "neat": 300, "cma": 1000}
    return [
        {
            "setting": name,
            "generation_reaching_target": k,
            "env_steps_reaching_target": base[name] + 10 * k,
            "best_at_1000_steps": 0.9 - base[name] / 1e4 + k / 1e3,
            "evaluations_per_generation": per_generation[name],
        }
        for name in base
        for k in range(5)
    ]


def test_holm_runs_within_the_family_and_generations_compare_like_with_like():
    s = study(
        primary={"measure": "env_steps", "level": 0.83}, family=[["gp", "neat"], ["gp", "cma"]]
    )
    runs = runs_rows({"gp": 100, "neat": 100, "cma": 20})
    found = comparisons(s, runs)
    by_pair = {}
    for t in found:
        by_pair.setdefault((t.a.name, t.b.name), []).append(t.measure.name)
    # CMA-ES's generations hold 20 evaluations, the others' 100: env steps only
    assert by_pair[("gp", "neat")][0] == "generation_to_0.83"
    assert "generation_to_0.83" not in by_pair[("gp", "cma")]
    assert "generation_to_0.83" not in by_pair[("neat", "cma")]
    primary = [t for t in found if t.role == PRIMARY]
    assert [(t.a.name, t.b.name) for t in primary] == [("gp", "neat"), ("gp", "cma")]
    assert all(t.measure.name == "env_steps_to_0.83" for t in primary)
    assert [t.p_holm for t in primary] == pytest.approx(
        holm([t.comparison.test.p for t in primary])
    )
    assert all(t.p_holm is None for t in found if t.role != PRIMARY)
    assert [t.p_holm_all for t in found] == pytest.approx(
        holm([t.comparison.test.p for t in found])
    )
    fast = primary[0]  # gp's 5 runs all before neat's: P(gp better) = 1
    assert fast.improvement.value == 1.0
    # a runs.csv that does not say how many evaluations a generation holds: env steps only
    unknown = runs_rows({"gp": "", "neat": "", "cma": ""})
    assert not any(
        m.unit == "generation" for m in measures(s, s.settings[0], s.settings[1], unknown)
    )


# --- the pilot -------------------------------------------------------------------------------


def test_the_pilot_s_level_is_reached_by_fewer_than_the_share():
    # 10 runs, fewer than 10 %: none may reach it, so above the best, rounded up to 0.01
    assert rare_level([0.80, 0.845, 0.83, 0.7] + [0.6] * 6, 0.1, 0.01) == 0.85
    assert rare_level([0.80, 0.84, 0.83, 0.7] + [0.6] * 6, 0.1, 0.01) == 0.85  # strictly above
    # 30 runs: 2 may reach it, so above the third best
    bests = [0.9, 0.88, 0.861, 0.85] + [0.5] * 26
    level = rare_level(bests, 0.1, 0.01)
    assert level == 0.87 and sum(b >= level for b in bests) == 2 < 0.1 * len(bests)
    with pytest.raises(ValueError):
        rare_level([], 0.1, 0.01)


def test_the_page_says_whether_the_endpoint_was_declared_before_the_runs():
    from hyper_trainers.study.report_page import statistics_markdown

    s = study(primary={"measure": "env_steps", "level": 0.83}, family=[["gp", "neat"]])
    runs = runs_rows({"gp": 100, "neat": 100, "cma": 20})
    found = comparisons(s, runs)
    before = s.to_dict()  # what study.json records at the first session
    registered = {"primary": before["primary"], "family": before["family"]}
    text = "\n".join(statistics_markdown(s, found, runs, registered))
    assert "declared in the study file before its first run" in text
    assert "1 pair(s), 1 test(s)" in text and "**1 of 1 survive.**" in text
    assert "Compared on env steps only" in text and "CMA-ES" not in text  # labels: names here
    assert "gp and cma; neat and cma" in text
    later = "\n".join(statistics_markdown(s, found, runs, {"primary": None, "family": None}))
    assert "**not** recorded before the runs (study.json's first session had none)" in later
