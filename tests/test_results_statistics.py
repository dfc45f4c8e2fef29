"""docs/results.md's statistics of the paper study, recomputed from the committed report's CSV
files: Holm's correction within the study file's family and over every test, the random draws'
share past 0.83, and the behaviour numbers the page quotes."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import pytest

from hyper_trainers.study.config import load_study
from hyper_trainers.study.statistics import holm

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "docs" / "study" / "paper"
PAGE = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
#: the head-to-head and the head-to-head under each variant, as docs/results.md's table has them
HEAD_TO_HEAD = {
    ("hypergp-mutation", "hyperneat"),
    ("hypergp-offspring50", "hyperneat"),
    ("hypergp-pop100", "hyperneat"),
    ("hypergp-tanh", "hyperneat"),
    ("hypergp-mutation", "hyperneat-dynamic"),
    ("hypergp-mutation", "hyperneat-delta1"),
    ("hypergp-radii-10-30", "hyperneat-radii-10-30"),
    ("hypergp-mutation-7x15", "hyperneat-7x15"),
    ("hypergp-mutation-4starts", "hyperneat-4starts"),
}


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def test_holm_over_the_committed_report_s_tests():
    every = rows(PAPER / "comparisons.csv")
    p = [float(r["p"]) for r in every]
    assert (len(p), sum(x < 0.05 for x in p)) == (138, 58)
    assert sum(x < 0.05 for x in holm(p)) == 29
    variants = [float(r["p"]) for r in every if (r["setting_a"], r["setting_b"]) in HEAD_TO_HEAD]
    assert (len(variants), sum(x < 0.05 for x in holm(variants))) == (45, 8)
    assert "Those are 138 tests, 58 of them at p < 0.05" in PAGE and "(29 do)" in PAGE


def test_the_family_s_tests_are_the_page_s():
    """statistics/comparisons.csv (benchmarks/study_comparisons.py from runs.csv) holds the
    paper.yaml family's 12 primary tests; their Holm p is Holm of their p, the page's table
    prints each, and every row it shares with the committed comparisons.csv is the same."""
    study = load_study("paper")
    found = rows(PAPER / "statistics" / "comparisons.csv")
    primary = [r for r in found if r["role"] == "primary"]
    assert [(r["setting_a"], r["setting_b"]) for r in primary] == list(study.family_pairs())
    assert {r["measure"] for r in primary} == {"env_steps_to_0.83"}
    adjusted = holm([float(r["p"]) for r in primary])
    assert [float(r["p_holm"]) for r in primary] == pytest.approx(adjusted)
    survive = [(r["setting_a"], r["setting_b"]) for r in primary if float(r["p_holm"]) < 0.05]
    assert survive == [
        ("hypergp-mutation", "hyperneat"),
        ("hyperneat", "random-hyperneat"),
        ("hypergp-pop100", "hyperneat"),
        ("hypergp-mutation", "cmaes"),
    ]
    assert "**4 of the 12 survive**" in PAGE
    table = PAGE[PAGE.index("| pair (runs) | median env steps to 0.83 |") :].split("\n\n")[0]
    printed = [line.split(" | ")[3] for line in table.splitlines()[2:]]
    assert [float(x) for x in printed] == pytest.approx([float(f"{v:.2g}") for v in adjusted])
    committed = {
        (r["setting_a"], r["setting_b"], r["measure"]): r for r in rows(PAPER / "comparisons.csv")
    }
    for r in found:
        old = committed[(r["setting_a"], r["setting_b"], r["measure"])]
        assert [old[k] for k in ("u", "p", "ci_low", "ci_high")] == [
            r[k] for k in ("u", "p", "ci_low", "ci_high")
        ]


def test_the_page_s_draws_and_behaviour_numbers():
    draws = {(r["setting"], r["level"]): r for r in rows(PAPER / "random_draws.csv")}
    gp = draws[("random-hypergp", "0.83")]
    assert (int(gp["past_level"]), int(gp["draws"])) == (39, 49500)
    assert f"{100 * float(gp['share']):.3f} %" == "0.079 %"
    assert "0.079 % of draws (39 of random search's 49 500" in PAGE
    behaviour = {(r["setting"], r["seed"]): r for r in rows(PAPER / "behaviour.csv")}
    seed6 = behaviour[("hyperneat-4starts", "6")]
    assert f"{float(seed6['fitness_from_8']):.3f}" == "0.087"
    others = [float(seed6[f"fitness_from_{i}"]) for i in range(1, 11) if i != 8]
    assert f"{min(others):.2f}–{max(others):.2f}" == "0.77–0.85"
    for seed, road, laps in (("2", "58", "0.49"), ("7", "64", "0.40")):
        r = behaviour[("eshyperneat", seed)]
        assert (f"{100 * float(r['starts_on_road']):.0f}", f"{float(r['starts_laps']):.2f}") == (
            road,
            laps,
        )
    assert re.search(r"keep 58 % and 64 % on road and go 0\.49 and 0\.40 laps", PAGE)
