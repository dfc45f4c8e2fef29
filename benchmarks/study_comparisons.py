"""Test the compared pairs of a study from its report's ``runs.csv`` alone, without its runs.

A study report written before reports held comparisons (``docs/study/road/``, whose runs are
not kept) still has every run's generations and env steps to each level and its best at the
equal budget in ``runs.csv``: the same numbers ``hyper-train study`` tests. This applies the
report's own tests (:func:`hyper_trainers.study.comparisons.comparisons`: Mann–Whitney U,
bootstrap interval of the difference of medians, seeded by the study) to them and writes
``comparisons.csv`` beside ``runs.csv``, printing the page's sentences.

Run: ``python benchmarks/study_comparisons.py road docs/study/road`` (seconds).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.core.untrusted import MAX_CONFIG_BYTES as MAX_FILE_BYTES
from hyper_trainers.runs.atomic import atomic_write_csv
from hyper_trainers.study.comparisons import COMPARISON_COLUMNS, comparison_rows, comparisons
from hyper_trainers.study.config import load_study
from hyper_trainers.study.report_page import comparisons_markdown


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", help="a bundled study's name or a study file")
    parser.add_argument("report", type=Path, help="the report folder holding runs.csv")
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
    atomic_write_csv(args.report / "comparisons.csv", comparison_rows(found), COMPARISON_COLUMNS)
    print("\n".join(comparisons_markdown(study, found)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
