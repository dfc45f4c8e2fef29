"""``results.md``, the report's page: the results table, the species, the best controllers,
the comparisons with a sentence each, the links to their figures, the random draws, the
resolution tables and the cost.

Text only: every number on it is one of the rows the report has computed (in ``summaries``,
``comparisons``, ``random_draws``, ``transfer``), so the page says what the CSV files hold.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

from hyper_trainers.study import formats
from hyper_trainers.study.comparisons import (
    PRIMARY,
    Measure,
    Tested,
    generations_compare,
    setting_measures,
)
from hyper_trainers.study.config import ALL_PAIRS_UP_TO, SettingSpec, StudySpec
from hyper_trainers.study.statistics import ALPHA, CONFIDENCE, RESAMPLES, Comparison
from hyper_trainers.study.transfer import inputs_of
from hyper_trainers.training import kind_for


class BestController(NamedTuple):
    """A setting's best run as the page lists it: its folder, fitness and formulas (HyperGP's
    CPPFs; none for the other encodings)."""

    setting: SettingSpec
    folder: Path
    fitness: float
    formulas: list[str]


def results_page(
    study: StudySpec,
    *,
    settings: Sequence[dict[str, Any]],
    best: Sequence[BestController],
    behaviour: Sequence[str],
    compared: Sequence[Tested],
    pairs: Sequence[tuple[SettingSpec, SettingSpec, Path]],
    draws: Sequence[dict[str, Any]],
    transfers: Sequence[dict[str, Any]] | None,
    state: dict[str, Any],
    runs: Sequence[dict[str, Any]] = (),
    aggregates: Sequence[dict[str, Any]] = (),
    statistic_figures: Sequence[Path] = (),
    pilot: Sequence[str] = (),
) -> str:
    """The whole page, its sections in order. ``settings`` are results.csv's rows;
    ``behaviour`` the section :func:`hyper_trainers.study.behaviour.write_behaviour` wrote (none
    without one); ``pairs`` the compared pairs' figures; ``draws`` random_draws.csv's rows;
    ``transfers`` transfer.csv's (None: no resolution experiment); ``state`` study.json's, for
    the cost; ``runs`` runs.csv's rows, ``aggregates`` aggregates.csv's, ``statistic_figures``
    the IQM, profile and improvement figures, ``pilot`` the pilot's section (none without)."""
    md = [f"# Study `{study.name}`", ""]
    if study.description:
        md += [study.description.strip(), ""]
    md += [results_markdown(study, settings)]
    species = species_markdown(settings)
    if species:
        md += ["Species kept by the NEAT-based settings (means over their runs):", "", species]
    heldout = heldout_markdown(settings)
    if heldout:
        md += [
            "Held-out episodes, which selection never saw: the final best's mean fitness on "
            "each held-out set (median over the runs; the set's episodes in each run's "
            "config.json):",
            "",
            heldout,
        ]
    md += best_controllers_markdown(best)
    md += behaviour
    md += pilot
    md += statistics_markdown(study, compared, runs, state.get("registered"))
    md += iqm_markdown(study, aggregates)
    for figure in statistic_figures:
        md += [f"![{figure.stem}](figures/{figure.name})", ""]
    md += comparisons_markdown(study, compared) + pair_figures_markdown(study, pairs)
    md += random_draws_markdown(study, draws)
    if transfers is not None:
        md += resolution_markdown(study, transfers, settings)
    md += cost_markdown(settings, state)
    return "\n".join(md) + "\n"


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
    """The results table, a row per results.csv row, the paper's numbers in parentheses."""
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


def heldout_markdown(settings: Sequence[dict[str, Any]]) -> str:
    """A row per setting with held-out sets, a column per set: the median over its runs of
    the final best's held-out score (empty when no setting has any)."""
    names = list(
        dict.fromkeys(
            k.removeprefix("median_heldout_")
            for s in settings
            for k in s
            if k.startswith("median_heldout_")
        )
    )
    if not names:
        return ""
    lines = [
        "| setting | mean final best | " + " | ".join(f"held-out `{n}`" for n in names) + " |",
        "|---|---|" + "---|" * len(names),
    ]
    for s in settings:
        cells = [s.get(f"median_heldout_{n}") for n in names]
        if all(c is None for c in cells):
            continue
        shown = ["n/a" if c is None else f"{c:.3f}" for c in cells]
        lines.append(f"| {s['label']} | {s['mean_final_best']:.3f} | " + " | ".join(shown) + " |")
    return "\n".join(lines) + "\n"


def best_controllers_markdown(best: Sequence[BestController]) -> list[str]:
    """Each genotype setting's best run, its fitness and formulas."""
    md = ["Best controller of each setting (the run with the highest final best):", ""]
    for setting, folder, fitness, formulas in best:
        md.append(f"* {setting.label}: {folder.name}, fitness {fitness:.4f}")
        md += [f"    * `{f}`" for f in formulas]
    md.append("")
    return md


_CONFIDENCE = f"{CONFIDENCE * 100:g} %"


def _p_is(p: float) -> str:
    return f"p {formats.p_value(p)}" if p < 0.001 else f"p = {formats.p_value(p)}"


def verdict(
    a: SettingSpec, b: SettingSpec, measure: Measure, c: Comparison, p_holm: float | None = None
) -> str:
    """The plain sentence: which is ahead where the test finds a difference, with p and the
    interval; elsewhere that none was detected with these runs. A primary test (``p_holm``
    given) says whether it survives Holm's correction within the family."""
    holm = "" if p_holm is None else f", Holm-adjusted p = {formats.p_value(p_holm)}"
    survives = (
        ""
        if p_holm is None
        else (" (survives the family's correction)" if p_holm < ALPHA else " (not after Holm)")
    )
    if not c.differs:
        return f"no difference detected with n = {c.n_a} and {c.n_b} runs ({_p_is(c.test.p)}{holm})"
    a_larger = c.test.u > c.n_a * c.n_b / 2  # U is a's: the test's direction
    if measure.unit == "fitness":
        how = f"{(a if a_larger else b).label} is higher"
    else:
        what = "generations" if measure.unit == "generation" else "env steps"
        how = f"{(b if a_larger else a).label} reaches {measure.level:g} in fewer {what}"
    i = c.interval
    return (
        f"differs ({_p_is(c.test.p)}{holm}, {_CONFIDENCE} CI of the difference of medians "
        f"[{measure.show(i.low)}, {measure.show(i.high)}]): {how}{survives}"
    )


def comparisons_markdown(study: StudySpec, found: Sequence[Tested]) -> list[str]:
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
        "larger, ties counting ½; P(a better) = U / (n·m), where the better of two times is the "
        "lower, with its bootstrap interval. "
        "A row marked *primary* is the study's primary endpoint on a pair of its test family "
        "(see Statistics); its Holm-adjusted p decides whether it is a conclusion. Every other "
        f"row is exploratory: its own p, not adjusted for the {len(found)} in this table "
        "(Holm over all of them is `p_holm_all` in comparisons.csv). "
        "With few and tied runs the test and the interval can disagree at the edge (a "
        "difference whose interval reaches 0).",
        "",
        "| a | b | measure | runs (a, b) | median a | median b | U | p | Holm p (family) "
        f"| median a − median b ({_CONFIDENCE} CI) | P(a better) ({_CONFIDENCE} CI) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for t in found:
        c, measure, i, poi = t.comparison, t.measure, t.comparison.interval, t.improvement
        role = " (*primary*)" if t.role == PRIMARY else ""
        md.append(
            f"| {t.a.label} | {t.b.label} | {measure.title}{role} | {c.n_a}, {c.n_b} "
            f"| {measure.show_median(c.median_a)} | {measure.show_median(c.median_b)} "
            f"| {c.test.u:.10g} | {formats.p_value(c.test.p)} "
            f"| {'' if t.p_holm is None else formats.p_value(t.p_holm)} "
            f"| {measure.show(i.difference)} [{measure.show(i.low)}, {measure.show(i.high)}] "
            f"| {poi.value:.2f} [{poi.low:.2f}, {poi.high:.2f}] |"
        )
    md.append("")
    pair = None
    for t in found:
        if (t.a.name, t.b.name) != pair:
            pair = (t.a.name, t.b.name)
            md.append(f"* **{t.a.label}** (a) against **{t.b.label}** (b):")
        md.append(
            f"    * {t.measure.title}: {verdict(t.a, t.b, t.measure, t.comparison, t.p_holm)}"
        )
    md.append("")
    return md


def statistics_markdown(
    study: StudySpec,
    found: Sequence[Tested],
    runs: Sequence[dict[str, Any]],
    registered: dict[str, Any] | None,
    known: bool = True,
) -> list[str]:
    """The page's "Statistics": the primary endpoint and the test family, whether they were
    declared before the runs (``registered``: study.json's record at its first session; not
    ``known`` without study.json), the family's tests after Holm, and the pairs compared on env
    steps only."""
    md = ["## Statistics", ""]
    if study.primary is None:
        md += [
            "The study declares no primary endpoint (`primary:`), so no test is confirmatory: "
            "every comparison below is exploratory, its p its own.",
            "",
        ]
    else:
        declared = {"primary": _plain(study.primary), "family": _plain(study.family)}
        when = (
            "declared in the study file (whether before the runs, study.json records; it is not "
            "read here)"
            if not known
            else "declared in the study file before its first run (study.json's record)"
            if registered is not None and registered == declared
            else "**not** recorded before the runs (study.json's first session had "
            + ("other ones" if registered and any(registered.values()) else "none")
            + "): declared after the runs were seen, so read it as a summary, not a "
            "pre-registration"
        )
        family = study.family_pairs()
        whose = (
            "the family named in `family:`"
            if study.family is not None
            else ("every compared pair (no `family:` given)")
        )
        tests = [t for t in found if t.role == PRIMARY]
        survive = [t for t in tests if t.p_holm is not None and t.p_holm < ALPHA]
        md += [
            f"Primary endpoint: **{study.primary.title}**, {when}. Test family: its test on "
            f"{whose}, {len(family)} pair(s), {len(tests)} test(s); Holm's step-down "
            f"correction within the family, family-wise error rate {ALPHA:g}. "
            f"**{len(survive)} of {len(tests)} survive.** Every other test on this page is "
            "exploratory.",
            "",
        ]
        md += [
            f"* {t.a.label} against {t.b.label}: "
            + verdict(t.a, t.b, t.measure, t.comparison, t.p_holm)
            for t in tests
        ]
        missing = [p for p in family if not any((t.a.name, t.b.name) == p for t in tests)]
        md += [
            f"* {study.setting(a).label} against {study.setting(b).label}: no primary test "
            "(their generations are not alike)"
            for a, b in missing
        ]
        md.append("")
    return md + _env_steps_only_markdown(study, runs)


def _env_steps_only_markdown(study: StudySpec, runs: Sequence[dict[str, Any]]) -> list[str]:
    """The compared pairs whose generations are not alike, compared on env steps only."""
    md: list[str] = []
    unlike = [
        (study.setting(a), study.setting(b))
        for a, b in study.pairs()
        if study.setting(a).kind.counts_generations
        and study.setting(b).kind.counts_generations
        and not generations_compare(study.setting(a), study.setting(b), runs)
    ]
    if unlike and not any(r.get("evaluations_per_generation") not in ("", None) for r in runs):
        md += [
            "runs.csv does not say how many evaluations a generation holds (it predates "
            "`evaluations_per_generation`), so every pair is compared on env steps only.",
            "",
        ]
    elif unlike:
        md += [
            "Compared on env steps only, their generations holding different numbers of "
            "evaluations (or runs.csv not saying how many): "
            + "; ".join(f"{a.label} and {b.label}" for a, b in unlike)
            + ".",
            "",
        ]
    return md


def _plain(value: Any) -> Any:
    """A spec as study.json holds it (dataclasses as dicts, tuples as lists)."""
    from hyper_trainers.core.typed_config import to_dict

    if value is None:
        return None
    if hasattr(value, "__dataclass_fields__"):
        return to_dict(value)
    return [list(p) for p in value]


def iqm_markdown(study: StudySpec, rows: Sequence[dict[str, Any]]) -> list[str]:
    """The IQM of each setting's runs on each measure, with its interval (aggregates.csv)."""
    if not rows:
        return []
    titles = {m.name: m for m in setting_measures(study)}
    names = list(titles)
    md = [
        "Interquartile mean (IQM: the mean of the middle half of the runs) of each setting, "
        f"with its {_CONFIDENCE} stratified-bootstrap interval (rliable's estimator; "
        "aggregates.csv); ∞ where a never-run is in the middle half:",
        "",
        "| setting | " + " | ".join(titles[n].title for n in names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for setting in study.settings:
        mine = {r["measure"]: r for r in rows if r["setting"] == setting.name}
        if not mine:
            continue
        cells = []
        for name in names:
            r, m = mine[name], titles[name]
            cells.append(f"{m.show(r['iqm'])} [{m.show(r['iqm_low'])}, {m.show(r['iqm_high'])}]")
        md.append(f"| {setting.label} | " + " | ".join(cells) + " |")
    md.append("")
    return md


def pair_figures_markdown(
    study: StudySpec, pairs: Sequence[tuple[SettingSpec, SettingSpec, Path]]
) -> list[str]:
    """The sentence linking each compared pair's figure
    (:func:`hyper_trainers.study.figures.plot_pairs`); none without a pair."""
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


def resolution_markdown(
    study: StudySpec, transfers: Sequence[dict[str, Any]], settings: Sequence[dict[str, Any]]
) -> list[str]:
    """The page's "Resolution": the transferred genotypes' table, then the results of the
    settings trained from scratch at another grid (``study.transfer.trained``)."""
    md = ["## Resolution", "", transfer_markdown(study, transfers)]
    trained = [s for s in settings if s["setting"] in study.transfer.trained]  # type: ignore[union-attr]
    if trained:
        md += [
            "Trained from scratch at another grid:",
            "",
            results_markdown(study, trained),
        ]
    return md


def transfer_markdown(study: StudySpec, rows: Sequence[dict[str, Any]]) -> str:
    """The resolution table from transfer.csv's rows: each transferred setting's fitness per
    grid and scaling (mean, min–max over its runs); the direct encoding's genotype sizes, which
    grow with the grid, so that it runs only where it was trained."""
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


def cost_markdown(settings: Sequence[dict[str, Any]], state: dict[str, Any]) -> list[str]:
    """The page's "Cost": the sessions' wall time and cores, the runs' core-hours, and each
    setting's wall time per generation (``state`` is study.json's)."""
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
