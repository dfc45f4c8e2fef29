"""What a study compares: each pair of settings (:meth:`StudySpec.pairs`) on each measure (the
time to each level, the best at the equal budget), tested and with an interval
(:mod:`hyper_trainers.study.statistics`), and ``comparisons.csv``'s rows.

The comparisons are data here, read from ``runs.csv``'s rows; the page's table and sentences
(:mod:`hyper_trainers.study.report_page`) and ``benchmarks/study_comparisons.py`` print them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from hyper_trainers.study import formats
from hyper_trainers.study.config import SettingSpec, StudySpec
from hyper_trainers.study.statistics import Comparison, compare, seeded_rng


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


def measures(study: StudySpec, a: SettingSpec, b: SettingSpec) -> list[Measure]:
    """What ``a`` and ``b`` are compared on: for the target and each milestone, the generation
    (when both count generations) and the env steps at which a run first reached it; and the
    best so far at ``compare_at`` env steps."""
    levels = {study.target: "target"}
    for level in study.milestones:
        levels.setdefault(level, f"{level:g}")
    both = a.kind.counts_generations and b.kind.counts_generations
    found = []
    for level, suffix in levels.items():
        if both:
            found.append(
                Measure(
                    f"generation_to_{level:g}",
                    f"generation_reaching_{suffix}",
                    f"generations to {level:g}",
                    "generation",
                    math.inf,
                    level,
                )
            )
        found.append(
            Measure(
                f"env_steps_to_{level:g}",
                f"env_steps_reaching_{suffix}",
                f"env steps to {level:g}",
                "env_steps",
                math.inf,
                level,
            )
        )
    if study.compare_at is not None:
        name = f"best_at_{study.compare_at}_steps"
        title = f"best at {formats.steps(study.compare_at)} env steps"
        found.append(Measure(name, name, title, "fitness", -math.inf))
    return found


def comparisons(
    study: StudySpec, runs: Sequence[dict[str, Any]]
) -> list[tuple[SettingSpec, SettingSpec, Measure, Comparison]]:
    """Every compared pair (:meth:`StudySpec.pairs`) on every measure, from ``runs.csv``'s rows;
    each interval's bootstrap is seeded by the study's identity, the pair and the measure."""
    found = []
    identity = study.identity()
    for name_a, name_b in study.pairs():
        a, b = study.setting(name_a), study.setting(name_b)
        for measure in measures(study, a, b):
            values_a = [measure.value(r) for r in runs if r["setting"] == a.name]
            values_b = [measure.value(r) for r in runs if r["setting"] == b.name]
            rng = seeded_rng(identity, a.name, b.name, measure.name)
            found.append((a, b, measure, compare(values_a, values_b, rng)))
    return found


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
)


def comparison_rows(
    found: Sequence[tuple[SettingSpec, SettingSpec, Measure, Comparison]],
) -> list[dict[str, Any]]:
    """The rows of ``comparisons.csv``."""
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
        }
        for a, b, measure, c in found
    ]
