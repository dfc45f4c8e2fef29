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
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hyper_trainers.runs import plots
from hyper_trainers.runs.atomic import atomic_write_csv, atomic_write_text
from hyper_trainers.runs.saved import read_json
from hyper_trainers.runs.show import show_run
from hyper_trainers.study import formats, random_draws
from hyper_trainers.study.comparisons import (
    COMPARISON_COLUMNS,
    Measure,
    comparison_rows,
    comparisons,
)
from hyper_trainers.study.config import (
    ALL_PAIRS_UP_TO,
    SettingSpec,
    StudySpec,
    run_folder,
)
from hyper_trainers.study.figures import (
    plot_env_steps,
    plot_pairs,
    plot_setting,
    plot_transfer,
    random_references,
    trajectory,
)
from hyper_trainers.study.statistics import (
    ALPHA,
    CONFIDENCE,
    RESAMPLES,
    Comparison,
)
from hyper_trainers.study.summaries import summarize_runs, summarize_setting
from hyper_trainers.study.transfer import inputs_of
from hyper_trainers.training import kind_for


def species_markdown(settings: Sequence[dict[str, Any]]) -> str:
    """The species the NEAT-based settings kept (empty when there are none)."""
    rows = [s for s in settings if "species_mean" in s]
    if not rows:
        return ""
    lines = [
        "| setting | mean species over the run | species at the end | δ_t at the end |",
        "|---|---|---|---|",
    ]
    for s in rows:
        threshold = f"{s['threshold_final']:.2f}" if "threshold_final" in s else "fixed"
        lines.append(
            f"| {s['label']} | {s['species_mean']:.1f} | {s['species_final']:.1f} | {threshold} |"
        )
    return "\n".join(lines) + "\n"


def _columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Every key of ``rows``, in order of first appearance."""
    return list(dict.fromkeys(k for row in rows for k in row))


def _csv(path: Path, rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> Path:
    cells = [{k: "" if row.get(k) is None else row.get(k) for k in columns} for row in rows]
    return atomic_write_csv(path, cells, columns)


def _milestone_cell(s: dict[str, Any], level: float) -> str:
    generation = s[f"median_generation_to_{level:g}"]
    steps = s[f"median_env_steps_to_{level:g}"]
    if steps is None:
        where = "never"
    else:
        where = (
            formats.steps(steps)
            if generation is None
            else f"{generation:g}, {formats.steps(steps)}"
        )
    return f"| {s[f'runs_reaching_{level:g}']}/{s['runs']} ({where}) "


def _compare_cell(s: dict[str, Any]) -> str:
    value = s["mean_best_at_compare_steps"]
    return "| n/a " if value is None else f"| {value:.3f} "


def _paper(value: Any) -> str:
    return f" ({value})" if value not in ("", None) else ""


def results_markdown(study: StudySpec, settings: Sequence[dict[str, Any]]) -> str:
    t = study.target
    lines = [
        f"| setting | runs | median generation to {t:g} (paper) | median env steps to {t:g} "
        f"| runs reaching {t:g} (paper) | mean final best (paper) | final best, min–max "
        + "".join(
            f"| runs reaching {m:g} (median generation, env steps) " for m in study.milestones
        )
        + (
            f"| mean best at {formats.steps(study.compare_at)} env steps "
            if study.compare_at is not None
            else ""
        )
        + "| env steps per run | wall time per run |",
        "|---|---|---|---|---|---|---|"
        + "---|" * (2 + len(study.milestones) + (study.compare_at is not None)),
    ]
    for s in settings:
        generation = s["median_generation_to_target"]
        generation_text = (
            "n/a"
            if not kind_for(s["algorithm"]).counts_generations
            else ("never" if generation is None else f"{generation:g}")
        )
        paper_generation = _paper(s["paper_median_generation"])
        lines.append(
            f"| {s['label']} | {s['runs']} | {generation_text}{paper_generation}"
            f" | {formats.steps(s['median_env_steps_to_target'])} "
            f"| {s['runs_reaching_target']}/{s['runs']}{_paper(s['paper_reached'])} "
            f"| {s['mean_final_best']:.3f}{_paper(s['paper_mean_final'])} "
            f"| {s['min_final_best']:.3f}–{s['best_final']:.3f} "
            + "".join(_milestone_cell(s, m) for m in study.milestones)
            + (_compare_cell(s) if study.compare_at is not None else "")
            + f"| {formats.steps(s['mean_env_steps'])} | {s['mean_wall_time_s']:.0f} s |"
        )
    return "\n".join(lines) + "\n"


def transfer_markdown(study: StudySpec, rows: Sequence[dict[str, Any]]) -> str:
    spec = study.transfer
    assert spec is not None
    grids = [f"{g[0]}x{g[1]}" for g in spec.grids]
    lines = [
        "| setting | genotype size | "
        + " | ".join(f"{g.replace('x', ' × ')} ({inputs_of(rows, g)} inputs)" for g in grids)
        + " |",
        "|---|---|" + "---|" * len(grids),
    ]
    for name in [*spec.settings, *([spec.direct] if spec.direct else [])]:
        mine = [r for r in rows if r["setting"] == name]
        label = study.setting(name).label
        if name == spec.direct:
            sizes = " / ".join(str(r["genotype_size"]) for r in mine if r["seed"] == 0)
            cells = [
                f"{statistics.mean(r['trained_fitness'] for r in mine):.3f} (trained here)"
                if i == 0
                else "cannot run"
                for i in range(len(grids))
            ]
            lines.append(f"| {label} | {sizes} (grows) | " + " | ".join(cells) + " |")
            continue
        size = statistics.mean(r["genotype_size"] for r in mine)
        for scaling in spec.scalings:
            cells = []
            for g in grids:
                values = [r["fitness"] for r in mine if r["grid"] == g and r["scaling"] == scaling]
                cells.append(f"{statistics.mean(values):.3f} ({min(values):.3f}–{max(values):.3f})")
            name_cell = label if scaling == "none" else f"{label}, {scaling} scaling"
            lines.append(f"| {name_cell} | {size:.0f} (fixed) | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


_CONFIDENCE = f"{CONFIDENCE * 100:g} %"


def _p_is(p: float) -> str:
    return f"p {formats.p_value(p)}" if p < 0.001 else f"p = {formats.p_value(p)}"


def verdict(a: SettingSpec, b: SettingSpec, measure: Measure, c: Comparison) -> str:
    """The plain sentence: which is ahead where the test finds a difference, with p and the
    interval; elsewhere that none was detected with these runs."""
    if not c.differs:
        return f"no difference detected with n = {c.n_a} and {c.n_b} runs ({_p_is(c.test.p)})"
    a_larger = c.test.u > c.n_a * c.n_b / 2  # U is a's: the test's direction
    if measure.unit == "fitness":
        how = f"{(a if a_larger else b).label} is higher"
    else:
        what = "generations" if measure.unit == "generation" else "env steps"
        how = f"{(b if a_larger else a).label} reaches {measure.level:g} in fewer {what}"
    i = c.interval
    return (
        f"differs ({_p_is(c.test.p)}, {_CONFIDENCE} CI of the difference of medians "
        f"[{measure.show(i.low)}, {measure.show(i.high)}]): {how}"
    )


def comparisons_markdown(
    study: StudySpec, found: Sequence[tuple[SettingSpec, SettingSpec, Measure, Comparison]]
) -> list[str]:
    """The page's "Comparisons": the table, then a sentence per pair and measure."""
    if not found:
        if study.compare is None and len(study.settings) > ALL_PAIRS_UP_TO:
            return [
                "## Comparisons",
                "",
                f"The study has {len(study.settings)} settings and no `compare:` list, so no "
                "pairs are tested; name them in the study file (docs/cli.md).",
                "",
            ]
        return []
    where = "on each level" + (" and at the equal budget" if study.compare_at else "")
    md = [
        "## Comparisons",
        "",
        f"Each pair of settings the study compares, {where}: a two-sided Mann–Whitney U test "
        "(a run that never reaches a level ranks last, and such runs tie) and a "
        f"{_CONFIDENCE} percentile-bootstrap interval of the difference of the medians, a − b "
        f"({f'{RESAMPLES:,}'.replace(',', ' ')} resamples, seeded by the study, the pair and "
        "the measure); a bound of ±∞ means that in 2.5 % or more of the resamples one median "
        "is never and the other is not. U is a's: the pairs of runs in which a's value is the "
        "larger, ties counting ½. "
        f"Each p is its own comparison's, not adjusted for the {len(found)} in this table; a "
        f"difference is claimed where p < {ALPHA:g}. The test asks whether one setting's runs "
        "tend to be larger, the interval how far apart the medians are: with few and tied runs "
        "the two can disagree at the edge (a difference whose interval reaches 0).",
        "",
        "| a | b | measure | runs (a, b) | median a | median b | U | p "
        f"| median a − median b ({_CONFIDENCE} CI) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for a, b, measure, c in found:
        i = c.interval
        md.append(
            f"| {a.label} | {b.label} | {measure.title} | {c.n_a}, {c.n_b} "
            f"| {measure.show_median(c.median_a)} | {measure.show_median(c.median_b)} "
            f"| {c.test.u:.10g} | {formats.p_value(c.test.p)} "
            f"| {measure.show(i.difference)} [{measure.show(i.low)}, {measure.show(i.high)}] |"
        )
    md.append("")
    pair = None
    for a, b, measure, c in found:
        if (a.name, b.name) != pair:
            pair = (a.name, b.name)
            md.append(f"* **{a.label}** (a) against **{b.label}** (b):")
        md.append(f"    * {measure.title}: {verdict(a, b, measure, c)}")
    md.append("")
    return md


def pair_figures_markdown(
    study: StudySpec, pairs: Sequence[tuple[SettingSpec, SettingSpec, Path]]
) -> list[str]:
    """The sentence linking each compared pair's figure (:func:`figures.plot_pairs`); none
    without a pair."""
    if not pairs:
        return []
    links = [f"[{a.label} against {b.label}](figures/{path.name})" for a, b, path in pairs]
    levels = ", ".join(f"{v:g}" for v in (study.target, *study.milestones))
    where = (
        f"; dotted: the equal budget, {formats.steps(study.compare_at)}" if study.compare_at else ""
    )
    return [
        f"Each pair on the env-step axis (dashed: the levels {levels}{where}): "
        + ", ".join(links)
        + ".",
        "",
    ]


def _needed(row: dict[str, Any], key: str, show: Callable[[float], str]) -> str:
    """n½ (or its env steps) and its interval; "more than" the upper end's with no draw past."""
    low, high = row[f"{key}_low"], row[f"{key}_high"]
    if math.isinf(row[key]):
        return f"more than {show(low)}"
    return f"{show(row[key])} [{show(low)}, {show(high)}]"


def random_draws_markdown(study: StudySpec, rows: Sequence[dict[str, Any]]) -> list[str]:
    """The page's "Random draws" (:mod:`hyper_trainers.study.random_draws`); none without a
    random setting."""
    if not rows:
        return []
    md = [
        "## Random draws",
        "",
        "Random search's individuals are independent draws: per random setting (its runs "
        "pooled) and level, the draws that scored at least the level, their share with its "
        f"exact (Clopper–Pearson) {_CONFIDENCE} interval, and n½ = ln 0.5 / ln(1 − share), the "
        "draws (and env steps) after which at least one is past the level with an even chance; "
        "its interval is from the share's ends, \"more than\" the upper end's where no draw is.",
        "",
        "| setting | level | runs | draws past the level | share "
        f"({_CONFIDENCE} CI) | env steps a draw | n½: draws for an even chance (CI) "
        "| env steps for an even chance (CI) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        md.append(
            f"| {study.setting(r['setting']).label} | {r['level']:g} | {r['runs']} "
            f"| {formats.count(r['past_level'])} of {formats.count(r['draws'])} "
            f"| {formats.share(r['share'])} "
            f"[{formats.share(r['share_low'])}, {formats.share(r['share_high'])}] "
            f"| {formats.env_steps(r['env_steps_per_draw'])} "
            f"| {_needed(r, 'draws_for_even_chance', formats.count)} "
            f"| {_needed(r, 'env_steps_for_even_chance', formats.env_steps)} |"
        )
    md.append("")
    return md


def _summaries(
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
) -> tuple[list[tuple[SettingSpec, Path, float, list[str]]], list[Path]]:
    """Each genotype setting's best run: its network and trajectory pictures, its fitness and
    formulas."""
    best_lines = []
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
        best_lines.append((setting, folder, fitness, formulas))
    return best_lines, written


def _cost_markdown(settings: list[dict[str, Any]], state: dict[str, Any]) -> list[str]:
    sessions = state.get("sessions", [])
    total = sum(s.get("wall_time_s", 0.0) for s in sessions)
    cores = max((s.get("cores", 0) for s in sessions), default=0)
    names = {s["setting"] for s in settings}
    runs = [
        r for key, r in state.get("runs", {}).items() if key.split("/")[0] in names
    ]  # a run's wall time counts all its sessions, the unfinished ones' too
    core_hours = sum(float(r.get("wall_time_s", 0.0)) for r in runs) / 3600
    md = [
        "## Cost",
        "",
        f"Running the runs took {total / 60:.1f} min of wall time on {cores} cores "
        f"over {len(sessions)} session(s) (one killed outright counts up to its last finished "
        f"run); the {len(runs)} runs' own wall times add up to {core_hours:.1f} core-hours, a "
        "run on a core. Per generation:",
        "",
    ]
    for s in settings:
        if s["wall_time_per_generation_s"] is not None:
            md.append(f"* {s['label']}: {s['wall_time_per_generation_s']:.2f} s")
    return md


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
    from hyper_trainers.study import transfer as transfer_module

    figures = report / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    all_runs, settings, curves, best_runs, written = _summaries(
        study, out, figures, state.get("runs", {})
    )
    written.append(_csv(report / "runs.csv", all_runs, _columns(all_runs)))
    written.append(_csv(report / "results.csv", settings, _columns(settings)))
    compared = comparisons(study, all_runs)
    written.append(_csv(report / "comparisons.csv", comparison_rows(compared), COMPARISON_COLUMNS))
    draws = random_draws.random_draws(study, out)  # before the pictures: it checks files
    if draws:
        written.append(random_draws.write_csv(report / "random_draws.csv", draws))
    written.append(plot_env_steps(study, figures / "convergence-env-steps.png", curves))
    pairs = plot_pairs(study, figures, curves)
    written += [path for _, _, path in pairs]
    best_lines, pictures = _best_controllers(study, best_runs, figures)
    written += pictures

    md = [f"# Study `{study.name}`", ""]
    if study.description:
        md += [study.description.strip(), ""]
    md += [results_markdown(study, settings)]
    species = species_markdown(settings)
    if species:
        md += ["Species kept by the NEAT-based settings (means over their runs):", "", species]
    md += ["Best controller of each setting (the run with the highest final best):", ""]
    for setting, folder, fitness, formulas in best_lines:
        md.append(f"* {setting.label}: {folder.name}, fitness {fitness:.4f}")
        md += [f"    * `{f}`" for f in formulas]
    md.append("")
    if study.behaviour is not None:
        from hyper_trainers.study.behaviour import write_behaviour

        files, section = write_behaviour(study, out, report, best_runs, workers)
        written += files
        md += section
    md += comparisons_markdown(study, compared) + pair_figures_markdown(study, pairs)
    md += random_draws_markdown(study, draws)
    if transfers is not None:
        written.append(transfer_module.write_csv(report / "transfer.csv", transfers))
        written.append(plot_transfer(study, transfers, figures / "transfer.png"))
        md += ["## Resolution", "", transfer_markdown(study, transfers)]
        trained = [s for s in settings if s["setting"] in study.transfer.trained]  # type: ignore[union-attr]
        if trained:
            md += [
                "Trained from scratch at another grid:",
                "",
                results_markdown(study, trained),
            ]
    md += _cost_markdown(settings, state)
    atomic_write_text(report / "results.md", "\n".join(md) + "\n")
    written.append(report / "results.md")
    return written
