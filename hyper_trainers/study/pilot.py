"""The pilot that chooses a study's levels before its main runs (``hyper-train study FILE
--pilot``): random search from each initializer the study file's ``pilot:`` names, at the main
runs' budget, and the levels it reaches in fewer than ``pilot.share`` (10 %) of its runs.

Why: a level that random search passes in most runs says nothing about search (the bundled
road's 0.83, passed in generation 0), and a level chosen after seeing the main runs is chosen
to fit them. The pilot's levels are those random search reaches rarely within the budget, so
reaching them is evidence of search, and they are written into the study file (``target``,
``milestones``) before the main runs start.

The pilot is a study of its own in ``OUT/pilot`` (``OUT`` the main study's folder), run by the
study runner (resumable, in parallel); its ``pilot.csv`` holds each run's best, and the main
study's report states its numbers when ``OUT/pilot/pilot.csv`` exists.
"""

from __future__ import annotations

import csv
import math
import statistics
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from hyper_trainers.core.untrusted import MAX_CONFIG_BYTES
from hyper_trainers.runs import plots
from hyper_trainers.runs.atomic import atomic_write_csv
from hyper_trainers.study.config import PilotSpec, SettingSpec, StudySpec, run_folder

#: pilot.csv's columns: one row per run
PILOT_COLUMNS = ("initializer", "setting", "seed", "best", "env_steps")


def pilot_study(study: StudySpec, quick: bool = False) -> StudySpec:
    """The pilot's study: a random-search setting per initializer, on the study's env, at the
    pilot's budget and seeds (its ``quick`` ones with ``quick``)."""
    pilot = study.pilot
    if pilot is None:
        from hyper_trainers.core.typed_config import ConfigError

        raise ConfigError(f"study '{study.name}' has no 'pilot:' section to run")
    seeds = (pilot.quick.seeds or pilot.seeds) if quick else pilot.seeds
    steps = (pilot.quick.env_steps or pilot.env_steps) if quick else pilot.env_steps
    settings = tuple(
        SettingSpec(
            name=f"random-{initializer}",
            label=f"random search, {initializer}'s initializer",
            algorithm={"name": "random", "initializer": initializer},
            env_steps=steps,
            seeds=seeds,
        )
        for initializer in pilot.initializers
    )
    return replace(
        study,
        name=f"{study.name}-pilot",
        settings=settings,
        seeds=seeds,
        compare=(),
        primary=None,
        family=None,
        transfer=None,
        behaviour=None,
        description=f"The pilot of study '{study.name}': random search from each initializer.",
    )


def pilot_rows(pilot: StudySpec, out: Path) -> list[dict[str, Any]]:
    """pilot.csv's rows: each run's best so far at the end of its budget."""
    rows = []
    for setting in pilot.settings:
        for seed in range(pilot.seeds_of(setting)):
            m = plots.read_metrics(run_folder(out, setting.name, seed))
            rows.append(
                {
                    "initializer": setting.algorithm["initializer"],
                    "setting": setting.name,
                    "seed": seed,
                    "best": float(m["best_so_far"][-1]),
                    "env_steps": int(m["env_steps"][-1]),
                }
            )
    return rows


def rare_level(bests: Sequence[float], share: float, step: float) -> float:
    """The lowest multiple of ``step`` that fewer than ``share`` of the runs (``bests``, each
    run's best within the budget) reach: above the (k + 1)-th best run, where k = ⌈share·n⌉ − 1
    runs may reach it."""
    if not bests:
        raise ValueError("a level needs at least one run")
    allowed = math.ceil(share * len(bests)) - 1
    ranked = sorted(bests, reverse=True)
    above = ranked[min(allowed, len(ranked) - 1)]
    return round((math.floor(above / step + 1e-9) + 1) * step, 10)


def levels(rows: Sequence[dict[str, Any]], spec: PilotSpec) -> dict[str, float]:
    """Each initializer's rare level (:func:`rare_level`), by initializer."""
    found = {}
    for initializer in dict.fromkeys(r["initializer"] for r in rows):
        bests = [float(r["best"]) for r in rows if r["initializer"] == initializer]
        found[initializer] = rare_level(bests, spec.share, spec.step)
    return found


def write_pilot(study: StudySpec, pilot: StudySpec, out: Path) -> tuple[Path, list[str]]:
    """Write ``out/pilot.csv`` from the pilot's runs; returns it and the lines to paste into
    the study file (the level every initializer's random search reaches in fewer than
    ``pilot.share`` of its runs, and each initializer's)."""
    assert study.pilot is not None
    rows = pilot_rows(pilot, out)
    path = atomic_write_csv(out / "pilot.csv", rows, PILOT_COLUMNS)
    found = levels(rows, study.pilot)
    share = f"{study.pilot.share * 100:g} %"
    lines = [
        f"# pilot ({path}): random search's levels reached in fewer than {share} of its runs",
        *(
            f"#   {initializer}: {level:g} ({_reaching(rows, initializer, level)})"
            for initializer, level in found.items()
        ),
        f"target: {max(found.values()):g}",
    ]
    return path, lines


def _reaching(rows: Sequence[dict[str, Any]], initializer: str, level: float) -> str:
    bests = [float(r["best"]) for r in rows if r["initializer"] == initializer]
    return f"{sum(b >= level for b in bests)} of {len(bests)} runs reach it, best {max(bests):.3f}"


def read_pilot(path: Path) -> list[dict[str, Any]]:
    """pilot.csv's rows, as written (bounded: it is a file on disk, untrusted)."""
    if path.stat().st_size > MAX_CONFIG_BYTES:
        raise ValueError(f"'{path}' is over {MAX_CONFIG_BYTES} bytes")
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def pilot_markdown(out: Path) -> list[str]:
    """The report's "Pilot" section from ``out/pilot/pilot.csv`` (none when there is none)."""
    path = Path(out) / "pilot" / "pilot.csv"
    if not path.is_file():
        return []
    try:
        rows = read_pilot(path)
        bests = {
            i: sorted((float(r["best"]) for r in rows if r["initializer"] == i), reverse=True)
            for i in dict.fromkeys(r["initializer"] for r in rows)
        }
    except (OSError, ValueError, KeyError, csv.Error) as error:
        return ["## Pilot", "", f"The pilot's pilot.csv cannot be read: {error}", ""]
    md = [
        "## Pilot",
        "",
        "Random search from each initializer at the pilot's budget (`--pilot`, pilot.csv), "
        "before the main runs; the levels are chosen as those it reaches in few runs:",
        "",
        "| initializer | runs | best run | 2nd best | median run |",
        "|---|---|---|---|---|",
    ]
    for initializer, values in bests.items():
        second = f"{values[1]:.3f}" if len(values) > 1 else "–"
        median = statistics.median(values)
        md.append(f"| {initializer} | {len(values)} | {values[0]:.3f} | {second} | {median:.3f} |")
    md.append("")
    return md
