"""``benchmarks/study_comparisons.py``: a report's compared pairs tested from its runs.csv."""

from __future__ import annotations

import csv
import importlib.util
import shutil
import sys
from pathlib import Path

import pytest
from scipy.stats import mannwhitneyu

ROOT = Path(__file__).resolve().parents[1]
ROAD = ROOT / "docs" / "study" / "road"


def script():
    spec = importlib.util.spec_from_file_location(
        "study_comparisons", ROOT / "benchmarks" / "study_comparisons.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def test_the_road_report_s_pairs_are_tested_from_its_runs(tmp_path, capsys):
    shutil.copy(ROAD / "runs.csv", tmp_path / "runs.csv")
    assert script().main(["road", str(tmp_path)]) == 0
    found = {
        (r["setting_a"], r["setting_b"], r["measure"]): r
        for r in rows(tmp_path / "comparisons.csv")
    }
    runs = rows(tmp_path / "runs.csv")
    best = {
        s: [float(r["best_at_4950000_steps"]) for r in runs if r["setting"] == s]
        for s in ("hypergp-mutation", "hyperneat")
    }
    row = found[("hypergp-mutation", "hyperneat", "best_at_4950000_steps")]
    expected = mannwhitneyu(
        best["hypergp-mutation"], best["hyperneat"], alternative="two-sided", method=row["p_method"]
    )
    assert float(row["p"]) == pytest.approx(expected.pvalue)
    assert float(row["u"]) == expected.statistic
    assert "## Comparisons" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("prepare", "message"),
    [
        (lambda d: None, "no runs.csv in"),
        (
            lambda d: (d / "runs.csv").write_text("setting,seed\nhyperneat,0\n"),
            "runs.csv has no runs of",
        ),
    ],
)
def test_bad_input_is_one_line(tmp_path, capsys, prepare, message):
    prepare(tmp_path)
    assert script().main(["road", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "comparisons.csv").exists()


@pytest.mark.parametrize(
    ("study", "runs", "message"),
    [
        ("nosuch", "setting\n", "no study file 'nosuch'"),
        ("road", b"setting\n\xff\xfe\n", "cannot read"),
    ],
)
def test_a_bad_study_or_unreadable_csv_is_one_line(tmp_path, capsys, study, runs, message):
    path = tmp_path / "runs.csv"
    path.write_bytes(runs if isinstance(runs, bytes) else runs.encode())
    assert script().main([study, str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "comparisons.csv").exists()
