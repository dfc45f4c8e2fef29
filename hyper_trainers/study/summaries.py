"""What each run and each setting come to, as rows: ``runs.csv``'s (one per run, from its
``metrics.csv``) and ``results.csv``'s (one per setting, from its runs' rows).

Kept apart from the page and the figures so that a number is computed once and every table that
shows it (the CSV, the Markdown, a benchmark's) reads the same row.
"""

from __future__ import annotations

import re
import statistics
from collections.abc import Sequence
from typing import Any

import numpy as np

from hyper_trainers.study.config import SettingSpec, StudySpec, run_key


def first_reaching(values: Sequence[float], target: float) -> int | None:
    """The first index whose value reaches ``target``, or None."""
    return next((i for i, v in enumerate(values) if v >= target), None)


def median_or_never(hits: Sequence[float | None]) -> float | None:
    """The median over all runs, a run that never reached the target counting as never (∞);
    None when that median is never."""
    values = sorted(float("inf") if h is None else float(h) for h in hits)
    median = statistics.median(values) if values else float("inf")
    return None if median == float("inf") else median


def _reaching(
    m: dict[str, np.ndarray], level: float, setting: SettingSpec, suffix: str
) -> dict[str, Any]:
    """When a run's best so far first reached ``level``: its generation (not for PPO, whose
    rows are evaluations) and env steps, "" for never."""
    at = first_reaching(m["best_so_far"].tolist(), level)
    return {
        f"generation_reaching_{suffix}": ""
        if at is None or not setting.kind.counts_generations
        else int(at),
        f"env_steps_reaching_{suffix}": "" if at is None else int(m["env_steps"][at]),
    }


def _per_generation(m: dict[str, np.ndarray]) -> int | str:
    """The evaluations a generation after generation 0 holds (generation 0's for a run of
    one generation; HyperGP's generation 0 is its population, then its offspring): what decides
    whether two settings' generations compare. "" when metrics.csv has no ``evaluations``."""
    if "evaluations" not in m or len(m["evaluations"]) == 0:
        return ""
    counts = np.diff(m["evaluations"], prepend=0)
    return int(counts[1] if len(counts) > 1 else counts[0])


def summarize_run(
    m: dict[str, np.ndarray],
    setting: SettingSpec,
    seed: int,
    target: float,
    wall: float,
    milestones: Sequence[float] = (),
    compare_at: int | None = None,
) -> dict[str, Any]:
    """One row of ``runs.csv`` from a run's metrics (:func:`plots.read_metrics`)."""
    row: dict[str, Any] = {
        "setting": setting.name,
        "seed": seed,
        "algorithm": setting.algo,
        "final_best": float(m["best_so_far"][-1]),
        **_reaching(m, target, setting, "target"),
        "generations": len(m["generation"]) if setting.kind.counts_generations else "",
        "evaluations_per_generation": _per_generation(m) if setting.kind.counts_generations else "",
        "env_steps": int(m["env_steps"][-1]),
        "wall_time_s": wall,
        "training_time_s": float(m["wall_time_s"][-1]),
    }
    if compare_at is not None:
        within = m["env_steps"] <= compare_at
        row[f"best_at_{compare_at}_steps"] = (
            float(m["best_so_far"][within][-1]) if within.any() else ""
        )
    for level in milestones:
        row.update(_reaching(m, level, setting, f"{level:g}"))
    row.update(heldout_of_final_best(m))
    if "species" in m:  # NEAT's: how many species the population kept
        row["species_mean"] = float(np.mean(m["species"]))
        row["species_final"] = float(m["species"][-1])
    if "compatibility_threshold" in m:  # a dynamic threshold's last value
        row["threshold_final"] = float(m["compatibility_threshold"][-1])
    return row


def heldout_of_final_best(m: dict[str, np.ndarray]) -> dict[str, float]:
    """The run's final best's score on each of its held-out sets, ``heldout_<name>``: the
    ``heldout_<name>_best`` of the generation that scored it (where its best so far first
    reached its final value; it was that generation's best)."""
    names = [c[len("heldout_") : -len("_best")] for c in m if HELDOUT_BEST.fullmatch(c)]
    if not names or not len(m["best_so_far"]):
        return {}
    at = first_reaching(m["best_so_far"].tolist(), float(m["best_so_far"][-1]))
    assert at is not None, "the final value is reached"
    return {f"heldout_{name}": float(m[f"heldout_{name}_best"][at]) for name in names}


#: metrics.csv's column of a held-out set's score of the generation's best
HELDOUT_BEST = re.compile(r"heldout_[A-Za-z][A-Za-z0-9_]*_best")


def heldout_names(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The held-out sets every row of ``rows`` has a ``heldout_<name>`` score of, in order."""
    if not rows:
        return []
    first = [k[len("heldout_") :] for k in rows[0] if k.startswith("heldout_")]
    return [n for n in first if all(f"heldout_{n}" in r for r in rows)]


def summarize_runs(
    study: StudySpec,
    setting: SettingSpec,
    metrics: Sequence[dict[str, np.ndarray]],
    walls: dict[str, Any],
) -> list[dict[str, Any]]:
    """The setting's rows of ``runs.csv``, seed by seed; a run's wall time is the study state's
    (``walls``: study.json's runs), 0 for a run it has none for."""
    return [
        summarize_run(
            m,
            setting,
            s,
            study.target,
            float(walls.get(run_key(setting.name, s), {}).get("wall_time_s", 0.0)),
            study.milestones,
            study.compare_at,
        )
        for s, m in enumerate(metrics)
    ]


def _level_summary(
    setting: SettingSpec, runs: Sequence[dict[str, Any]], suffix: str
) -> dict[str, Any]:
    """Runs reaching a level, and their median generation and env steps to it."""

    def hits(key: str) -> list[float | None]:
        return [None if r[key] == "" else float(r[key]) for r in runs]

    return {
        f"runs_reaching_{suffix}": sum(r[f"env_steps_reaching_{suffix}"] != "" for r in runs),
        f"median_generation_to_{suffix}": (
            median_or_never(hits(f"generation_reaching_{suffix}"))
            if setting.kind.counts_generations
            else None
        ),
        f"median_env_steps_to_{suffix}": median_or_never(hits(f"env_steps_reaching_{suffix}")),
    }


def summarize_setting(
    setting: SettingSpec,
    runs: Sequence[dict[str, Any]],
    milestones: Sequence[float] = (),
    compare_at: int | None = None,
) -> dict[str, Any]:
    """One row of ``results.csv`` from the setting's ``runs.csv`` rows."""
    finals = [r["final_best"] for r in runs]
    compared = f"best_at_{compare_at}_steps"
    return {
        "setting": setting.name,
        "label": setting.label,
        "algorithm": setting.algo,
        "sensor_grid": "x".join(map(str, setting.env_kwargs.get("sensor_grid", ()))) or "default",
        "runs": len(runs),
        **_level_summary(setting, runs, "target"),
        "mean_final_best": statistics.mean(finals),
        "min_final_best": min(finals),
        "best_final": max(finals),
        "mean_env_steps": statistics.mean(r["env_steps"] for r in runs),
        "mean_wall_time_s": statistics.mean(r["wall_time_s"] for r in runs),
        "wall_time_per_generation_s": (
            statistics.mean(r["training_time_s"] / r["generations"] for r in runs)
            if setting.kind.counts_generations
            else None
        ),
        "paper_median_generation": setting.paper.get("median_generation", ""),
        "paper_reached": setting.paper.get("reached", ""),
        "paper_mean_final": setting.paper.get("mean_final", ""),
        "mean_best_at_compare_steps": (
            None
            if compare_at is None or any(r[compared] == "" for r in runs)
            else statistics.mean(r[compared] for r in runs)
        ),
        **{
            k: v
            for level in milestones
            for k, v in _level_summary(setting, runs, f"{level:g}").items()
        },
        **{
            key: statistics.mean(r[key] for r in runs)
            for key in SPECIES_COLUMNS
            if all(key in r for r in runs)
        },
        **{
            f"median_heldout_{name}": statistics.median(r[f"heldout_{name}"] for r in runs)
            for name in heldout_names(runs)
        },
    }


#: runs.csv's NEAT columns, averaged over a setting's runs in results.csv
SPECIES_COLUMNS = ("species_mean", "species_final", "threshold_final")
