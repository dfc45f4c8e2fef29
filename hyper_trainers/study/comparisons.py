"""What a study compares: each pair of settings (:meth:`StudySpec.pairs`) on each measure (the
time to each level, the best at the equal budget), tested and with an interval
(:mod:`hyper_trainers.study.statistics`), its probability of improvement with an interval
(:mod:`hyper_trainers.study.aggregates`), and ``comparisons.csv``'s rows.

**Which tests are confirmatory.** A study that declares a primary endpoint (``primary:``)
tests it on each pair of its family (``family:``, default every compared pair); Holm's
correction runs over those tests alone (``p_holm``), and only a primary test whose ``p_holm``
is below α is a conclusion that survives. Every other test (the other measures, the pairs
outside the family) is exploratory: its own p, and ``p_holm_all``, Holm over every test of
the report, for a reader who wants the strictest view.

**Generations compare only like with like.** Two settings' generations are compared only when
each of their generations holds the same number of evaluations (``runs.csv``'s
``evaluations_per_generation``, read from the runs' metrics: CMA-ES's 20 are not HyperNEAT's
100); otherwise, or when a report's runs.csv does not say, they are compared on env steps only.

The comparisons are data here, read from ``runs.csv``'s rows; the page's table and sentences
(:mod:`hyper_trainers.study.report_page`) and ``benchmarks/study_comparisons.py`` print them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from hyper_trainers.study import formats
from hyper_trainers.study.aggregates import Estimate, iqm_interval, probability_of_improvement
from hyper_trainers.study.config import SettingSpec, StudySpec
from hyper_trainers.study.statistics import Comparison, compare, holm, seeded_rng


@dataclass(frozen=True)
class Measure:
    """One number per run that two settings are compared on.

    Attributes:
        name: its name in ``comparisons.csv`` (``generation_to_0.83``, ``best_at_4950000_steps``).
        column: the ``runs.csv`` column it is read from ("" there is never).
        title: what the page calls it.
        unit: ``generation``, ``env_steps`` or ``fitness``: how its values are printed.
        never: the value of a run without one, ranking last: +∞ for the time to reach a level
            (lower is better), −∞ for the best at a budget no evaluation was within.
        level: the fitness level it times (None for the best at a budget).
    """

    name: str
    column: str
    title: str
    unit: str
    never: float
    level: float | None = None

    def value(self, run: dict[str, Any]) -> float:
        """The run's value (a ``runs.csv`` row, as written or as read back)."""
        cell = run[self.column]
        return self.never if cell in ("", None) else float(cell)

    def show(self, value: float) -> str:
        """A value, or a difference of two, as the page prints it."""
        if math.isinf(value):
            return ("+" if value > 0 else "−") + "∞"
        size = abs(value)
        if self.unit == "fitness":  # settings near one ceiling differ in the 4th digit
            text = f"{size:.4f}"
        elif self.unit == "env_steps" and size >= 1e4:
            text = formats.steps(size)
        else:
            text = f"{size:.10g}"
        return f"−{text}" if value < 0 and text.strip("0.") else text

    def show_median(self, value: float) -> str:
        """A median: "never" (a level) or "none" (the budget) when it is a never-run's."""
        if math.isinf(value):
            return "never" if self.never > 0 else "none"
        return self.show(value)


def evaluations_per_generation(runs: Sequence[dict[str, Any]], setting: str) -> int | None:
    """The evaluations each generation of ``setting``'s runs holds (runs.csv's
    ``evaluations_per_generation``); None when the rows do not say or disagree."""
    cells = {str(r.get("evaluations_per_generation", "")) for r in runs if r["setting"] == setting}
    if len(cells) != 1 or "" in cells or "None" in cells:
        return None
    return int(float(cells.pop()))


def generations_compare(a: SettingSpec, b: SettingSpec, runs: Sequence[dict[str, Any]]) -> bool:
    """Whether ``a``'s and ``b``'s generations are alike: both count them, and each holds the
    same, known, number of evaluations."""
    if not (a.kind.counts_generations and b.kind.counts_generations):
        return False
    ea = evaluations_per_generation(runs, a.name)
    return ea is not None and ea == evaluations_per_generation(runs, b.name)


def time_measure(level: float, suffix: str, unit: str) -> Measure:
    """The generation (``unit`` ``generation``) or env steps (``env_steps``) at which a run
    first reached ``level`` (runs.csv's ``<unit>_reaching_<suffix>``); never is +∞."""
    what = "generations" if unit == "generation" else "env steps"
    return Measure(
        f"{unit}_to_{level:g}", f"{unit}_reaching_{suffix}", f"{what} to {level:g}", unit,
        math.inf, level,
    )  # fmt: skip


def budget_measure(study: StudySpec) -> list[Measure]:
    """The best so far at ``compare_at`` env steps (none without it); never is −∞."""
    if study.compare_at is None:
        return []
    name = f"best_at_{study.compare_at}_steps"
    title = f"best at {formats.steps(study.compare_at)} env steps"
    return [Measure(name, name, title, "fitness", -math.inf)]


def _levels(study: StudySpec) -> dict[float, str]:
    """The target and each milestone, with their runs.csv column suffix."""
    levels = {study.target: "target"}
    for level in study.milestones:
        levels.setdefault(level, f"{level:g}")
    return levels


def measures(
    study: StudySpec, a: SettingSpec, b: SettingSpec, runs: Sequence[dict[str, Any]] = ()
) -> list[Measure]:
    """What ``a`` and ``b`` are compared on: for the target and each milestone, the generation
    (when their generations are alike: :func:`generations_compare` on ``runs``) and the env
    steps at which a run first reached it; and the best so far at ``compare_at`` env steps."""
    units = ("generation", "env_steps") if generations_compare(a, b, runs) else ("env_steps",)
    found = [
        time_measure(level, suffix, unit)
        for level, suffix in _levels(study).items()
        for unit in units
    ]
    return found + budget_measure(study)


#: a test's role: the primary endpoint on a pair of the family, or exploratory
PRIMARY, EXPLORATORY = "primary", "exploratory"


class Tested(NamedTuple):
    """One pair on one measure: the test and interval, P(a better than b) with its interval,
    its role, and its Holm-adjusted p within the family (None outside it) and over every
    test of the report."""

    a: SettingSpec
    b: SettingSpec
    measure: Measure
    comparison: Comparison
    improvement: Estimate
    role: str
    p_holm: float | None
    p_holm_all: float


def comparisons(study: StudySpec, runs: Sequence[dict[str, Any]]) -> list[Tested]:
    """Every compared pair (:meth:`StudySpec.pairs`) on every measure, from ``runs.csv``'s rows,
    with Holm's correction within the family and over all; each bootstrap is seeded by the
    study's identity, the pair and the measure (the median interval's as before, the
    probability of improvement's from a generator of its own)."""
    found: list[tuple[SettingSpec, SettingSpec, Measure, Comparison, Estimate, str]] = []
    identity = study.identity()
    family = {frozenset(p) for p in study.family_pairs()}
    primary = study.primary.name if study.primary is not None else None
    for name_a, name_b in study.pairs():
        a, b = study.setting(name_a), study.setting(name_b)
        for measure in measures(study, a, b, runs):
            values_a = [measure.value(r) for r in runs if r["setting"] == a.name]
            values_b = [measure.value(r) for r in runs if r["setting"] == b.name]
            rng = seeded_rng(identity, a.name, b.name, measure.name)
            tested = compare(values_a, values_b, rng)
            poi = probability_of_improvement(
                values_a,
                values_b,
                seeded_rng(identity, a.name, b.name, measure.name, "improvement"),
                lower_is_better=measure.never > 0,
            )
            role = (
                PRIMARY
                if measure.name == primary and frozenset((a.name, b.name)) in family
                else EXPLORATORY
            )
            found.append((a, b, measure, tested, poi, role))
    in_family = [i for i, f in enumerate(found) if f[5] == PRIMARY]
    within = dict(zip(in_family, holm([found[i][3].test.p for i in in_family]), strict=True))
    overall = holm([f[3].test.p for f in found]) if found else []
    return [Tested(*f, within.get(i), overall[i]) for i, f in enumerate(found)]


#: ``comparisons.csv``'s columns; medians and bounds are ±inf where a never-run's value is
COMPARISON_COLUMNS = (
    "setting_a",
    "setting_b",
    "measure",
    "n_a",
    "n_b",
    "never_a",
    "never_b",
    "median_a",
    "median_b",
    "u",
    "p",
    "p_method",
    "median_difference",
    "ci_low",
    "ci_high",
    "p_improvement",
    "p_improvement_low",
    "p_improvement_high",
    "role",
    "p_holm",
    "p_holm_all",
)


def comparison_rows(found: Sequence[Tested]) -> list[dict[str, Any]]:
    """The rows of ``comparisons.csv`` (``p_holm`` empty outside the family)."""
    return [
        {
            "setting_a": a.name,
            "setting_b": b.name,
            "measure": measure.name,
            "n_a": c.n_a,
            "n_b": c.n_b,
            "never_a": c.never_a,
            "never_b": c.never_b,
            "median_a": c.median_a,
            "median_b": c.median_b,
            "u": c.test.u,
            "p": c.test.p,
            "p_method": c.test.method,
            "median_difference": c.interval.difference,
            "ci_low": c.interval.low,
            "ci_high": c.interval.high,
            "p_improvement": poi.value,
            "p_improvement_low": poi.low,
            "p_improvement_high": poi.high,
            "role": role,
            "p_holm": "" if p_holm is None else p_holm,
            "p_holm_all": p_holm_all,
        }
        for a, b, measure, c, poi, role, p_holm, p_holm_all in found
    ]


def setting_measures(study: StudySpec) -> list[Measure]:
    """What every setting's IQM is taken of: the env steps to each level, the best at
    ``compare_at`` and the final best (generations are left out: they differ in size)."""
    timed = [time_measure(level, suffix, "env_steps") for level, suffix in _levels(study).items()]
    final = Measure("final_best", "final_best", "final best", "fitness", -math.inf)
    return [*timed, *budget_measure(study), final]


#: ``aggregates.csv``'s columns
AGGREGATE_COLUMNS = ("setting", "measure", "runs", "never", "iqm", "iqm_low", "iqm_high")


def aggregate_rows(study: StudySpec, runs: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """``aggregates.csv``: each setting's IQM of each :func:`setting_measures` measure with its
    stratified-bootstrap interval (:mod:`hyper_trainers.study.aggregates`), seeded by the
    study's identity, the setting and the measure."""
    rows = []
    identity = study.identity()
    for setting in study.settings:
        mine = [r for r in runs if r["setting"] == setting.name]
        if not mine:
            continue
        for measure in setting_measures(study):
            values = [measure.value(r) for r in mine]
            rng = seeded_rng(identity, setting.name, measure.name, "iqm")
            estimate = iqm_interval(values, rng)
            rows.append(
                {
                    "setting": setting.name,
                    "measure": measure.name,
                    "runs": len(values),
                    "never": sum(math.isinf(v) for v in values),
                    "iqm": estimate.value,
                    "iqm_low": estimate.low,
                    "iqm_high": estimate.high,
                }
            )
    return rows
