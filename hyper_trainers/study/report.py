"""A study's report: its tables (CSV and Markdown) and figures, from the finished run folders.

Everything is read back from the runs' own files (``metrics.csv``, ``population.npz``,
``best.json``), so the report can be rewritten at any time (``hyper-train study CONFIG
--report-only``) and every number in it can be traced to a run folder.

* ``results.csv`` / ``results.md``: per setting, runs reaching the target and the median
  generation and env steps to reach it (a run that never does counts as never, so the median
  is "never" when fewer than half do), mean and best final fitness, env steps, wall time, and the
  paper's numbers beside ours; ``runs.csv``: the same per run;
* ``comparisons.csv`` and the page's "Comparisons": each pair of settings the study compares
  (:meth:`StudySpec.pairs`), per level and at the equal budget, tested and with an interval
  (:mod:`hyper_trainers.study.statistics`);
* ``aggregates.csv`` and the page's "Statistics": the primary endpoint's tests within the test
  family after Holm's correction, each setting's IQM with its stratified-bootstrap interval
  (:mod:`hyper_trainers.study.aggregates`), and the IQM-against-env-steps, performance-profile
  and probability-of-improvement figures;
* ``random_draws.csv`` and the page's "Random draws": what random search's draws show, per
  random setting and level: the share past it with its exact interval, and the draws and env
  steps for an even chance of one past it (:mod:`hyper_trainers.study.random_draws`);
* ``transfer.csv``: the resolution experiment (:mod:`hyper_trainers.study.transfer`);
* ``behaviour.csv`` and the page's "Behaviour", with ``figures/behaviour-<setting>.png``: what
  the best controllers do on a road loop, when the study asks for it
  (:mod:`hyper_trainers.study.behaviour`);
* ``figures/``: convergence per setting (the paper's Fig. 3a, 4a, 6; with the median of each
  random setting compared with it, at the same evaluations) and of every setting by env steps,
  population heatmaps (Fig. 3b, 4b), the best controller's network (Fig. 5) with its formulas
  (eq. 4-6) or CPPN, its path on the track (Fig. 1b), and the resolution plot.

This module reads the run folders and writes the files, in that order; the rows are
:mod:`~hyper_trainers.study.summaries`' and :mod:`~hyper_trainers.study.comparisons`', the page
:mod:`~hyper_trainers.study.report_page`'s and the pictures
:mod:`~hyper_trainers.study.figures`'.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hyper_trainers.evolution.show import show_run
from hyper_trainers.runs import plots
from hyper_trainers.runs.atomic import atomic_write_csv, atomic_write_text
from hyper_trainers.runs.saved import read_json
from hyper_trainers.study import random_draws, transfer
from hyper_trainers.study.comparisons import (
    AGGREGATE_COLUMNS,
    COMPARISON_COLUMNS,
    aggregate_rows,
    comparison_rows,
    comparisons,
)
from hyper_trainers.study.config import StudySpec, run_folder
from hyper_trainers.study.figures import (
    plot_env_steps,
    plot_improvement,
    plot_iqm_curves,
    plot_pairs,
    plot_profiles,
    plot_setting,
    plot_transfer,
    random_references,
    trajectory,
)
from hyper_trainers.study.pilot import pilot_markdown
from hyper_trainers.study.report_page import BestController, results_page
from hyper_trainers.study.summaries import summarize_runs, summarize_setting


def _columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Every key of ``rows``, in order of first appearance."""
    return list(dict.fromkeys(k for row in rows for k in row))


def _csv(path: Path, rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> Path:
    cells = [{k: "" if row.get(k) is None else row.get(k) for k in columns} for row in rows]
    return atomic_write_csv(path, cells, columns)


def _each_setting(
    study: StudySpec, out: Path, figures: Path, walls: dict[str, Any]
) -> tuple[list[dict[str, Any]], list[dict[str, Any]], dict[str, Any], dict[str, Path], list[Path]]:
    """Every run's and setting's summary, the curves, each setting's best run, and the
    convergence and population figures."""
    all_runs: list[dict[str, Any]] = []
    settings: list[dict[str, Any]] = []
    curves: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    best_runs: dict[str, Path] = {}
    written: list[Path] = []
    folders_of = {
        s.name: [run_folder(out, s.name, seed) for seed in range(study.seeds_of(s))]
        for s in study.settings
    }
    metrics_of = {
        name: [plots.read_metrics(f, ("evaluations",)) for f in folders]
        for name, folders in folders_of.items()
    }
    references = random_references(study, folders_of, metrics_of)
    for setting in study.settings:
        folders, metrics = folders_of[setting.name], metrics_of[setting.name]
        runs = summarize_runs(study, setting, metrics, walls)
        all_runs += runs
        settings.append(summarize_setting(setting, runs, study.milestones, study.compare_at))
        curves[setting.name] = [(m["env_steps"], m["best_so_far"]) for m in metrics]
        finals = [r["final_best"] for r in runs]
        best_runs[setting.name] = folders[int(np.argmax(finals))]
        written += plot_setting(
            study, setting, folders, finals, figures, references.get(setting.name, [])
        )
    return all_runs, settings, curves, best_runs, written


def _best_controllers(
    study: StudySpec, best_runs: dict[str, Path], figures: Path
) -> tuple[list[BestController], list[Path]]:
    """Each genotype setting's best run: its network and trajectory pictures, its fitness and
    formulas."""
    best = []
    written: list[Path] = []
    for setting in study.settings:
        if not setting.kind.has_genotype:
            continue
        folder = best_runs[setting.name]
        printed = show_run(folder, figures / f"network-{setting.name}.png")
        written += [figures / p.name for p in figures.glob(f"network-{setting.name}*.png")]
        path = trajectory(folder, figures / f"trajectory-{setting.name}.png")
        written += [path] if path is not None else []
        fitness = float(read_json(folder / "best.json")["fitness"])
        formulas = [line for line in printed if line.startswith("f_")]
        best.append(BestController(setting, folder, fitness, formulas))
    return best, written


def write_report(
    study: StudySpec,
    out: Path,
    report: Path,
    state: dict[str, Any],
    transfers: list[dict[str, Any]] | None,
    workers: int = 1,
) -> list[Path]:
    """Write every table and figure of the study into ``report``; returns the files. The
    behaviour measures run on ``workers`` processes."""
    figures = report / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    all_runs, settings, curves, best_runs, written = _each_setting(
        study, out, figures, state.get("runs", {})
    )
    written.append(_csv(report / "runs.csv", all_runs, _columns(all_runs)))
    written.append(_csv(report / "results.csv", settings, _columns(settings)))
    compared = comparisons(study, all_runs)
    written.append(_csv(report / "comparisons.csv", comparison_rows(compared), COMPARISON_COLUMNS))
    aggregates = aggregate_rows(study, all_runs)
    written.append(_csv(report / "aggregates.csv", aggregates, AGGREGATE_COLUMNS))
    column = f"best_at_{study.compare_at}_steps" if study.compare_at else "final_best"
    statistic_figures = [
        path
        for path in (
            plot_iqm_curves(study, figures / "iqm-env-steps.png", curves),
            plot_profiles(study, figures / "profiles.png", all_runs, column),
            plot_improvement(study, figures / "improvement.png", compared),
        )
        if path is not None
    ]
    written += statistic_figures
    draws = random_draws.random_draws(study, out)  # before the pictures: it checks files
    if draws:
        written.append(random_draws.write_csv(report / "random_draws.csv", draws))
    written.append(plot_env_steps(study, figures / "convergence-env-steps.png", curves))
    pairs = plot_pairs(study, figures, curves)
    written += [path for _, _, path in pairs]
    best, pictures = _best_controllers(study, best_runs, figures)
    written += pictures
    behaviour: list[str] = []
    if study.behaviour is not None:
        from hyper_trainers.study.behaviour import write_behaviour

        files, behaviour = write_behaviour(study, out, report, best_runs, workers)
        written += files
    if transfers is not None:
        written.append(transfer.write_csv(report / "transfer.csv", transfers))
        written.append(plot_transfer(study, transfers, figures / "transfer.png"))
    page = results_page(
        study,
        settings=settings,
        best=best,
        behaviour=behaviour,
        compared=compared,
        pairs=pairs,
        draws=draws,
        transfers=transfers,
        state=state,
        runs=all_runs,
        aggregates=aggregates,
        statistic_figures=statistic_figures,
        pilot=pilot_markdown(out),
    )
    atomic_write_text(report / "results.md", page)
    written.append(report / "results.md")
    return written
