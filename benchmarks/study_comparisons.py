"""Test the compared pairs of a study from its report's ``runs.csv`` alone, without its runs.

A study report written before reports held comparisons (``docs/study/road/``, whose runs are
not kept) still has every run's generations and env steps to each level and its best at the
equal budget in ``runs.csv``: the same numbers ``hyper-train study`` tests. This applies the
report's own tests (:func:`hyper_trainers.study.comparisons.comparisons`: Mann–Whitney U,
bootstrap interval of the difference of medians, probability of improvement, Holm's correction
within the study file's test family, seeded by the study) to them and writes
``comparisons.csv`` and ``aggregates.csv`` (each setting's IQM) into ``--out`` (default: beside
``runs.csv``), with ``statistics.md`` (the report's "Statistics" and "Comparisons" sections)
and the performance-profile and probability-of-improvement figures, printing the sections.

A runs.csv from before ``evaluations_per_generation`` does not say how many evaluations a
generation holds, so its pairs are compared on env steps (and the best at the budget) only.
The IQM curves need the runs' metrics.csv, which runs.csv does not hold.

Run: ``python benchmarks/study_comparisons.py road docs/study/road`` (seconds);
``python benchmarks/study_comparisons.py paper docs/study/paper --out docs/study/paper/statistics``
(a minute: 12 000 bootstrap resamples a test).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.core.untrusted import MAX_CONFIG_BYTES as MAX_FILE_BYTES
from hyper_trainers.runs.atomic import atomic_write_csv, atomic_write_text
from hyper_trainers.study.comparisons import (
    AGGREGATE_COLUMNS,
    COMPARISON_COLUMNS,
    aggregate_rows,
    comparison_rows,
    comparisons,
)
from hyper_trainers.study.config import load_study
from hyper_trainers.study.figures import plot_improvement, plot_profiles
from hyper_trainers.study.report_page import (
    comparisons_markdown,
    iqm_markdown,
    statistics_markdown,
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").partition("\n")[0])
    parser.add_argument("study", help="a bundled study's name or a study file")
    parser.add_argument("report", type=Path, help="the report folder holding runs.csv")
    parser.add_argument("--out", type=Path, help="where the files go (default: the report folder)")
    args = parser.parse_args(argv)
    runs_csv = args.report / "runs.csv"
    if not runs_csv.is_file():
        print(f"study_comparisons: no runs.csv in '{args.report}'", file=sys.stderr)
        return 2
    if runs_csv.stat().st_size > MAX_FILE_BYTES:
        print(f"study_comparisons: '{runs_csv}' is over {MAX_FILE_BYTES} bytes", file=sys.stderr)
        return 2
    try:
        study = load_study(args.study)
    except ConfigError as error:
        print(f"study_comparisons: {error}", file=sys.stderr)
        return 2
    try:
        with runs_csv.open(newline="", encoding="utf-8") as handle:
            runs = list(csv.DictReader(handle))
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        print(f"study_comparisons: cannot read '{runs_csv}': {error}", file=sys.stderr)
        return 2
    names = {s.name for s in study.settings}
    missing = sorted(names - {r.get("setting") for r in runs})
    if missing:
        print(f"study_comparisons: runs.csv has no runs of {', '.join(missing)}", file=sys.stderr)
        return 2
    try:
        found = comparisons(study, runs)
    except (KeyError, ValueError) as error:  # a column missing, a cell that is not a number
        print(f"study_comparisons: '{runs_csv}' is not a study report's: {error}", file=sys.stderr)
        return 2
    out = args.out or args.report
    (out / "figures").mkdir(parents=True, exist_ok=True)
    atomic_write_csv(out / "comparisons.csv", comparison_rows(found), COMPARISON_COLUMNS)
    aggregates = aggregate_rows(study, runs)
    atomic_write_csv(out / "aggregates.csv", aggregates, AGGREGATE_COLUMNS)
    column = f"best_at_{study.compare_at}_steps" if study.compare_at else "final_best"
    figures = [
        plot_profiles(study, out / "figures" / "profiles.png", runs, column),
        plot_improvement(study, out / "figures" / "improvement.png", found),
    ]
    md = [
        f"# Study `{study.name}`: statistics from its runs.csv",
        "",
        "Written by `python benchmarks/study_comparisons.py` from the report's runs.csv alone "
        "(the runs' folders are not needed): the primary endpoint's tests within the study "
        "file's family after Holm's correction, the IQMs and the comparisons with their "
        "probabilities of improvement. The IQM curves against env steps need the runs' "
        "metrics.csv; `hyper-train study --report-only` draws them.",
        "",
        *statistics_markdown(study, found, runs, registered=None, known=False),
    ]
    md += iqm_markdown(study, aggregates)
    for figure in figures:
        md += [f"![{figure.stem}](figures/{figure.name})", ""] if figure is not None else []
    md += comparisons_markdown(study, found)
    text = "\n".join(md) + "\n"
    atomic_write_text(out / "statistics.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
