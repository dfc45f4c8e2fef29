"""``hyper-train study``: runs in parallel, resumes, transfers genotypes, writes its report."""

from __future__ import annotations

import copy
import csv
import json
import math
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path
from typing import Any

import pytest
import yaml
from hyper_testing import requires_vivae

from hyper_trainers.cli import main
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.runs.claim import claim_folder
from hyper_trainers.study import runner
from hyper_trainers.study.config import StudySpec, bundled_studies, load_study
from hyper_trainers.study.runner import plan, run_data

pytestmark = requires_vivae

SHORT = {"env.max_steps": 150}
TINY = {
    "name": "tiny",
    "seeds": 2,
    "milestones": [0.5],
    "compare_at": 2000,
    "settings": [
        {
            "name": "gp",
            "label": "HyperGP",
            "algorithm": {"name": "hypergp", "pop_size": 6, "offspring": 6},
            "generations": 4,
            "set": SHORT,
            "paper": {"median_generation": 20},
        },
        {
            "name": "neat",
            "algorithm": {"name": "hyperneat", "pop_size": 6},
            "generations": 3,
            "set": SHORT,
        },
        {
            "name": "direct",
            "algorithm": {"name": "cmaes", "pop_size": 6},
            "env_steps": 3000,
            "seeds": 1,
            "set": SHORT,
        },
    ],
    "transfer": {"settings": ["gp", "neat"], "grids": [[3, 5], [5, 9]], "direct": "direct"},
}


def write_study(folder: Path, data: dict) -> Path:
    path = folder / "study.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def outcomes(out: Path) -> dict[str, list[str]]:
    """Every run's best-so-far curve: what must not depend on workers or interruptions."""
    return {
        str(p.parent.relative_to(out)): [r["best_so_far"] for r in rows(p)]
        for p in sorted((out / "runs").glob("*/*/metrics.csv"))
    }


def study_process(config: Path, out: Path, **popen: Any) -> subprocess.Popen:
    """``hyper-train study`` in a child process with one worker (for tests that kill it)."""
    cmd = [sys.executable, "-m", "hyper_trainers.cli", "study", str(config), "--out", str(out)]
    return subprocess.Popen(
        [*cmd, "--workers", "1", "--no-progress"], stdout=subprocess.DEVNULL, **popen
    )


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("study")
    config = write_study(folder, TINY)
    out = folder / "out"
    argv = ["study", str(config), "--out", str(out), "--workers", "2", "--no-progress"]
    assert main(argv) == 0
    return out


def test_every_run_is_a_run_folder(tiny, capsys):
    state = json.loads((tiny / "study.json").read_text())
    assert sorted(state["runs"]) == [
        "direct/seed-0",
        "gp/seed-0",
        "gp/seed-1",
        "neat/seed-0",
        "neat/seed-1",
    ]
    assert {r["status"] for r in state["runs"].values()} == {"done"}
    assert state["sessions"][0]["workers"] == 2
    capsys.readouterr()
    assert main(["replay", str(tiny / "runs" / "gp" / "seed-1")]) == 0
    match = re.search(r"fitness (\S+) over .*; logged (\S+)", capsys.readouterr().out)
    assert match and match[1] == match[2]


def test_tables_come_from_the_runs(tiny):
    report = tiny / "report"
    runs = rows(report / "runs.csv")
    assert len(runs) == 5
    for run in runs:
        best = json.loads(
            (tiny / "runs" / run["setting"] / f"seed-{run['seed']}" / "best.json").read_text()
        )
        assert float(run["final_best"]) == best["fitness"]
    settings = {r["setting"]: r for r in rows(report / "results.csv")}
    assert list(settings) == ["gp", "neat", "direct"]
    assert settings["gp"]["runs"] == "2" and settings["direct"]["runs"] == "1"
    gp = [r for r in runs if r["setting"] == "gp"]
    assert float(settings["gp"]["mean_final_best"]) == pytest.approx(
        sum(float(r["final_best"]) for r in gp) / 2
    )
    assert int(settings["direct"]["mean_env_steps"].split(".")[0]) >= 3000
    for run in runs:  # the milestone and the equal-budget column, from the run's own curve
        curve = rows(tiny / "runs" / run["setting"] / f"seed-{run['seed']}" / "metrics.csv")
        within = [r for r in curve if int(r["env_steps"]) <= 2000]
        assert float(run["best_at_2000_steps"]) == float(within[-1]["best_so_far"])
        reached = [r for r in curve if float(r["best_so_far"]) >= 0.5]
        expected = reached[0]["env_steps"] if reached else ""
        assert run["env_steps_reaching_0.5"] == expected
    md = (report / "results.md").read_text()
    assert "| HyperGP | 2 |" in md and "(20)" in md and "## Resolution" in md
    assert "runs reaching 0.5" in md and "mean best at 2 k env steps" in md


def test_transfer_reproduces_the_trained_fitness(tiny):
    transfer = rows(tiny / "report" / "transfer.csv")
    trained = [r for r in transfer if r["grid"] == "3x5" and r["scaling"] == "none"]
    assert len(trained) == 4
    for r in trained:  # the training grid: bit for bit the logged fitness
        assert r["fitness"] == r["trained_fitness"]
    finer = [r for r in transfer if r["grid"] == "5x9" and r["setting"] == "gp"]
    assert {r["inputs"] for r in finer} == {"45"} and len(finer) == 4  # 2 runs × 2 scalings
    for seed in ("0", "1"):
        sizes = {r["genotype_size"] for r in transfer if r["setting"] == "gp" and r["seed"] == seed}
        assert len(sizes) == 1  # the genotype is unchanged
    direct = [r for r in transfer if r["setting"] == "direct"]
    assert [r["genotype_size"] for r in direct] == ["225", "495"] and direct[1]["fitness"] == ""


def test_figures(tiny):
    figures = tiny / "report" / "figures"
    for name in (
        "convergence-gp",
        "convergence-env-steps",
        "population-neat",
        "network-gp",
        "network-gp-formulas",
        "network-neat-cppn",
        "trajectory-gp",
        "transfer",
    ):
        assert (figures / f"{name}.png").stat().st_size > 5_000, name
    # every pair the page compares (all three, no compare: list) on the env-step axis, linked
    md = (tiny / "report" / "results.md").read_text()
    for a, b in (("gp", "neat"), ("gp", "direct"), ("neat", "direct")):
        assert (figures / f"compare-{a}-{b}.png").stat().st_size > 5_000, (a, b)
        assert f"(figures/compare-{a}-{b}.png)" in md


#: the road loop's corners (its centre line without the rounding), clockwise from the top left
ROAD_LOOP = [[60, 60], [580, 60], [580, 420], [400, 420], [320, 300], [240, 420], [60, 420]]


def test_behaviour_is_measured_for_every_run_and_summarised(tiny, tmp_path):
    """``behaviour`` is not part of the identity: the tiny study's runs get its table on a
    report-only rewrite. Every run's best controller is replayed (its trained fitness is the
    logged one, bit for bit) and driven from each start pose; the page's medians and means are
    behaviour.csv's; each setting, and the scripted driver, gets a picture."""
    from vivae_gym.scenario import SCENARIOS

    svg = SCENARIOS["road"].read_text(encoding="utf-8")
    poses = [(400, 60, 90), (580, 240, 180), (150, 420, -90)]  # on the straights, clockwise
    robots = "".join(
        f'    <rect id="pose-{i}" inkscape:label="Robot" x="{x - 6}" y="{y - 6}" width="12" '
        f'height="12" transform="rotate({h} {x} {y})" />\n'
        for i, (x, y, h) in enumerate(poses, start=1)
    )
    (tmp_path / "road-starts.svg").write_text(
        svg.replace("  </g>\n</svg>", robots + "  </g>\n</svg>")
    )
    behaviour = {
        "scenario": str(tmp_path / "road-starts.svg"),
        "centre_line": ROAD_LOOP,
        "starts": [1, 2, 3],
        "pictures": [0, 2],
    }
    config = write_study(tmp_path, {**TINY, "behaviour": behaviour})
    report = tmp_path / "report"
    argv = ["study", str(config), "--out", str(tiny), "--report-only", "--report", str(report)]
    assert main(argv) == 0
    measured = rows(report / "behaviour.csv")
    assert [(r["setting"], r["seed"]) for r in measured] == [
        ("scripted-driver", ""),
        ("gp", "0"),
        ("gp", "1"),
        ("neat", "0"),
        ("neat", "1"),
        ("direct", "0"),
    ]
    for r in measured[1:]:
        best = json.loads(
            (tiny / "runs" / r["setting"] / f"seed-{r['seed']}" / "best.json").read_text()
        )
        assert float(r["trained_fitness"]) == float(r["logged_fitness"]) == best["fitness"]
        starts = [float(r[f"fitness_from_{i}"]) for i in (1, 2, 3)]
        assert float(r["starts_fitness_mean"]) == pytest.approx(statistics.mean(starts))
        assert float(r["starts_fitness_min"]) == min(starts)
        assert int(r["starts_reaching_target"]) == sum(f >= 0.83 for f in starts)
        assert 0 <= float(r["trained_on_road"]) <= 1 and 0 <= float(r["starts_on_road"]) <= 1
        # 150 steps at under 0.84 px a step: at most 126 px round the loop, either way
        assert abs(float(r["trained_progress_px"])) <= 126
        length = sum(map(math.dist, ROAD_LOOP, ROAD_LOOP[1:] + ROAD_LOOP[:1]))
        assert float(r["trained_laps"]) == pytest.approx(float(r["trained_progress_px"]) / length)
    driver = measured[0]  # 1000 steps along the loop (from start 0 it stops at the top block)
    assert float(driver["starts_laps"]) > 0.25 and float(driver["starts_fitness_min"]) > 0.75
    md = (report / "results.md").read_text()
    section = md[md.index("## Behaviour") : md.index("## Statistics")]
    table = [line for line in section.splitlines() if line.startswith("| ")]
    assert len(table) == 1 + 1 + 3  # the header, the driver and the three settings
    gp = [r for r in measured if r["setting"] == "gp"]
    laps = [float(r["starts_laps"]) for r in gp]
    mean_fitness = [float(r["starts_fitness_mean"]) for r in gp]
    assert table[2].startswith("| HyperGP | 2 | ")
    assert (
        f"| {statistics.median(mean_fitness):.3f} ({statistics.mean(mean_fitness):.3f}) |"
        in table[2]
    )
    assert f"| {statistics.median(laps):.2f} ({statistics.mean(laps):.2f}) |" in table[2]
    assert "from the 3 starts: starts ≥ 0.83" in table[0]
    for name in ("scripted-driver", "gp", "neat", "direct"):
        assert (report / "figures" / f"behaviour-{name}.png").stat().st_size > 20_000, name
    assert not (tiny / "report" / "behaviour.csv").exists()  # other studies do not pay for it
    # measured on every core above (two here); one after another, the same rows, bit for bit
    serial = tmp_path / "serial"
    argv = [*argv[:-1], str(serial), "--workers", "1"]
    assert main(argv) == 0
    for name in ("behaviour.csv", "transfer.csv"):
        assert (serial / name).read_bytes() == (report / name).read_bytes(), name


#: comparisons.csv's measures of the tiny study: their runs.csv column and never-value
TINY_MEASURES = {
    "generation_to_0.83": ("generation_reaching_target", math.inf),
    "env_steps_to_0.83": ("env_steps_reaching_target", math.inf),
    "generation_to_0.5": ("generation_reaching_0.5", math.inf),
    "env_steps_to_0.5": ("env_steps_reaching_0.5", math.inf),
    "best_at_2000_steps": ("best_at_2000_steps", -math.inf),
}


def test_comparisons_come_from_the_runs(tiny):
    """Without ``compare`` every pair is tested on every level and at the equal budget; each
    row's counts, medians and U are those of runs.csv, a never-run ranking last."""
    report = tiny / "report"
    runs = rows(report / "runs.csv")
    compared = rows(report / "comparisons.csv")
    pairs = list(dict.fromkeys((r["setting_a"], r["setting_b"]) for r in compared))
    assert pairs == [("gp", "neat"), ("gp", "direct"), ("neat", "direct")]
    assert [r["measure"] for r in compared if r["setting_b"] == "neat"] == list(TINY_MEASURES)
    for r in compared:
        column, never = TINY_MEASURES[r["measure"]]
        a, b = (
            [never if x[column] == "" else float(x[column]) for x in runs if x["setting"] == s]
            for s in (r["setting_a"], r["setting_b"])
        )
        assert (int(r["n_a"]), int(r["n_b"])) == (len(a), len(b))
        assert int(r["never_a"]) == sum(math.isinf(x) for x in a)
        assert float(r["median_a"]) == statistics.median(a)
        assert float(r["median_b"]) == statistics.median(b)
        assert float(r["u"]) == sum((x > y) + (x == y) / 2 for x in a for y in b)
        assert 0 < float(r["p"]) <= 1 and r["p_method"] == "exact"
        low, high = float(r["ci_low"]), float(r["ci_high"])
        assert low <= high
        if math.isinf(statistics.median(a)) and math.isinf(statistics.median(b)):
            assert float(r["median_difference"]) == 0.0  # never and never do not differ
    md = (report / "results.md").read_text()
    section = md[md.index("## Comparisons") : md.index("## Resolution")]
    table = [line for line in section.splitlines() if line.startswith("| ") and "---" not in line]
    assert len(table) == 1 + len(compared)  # the header and a row per comparison
    sentences = [line for line in section.splitlines() if line.startswith("    * ")]
    assert len(sentences) == len(compared)
    for line in sentences:
        assert "differs (p" in line or "no difference detected with n = " in line, line
    assert "* **HyperGP** (a) against **neat** (b):" in section


def test_report_only_compares_the_pairs_the_study_file_names(tiny, tmp_path):
    """``compare`` (and the milestones) are not part of the study's identity: a study file
    naming other pairs and a level no run reaches rewrites the report of the same runs; a pair
    compared again gives the same bytes (seeded), and never against never is no difference."""
    data = {**TINY, "compare": [["gp", "neat"]], "milestones": [0.5, 0.999]}
    config = write_study(tmp_path, data)
    report = tmp_path / "report"
    argv = ["study", str(config), "--out", str(tiny), "--report-only", "--report", str(report)]
    assert main(argv) == 0
    mine = (report / "comparisons.csv").read_text().splitlines()
    every = (tiny / "report" / "comparisons.csv").read_text().splitlines()
    assert [line for line in mine if "0.999" not in line] == every[: 1 + len(TINY_MEASURES)]
    never = [r for r in rows(report / "comparisons.csv") if r["measure"].endswith("_to_0.999")]
    assert [r["measure"] for r in never] == ["generation_to_0.999", "env_steps_to_0.999"]
    for r in never:  # no run reaches 0.999: every run is never, and they all tie
        assert r["never_a"] == r["n_a"] == "2" and r["median_a"] == r["median_b"] == "inf"
        assert float(r["p"]) == 1.0 and float(r["u"]) == 2.0
        assert float(r["median_difference"]) == float(r["ci_low"]) == float(r["ci_high"]) == 0
    md = (report / "results.md").read_text()
    section = md[md.index("## Comparisons") : md.index("## Resolution")]
    assert "**HyperGP** (a) against **neat** (b)" in section and "direct" not in section
    assert (
        "| HyperGP | neat | generations to 0.999 | 2, 2 | never | never | 2 | 1 |  | 0 [0, 0] "
        "| 0.50 [0.50, 0.50] |" in (section)
    )


def test_the_primary_endpoint_is_tested_within_its_family(tiny, tmp_path):
    """``primary`` and ``family`` are not part of the identity: a report-only rewrite tests the
    primary endpoint on the family's pairs with Holm's correction over them alone, marks the
    rest exploratory, says the endpoint was declared after the runs (study.json's first
    session had none), and draws the statistics figures; the IQMs are aggregates.csv's."""
    data = {
        **TINY,
        "primary": {"measure": "env_steps", "level": 0.5},
        "family": [["gp", "neat"], ["neat", "direct"]],
        "transfer": None,  # not what this test reads: the report is quicker without it
    }
    report = tmp_path / "report"
    config = write_study(tmp_path, data)
    argv = ["study", str(config), "--out", str(tiny), "--report-only", "--report", str(report)]
    assert main(argv) == 0
    compared = rows(report / "comparisons.csv")
    primary = [r for r in compared if r["role"] == "primary"]
    assert [(r["setting_a"], r["setting_b"], r["measure"]) for r in primary] == [
        ("gp", "neat", "env_steps_to_0.5"),
        ("neat", "direct", "env_steps_to_0.5"),
    ]
    from hyper_trainers.study.statistics import holm

    assert [float(r["p_holm"]) for r in primary] == pytest.approx(
        holm([float(r["p"]) for r in primary])
    )
    assert all(r["p_holm"] == "" for r in compared if r["role"] == "exploratory")
    assert [float(r["p_holm_all"]) for r in compared] == pytest.approx(
        holm([float(r["p"]) for r in compared])
    )
    for r in compared:
        assert 0 <= float(r["p_improvement_low"]) <= float(r["p_improvement"])
        assert float(r["p_improvement"]) <= float(r["p_improvement_high"]) <= 1
    md = (report / "results.md").read_text()
    section = md[md.index("## Statistics") : md.index("## Comparisons")]
    assert "Primary endpoint: **env steps to 0.5**, **not** recorded before the runs" in section
    assert "2 pair(s), 2 test(s)" in section and "survive.**" in section
    gp = {r["measure"]: r for r in rows(report / "aggregates.csv") if r["setting"] == "gp"}
    runs = [r for r in rows(report / "runs.csv") if r["setting"] == "gp"]
    finals = [float(r["final_best"]) for r in runs]
    assert float(gp["final_best"]["iqm"]) == pytest.approx(statistics.mean(finals))  # 2 runs
    for name in ("iqm-env-steps", "profiles", "improvement"):
        assert (report / "figures" / f"{name}.png").stat().st_size > 5_000, name
        assert f"(figures/{name}.png)" in md
    state = json.loads((tiny / "study.json").read_text())
    assert state["registered"] == {"primary": None, "family": None}


def test_rerun_skips_finished_runs(tiny, capsys):
    stamps = {p: p.stat().st_mtime_ns for p in (tiny / "runs").glob("*/*/metrics.csv")}
    config = tiny.parent / "study.yaml"
    assert main(["study", str(config), "--out", str(tiny), "--no-progress"]) == 0
    assert "(5 finished before)" in capsys.readouterr().err
    assert stamps == {p: p.stat().st_mtime_ns for p in stamps}


def test_a_changed_setting_is_refused_while_its_runs_exist(tiny, tmp_path, capsys):
    saved = (tiny / "study.json").read_bytes()
    other = {**TINY, "settings": [{**TINY["settings"][0], "generations": 5}]}
    other.pop("transfer")
    config = write_study(tmp_path, other)
    assert main(["study", str(config), "--out", str(tiny), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "setting 'gp': its runs' config changed" in err and str(tiny / "runs" / "gp") in err
    assert len(err.strip().splitlines()) == 1
    assert (tiny / "study.json").read_bytes() == saved  # nothing written


def test_a_folder_a_study_has_no_record_of_is_refused(tiny, tmp_path, capsys):
    grown = copy.deepcopy(TINY)
    grown["settings"].append({**TINY["settings"][2], "name": "ghost"})
    copied = tmp_path / "out"
    shutil.copytree(tiny, copied)
    (copied / "runs" / "ghost" / "seed-0").mkdir(parents=True)  # whose runs are these?
    config = write_study(tmp_path, grown)
    assert main(["study", str(config), "--out", str(copied), "--no-progress"]) == 2
    assert "setting 'ghost': the study folder has no record of it" in capsys.readouterr().err


@pytest.mark.parametrize("report_only", [True, False])
def test_a_finished_run_folder_of_another_run_is_refused(tiny, tmp_path, capsys, report_only):
    """gp's seed 1 replaced by neat's finished run: not counted as gp's (runs.csv said it was
    a hypergp run), neither by the report nor by the study."""
    copied = tmp_path / "out"
    shutil.copytree(tiny, copied)
    shutil.rmtree(copied / "runs" / "gp" / "seed-1")
    shutil.copytree(copied / "runs" / "neat" / "seed-1", copied / "runs" / "gp" / "seed-1")
    saved = (copied / "study.json").read_bytes()
    argv = ["study", str(tiny.parent / "study.yaml"), "--out", str(copied), "--no-progress"]
    assert main([*argv, "--report-only"] if report_only else argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    folder = copied / "runs" / "gp" / "seed-1"
    assert f"run gp/seed-1: '{folder}' holds a finished hyperneat run" in err[0]
    assert "setting 'gp' defines for seed 1: algorithm.name is \"hyperneat\" there, " in err[0]
    assert '"hypergp" in the setting' in err[0]
    assert (copied / "study.json").read_bytes() == saved  # nothing written


def test_an_edited_run_folder_is_refused_finished_or_to_resume(tiny, tmp_path, capsys):
    copied = tmp_path / "out"
    shutil.copytree(tiny, copied)
    path = copied / "runs" / "gp" / "seed-0" / "config.json"
    saved = json.loads(path.read_text())
    assert saved["config"]["algorithm"]["tournament_size"] == 3
    saved["config"]["algorithm"]["tournament_size"] = 5
    path.write_text(json.dumps(saved))
    argv = ["study", str(tiny.parent / "study.yaml"), "--out", str(copied), "--no-progress"]
    assert main([*argv, "--report-only"]) == 2
    err = capsys.readouterr().err
    assert "holds a finished hypergp run, not the run setting 'gp' defines for seed 0" in err
    assert "algorithm.tournament_size is 5 there, 3 in the setting;" in err
    state = json.loads((copied / "study.json").read_text())
    del state["runs"]["gp/seed-0"]  # unfinished: the study would resume the edited run
    (copied / "study.json").write_text(json.dumps(state))
    assert main(argv) == 2
    assert "holds a stopped hypergp run" in capsys.readouterr().err
    path.unlink()  # a finished run without its config: named, not counted
    shutil.copy(tiny / "study.json", copied / "study.json")
    assert main([*argv, "--report-only"]) == 2
    assert f"run gp/seed-0 finished before, but '{path}' does not exist" in capsys.readouterr().err


def test_a_finished_run_whose_folder_is_gone_runs_again(tiny, tmp_path, capsys):
    copied = tmp_path / "out"
    shutil.copytree(tiny, copied)
    shutil.rmtree(copied / "runs" / "neat" / "seed-0")
    argv = ["study", str(tiny.parent / "study.yaml"), "--out", str(copied), "--no-progress"]
    assert main([*argv, "--report-only"]) == 2
    err = capsys.readouterr().err
    assert "1 finished run(s) no longer have a folder (e.g. neat/seed-0)" in err
    assert "1 run(s) not finished (e.g. neat/seed-0)" in err
    assert main(argv) == 0
    assert "(4 finished before)" in capsys.readouterr().err
    assert outcomes(copied)["runs/neat/seed-0"] == outcomes(tiny)["runs/neat/seed-0"]


def test_a_study_grows_without_rerunning_what_it_has(tiny, tmp_path, capsys):
    """New settings and more seeds run; the runs the study had are kept, untouched; a label
    or the compared pairs never mattered."""
    grown = copy.deepcopy(TINY)
    grown["settings"][1]["seeds"] = 3  # neat: 2 → 3 seeds
    grown["settings"][0]["label"] = "HyperGP, renamed"
    grown["settings"].append({**TINY["settings"][2], "name": "direct2", "env_steps": 2000})
    copied = tmp_path / "out"
    shutil.copytree(tiny, copied)
    stamps = {p: p.stat().st_mtime_ns for p in (copied / "runs").glob("*/*/metrics.csv")}
    config = write_study(tmp_path, grown)
    assert main(["study", str(config), "--out", str(copied), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "'neat': seeds 2 → 3; new setting 'direct2'" in err and "(5 finished before)" in err
    assert stamps == {p: p.stat().st_mtime_ns for p in stamps}
    state = json.loads((copied / "study.json").read_text())
    assert sorted(state["runs"]) == [
        "direct/seed-0", "direct2/seed-0", "gp/seed-0", "gp/seed-1",
        "neat/seed-0", "neat/seed-1", "neat/seed-2",
    ]  # fmt: skip
    assert state["study"]["settings"][3]["name"] == "direct2"
    assert outcomes(copied)["runs/neat/seed-1"] == outcomes(tiny)["runs/neat/seed-1"]
    results = rows(copied / "report" / "results.csv")
    assert [r["setting"] for r in results] == ["gp", "neat", "direct", "direct2"]
    assert main(["study", str(config), "--out", str(copied), "--no-progress"]) == 0
    assert "(7 finished before)" in capsys.readouterr().err  # the same file again: no change


@pytest.mark.slow
def test_killed_study_resumes_to_the_same_result(tiny, tmp_path):
    """SIGKILL the whole study (one worker) once some runs are done and another has
    checkpointed; the rerun (two workers) ends with exactly the uninterrupted runs."""
    out = tmp_path / "killed"
    config = tiny.parent / "study.yaml"
    proc = study_process(config, out, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            state = out / "study.json"
            done = json.loads(state.read_text())["runs"] if state.exists() else {}
            started = list((out / "runs").glob("*/*/checkpoint.json"))
            if len(done) >= 1 and len(started) > len(done):
                break
            time.sleep(0.01)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    killed = json.loads((out / "study.json").read_text())
    finished = killed["runs"]
    assert 1 <= len(finished) < 5, "the kill should land mid-study"
    # the killed session is on record, its wall time at least its finished runs' (one worker)
    (session,) = killed["sessions"]
    assert session["runs"] == 5 and session["workers"] == 1
    assert session["wall_time_s"] >= sum(r["wall_time_s"] for r in finished.values())
    argv = ["study", str(config), "--out", str(out), "--workers", "2", "--no-progress"]
    assert main(argv) == 0
    assert outcomes(out) == outcomes(tiny)
    assert (out / "report" / "results.csv").read_text() != ""
    sessions = json.loads((out / "study.json").read_text())["sessions"]
    assert len(sessions) == 2 and sessions[1]["runs"] == 5 - len(finished)
    core_hours = (
        sum(r["wall_time_s"] for r in json.loads((out / "study.json").read_text())["runs"].values())
        / 3600
    )
    cost = (out / "report" / "results.md").read_text().split("## Cost")[1]
    assert "over 2 session(s)" in cost and f"add up to {core_hours:.1f} core-hours" in cost


def test_a_partial_report_beside_a_running_study(tiny, tmp_path, capsys):
    """The settings whose runs have all finished, while the study holds its folder; the pairs
    and the transfer experiment that need a missing setting are left out."""
    copied = tmp_path / "out"
    shutil.copytree(tiny, copied)
    state = json.loads((copied / "study.json").read_text())
    del state["runs"]["neat/seed-1"]  # as if still running
    (copied / "study.json").write_text(json.dumps(state))
    config = tiny.parent / "study.yaml"
    argv = ["study", str(config), "--out", str(copied), "--report-only"]
    assert main(argv) == 2
    assert "1 run(s) not finished (e.g. neat/seed-1)" in capsys.readouterr().err
    assert main([*argv[:-1], "--partial"]) == 2
    assert "--partial needs --report-only" in capsys.readouterr().err
    with claim_folder(copied, "study folder"):  # the running study
        assert main([*argv, "--partial"]) == 0
    err = capsys.readouterr().err
    assert "a partial report: 2 of 3 settings (1 run(s) to go in neat)" in err
    report = copied / "report-partial"
    assert [r["setting"] for r in rows(report / "results.csv")] == ["gp", "direct"]
    assert {(r["setting_a"], r["setting_b"]) for r in rows(report / "comparisons.csv")} == {
        ("gp", "direct")
    }
    assert not (report / "transfer.csv").exists()  # it needs neat's runs
    md = (report / "results.md").read_text()
    assert "**A partial report**: 1 run(s) had not finished, so it leaves out neat." in md
    assert not (copied / "report" / "results.md").read_text() == md


def test_sigterm_stops_the_study_and_no_queued_run_starts(tiny, tmp_path):
    """The pool has already handed its worker the next jobs when SIGTERM comes; they must not
    start (one did, and ran to its end, while the study said it had stopped)."""
    out = tmp_path / "stopped"
    proc = study_process(tiny.parent / "study.yaml", out, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not list((out / "runs").glob("*/*/checkpoint.json")) and time.monotonic() < deadline:
        time.sleep(0.01)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "terminated (SIGTERM)" in err
    assert len(list((out / "logs").glob("*.log"))) == 1  # only the run that was running
    assert len(list((out / "runs").glob("*/*"))) == 1


def test_a_worker_starts_no_job_after_an_interrupted_one(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "_stopped_with", None)
    study = StudySpec.from_dict(TINY)
    first, second = plan(study, tmp_path)[:2]
    started = []

    def train(job, resume):
        started.append(job.key)
        return 143  # as train_job returns for a run SIGTERM stopped

    key, status, seconds = runner._run_pool_job(first, train)
    assert (key, status) == (first.key, 143) and seconds >= 0
    assert runner._run_pool_job(second, train) == (second.key, 143, 0.0)
    assert started == [first.key] and not Path(second.log).exists()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"colour": "red"}, "unknown key 'colour'"),
        ({"settings": [{"name": "a", "algorithm": {"name": "gp"}, "generations": 2}]}, "unknown"),
        ({"settings": [{"name": "a b", "algorithm": {"name": "cmaes"}, "generations": 2}]}, "a b"),
        ({"settings": [{"name": "a", "algorithm": {"name": "cmaes"}}]}, "exactly one budget"),
        (
            {"settings": [{"name": "a", "algorithm": {"name": "ppo"}, "generations": 2}]},
            "budget is env_steps",
        ),
        ({"settings": [TINY["settings"][0], TINY["settings"][0]]}, "used twice"),
        ({"transfer": {"settings": ["nope"]}}, "no setting named 'nope'"),
        (
            {
                "settings": [
                    {"name": "a", "algorithm": {"name": "cmaes", "sigma": 1}, "generations": 2}
                ]
            },
            "setting 'a': unknown key 'algorithm.sigma'",
        ),
    ],
)
def test_bad_study_input(tmp_path, capsys, change, message):
    data = {**TINY, **change}
    if "settings" in change and "transfer" not in change:
        data.pop("transfer")
    out = tmp_path / "out"
    assert main(["study", str(write_study(tmp_path, data)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert not out.exists()


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--workers", "100000"], "--workers 100000 is above the limit of 1024"),
        (["--report-only", "--ray"], "--ray is unused by --report-only, which trains nothing"),
    ],
)
def test_study_flags_that_would_be_ignored_are_refused(tmp_path, capsys, flags, message):
    out = tmp_path / "out"
    assert main(["study", "paper", *flags, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()


def test_workers_must_be_positive(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["study", "paper", "--workers", "0", "--out", str(out)]) == 2
    assert "--workers must be at least 1, got 0" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("workers", [[], ["--workers", "2"]])
def test_a_bad_core_count_in_the_environment_is_one_line(tmp_path, capsys, monkeypatch, workers):
    monkeypatch.setenv("HYPER_TRAIN_CORES", "two")
    out = tmp_path / "out"
    assert main(["study", "paper", *workers, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["hyper-train: error: HYPER_TRAIN_CORES must be a positive integer, got 'two'"]
    assert not out.exists()


def test_missing_study_file(tmp_path, capsys):
    assert main(["study", str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "no study file" in err and "paper" in err


def test_quick_and_identity():
    road = load_study("road")
    quick = road.quickened()
    assert quick.name == "road-quick" and quick.seeds == 3
    hyperneat = quick.setting("hyperneat")
    assert hyperneat.generations == 30 and quick.seeds_of(hyperneat) == 3
    assert quick.seeds_of(quick.setting("hyperneat-7x15")) == 2
    assert quick.setting("cmaes").env_steps == 950_000
    relabelled = StudySpec.from_dict({**road.to_dict(), "description": "other", "target": 0.9})
    assert relabelled.identity() == road.identity()  # report-only changes keep the runs
    assert quick.identity() != road.identity()
    paper = load_study("paper")
    assert paper.identity() != road.identity()  # the same settings on another task


def test_ppo_setting_needs_env_steps():
    with pytest.raises(ConfigError, match="budget is env_steps"):
        StudySpec.from_dict(
            {
                "name": "x",
                "settings": [{"name": "p", "algorithm": {"name": "ppo"}, "generations": 3}],
            }
        )


@pytest.mark.slow
def test_quick_paper_study(tmp_path):
    """The bundled paper study's --quick variant, end to end (about 4 minutes on 2 cores)."""
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "quick"
    assert main(["study", "paper", "--quick", "--out", str(out), "--no-progress"]) == 0
    settings = rows(out / "report" / "results.csv")
    assert [s["setting"] for s in settings] == [s.name for s in load_study("paper").settings]
    md = (out / "report" / "results.md").read_text()
    assert "| HyperNEAT (Table 1) | 2 |" in md and "11 × 21 (231 inputs)" in md
    assert (out / "report" / "figures" / "trajectory-hypergp-mutation.png").exists()
    run = json.loads((out / "runs" / "hypergp-mutation" / "seed-0" / "config.json").read_text())
    assert run["config"]["env"]["kwargs"] == {
        "scenario": "paper",
        "fitness_scale": "road_speed",
        "max_episode_steps": 2000,
    }
    species = md[md.index("Species kept by the NEAT-based settings") :]
    dynamic = next(line for line in species.splitlines() if "dynamic threshold" in line)
    assert dynamic.split("|")[4].strip() != "fixed"  # its δ_t moved
    behaviour = rows(out / "report" / "behaviour.csv")  # every run's best, and the driver
    assert len(behaviour) == 1 + len(json.loads((out / "study.json").read_text())["runs"])
    assert {r["setting"] for r in behaviour} == {
        "scripted-driver",
        *(s["setting"] for s in settings),
    }
    four = json.loads((out / "runs" / "hyperneat-4starts" / "seed-0" / "config.json").read_text())
    assert four["config"]["env"]["episodes"] == 4
    assert four["config"]["env"]["kwargs"]["start"] == [11, 12, 13, 14]
    assert "## Behaviour" in md and "| scripted route driver (reference) | 1 |" in md


CARTPOLE = {
    "name": "cartpole",
    "env": "CartPole-v1",
    "seeds": 1,
    "settings": [{"name": "cma", "algorithm": {"name": "cmaes", "pop_size": 6}, "generations": 2}],
}


def test_any_gymnasium_env(tmp_path):
    out = tmp_path / "out"
    config = write_study(tmp_path, CARTPOLE)
    assert main(["study", str(config), "--out", str(out), "--no-progress"]) == 0
    figures = out / "report" / "figures"
    assert (figures / "network-cma.png").exists() and (figures / "convergence-cma.png").exists()
    assert not (figures / "trajectory-cma.png").exists()  # no track to draw on
    assert rows(out / "report" / "results.csv")[0]["runs"] == "1"


def test_transfer_needs_an_env_with_sensor_grids(tmp_path, capsys):
    data = {**CARTPOLE, "transfer": {"settings": ["cma"], "grids": [[5, 9]]}}
    out = tmp_path / "out"
    assert main(["study", str(write_study(tmp_path, data)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "setting 'cma' at sensor grid [5, 9]" in err and err.count("\n") == 1, err
    assert not out.exists()


def _workers_of(pid: int) -> list[int]:
    """The pool's worker processes: children running spawn_main, not the resource tracker."""
    children = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        children += [int(c) for c in (task / "children").read_text().split()]
    workers = []
    for child in children:
        try:
            cmdline = Path(f"/proc/{child}/cmdline").read_bytes()
        except FileNotFoundError:
            continue
        if b"spawn_main" in cmdline and b"resource_tracker" not in cmdline:
            workers.append(child)
    return workers


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_a_killed_worker_is_replaced(tiny, tmp_path):
    """SIGKILL one worker mid-run: the study rebuilds its pool, the run continues from its
    checkpoint, and the study ends with exactly the uninterrupted runs."""
    out = tmp_path / "worker"
    proc = study_process(tiny.parent / "study.yaml", out, stderr=subprocess.PIPE, text=True)
    killed = False
    deadline = time.monotonic() + 120
    while not killed and time.monotonic() < deadline and proc.poll() is None:
        if list((out / "runs").glob("*/*/checkpoint.json")):
            for worker in _workers_of(proc.pid):
                os.kill(worker, signal.SIGKILL)
                killed = True
        time.sleep(0.01)
    _, err = proc.communicate(timeout=300)
    assert killed and proc.returncode == 0, err
    assert "a worker process died; restarting the pool (1/3)" in err
    assert outcomes(out) == outcomes(tiny)


def test_ppo_without_stable_baselines3_fails_up_front(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import raises ImportError
    ppo = {"name": "p", "algorithm": {"name": "ppo"}, "env_steps": 1000}
    data = {**CARTPOLE, "settings": [*CARTPOLE["settings"], ppo]}
    out = tmp_path / "out"
    assert main(["study", str(write_study(tmp_path, data)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "setting 'p': --algo ppo needs stable-baselines3" in err and err.count("\n") == 1
    assert not out.exists()


def test_study_env_kwargs_reach_every_run_and_a_setting_wins():
    data = {
        **TINY,
        "env_kwargs": {"scenario": "paper", "fitness_scale": "road_speed"},
        "settings": [
            {**TINY["settings"][0], "env_kwargs": {"scenario": "oval"}},
            TINY["settings"][1],
        ],
    }
    data.pop("transfer")
    study = StudySpec.from_dict(data)
    gp, neat = (run_data(study, s, 0, Path("x"))["env"]["kwargs"] for s in study.settings)
    assert gp["scenario"] == "oval" and neat["scenario"] == "paper"
    assert gp["fitness_scale"] == neat["fitness_scale"] == "road_speed"
    without = StudySpec.from_dict({**data, "env_kwargs": {}})
    assert without.identity() != study.identity()  # the runs depend on them


def test_bundled_studies_paper_and_road():
    assert {"paper", "road"} <= set(bundled_studies())
    road, paper = load_study("road"), load_study("paper")
    assert road.env_kwargs == {} and road.name == "road"
    assert paper.env_kwargs["scenario"] == "paper"
    assert {s.name for s in road.settings} <= {s.name for s in paper.settings}
    dynamic = paper.setting("hyperneat-dynamic").algorithm
    assert dynamic["name"] == "hyperneat" and dynamic["target_species"] >= 2


def _one_setting(**setting: Any) -> dict[str, Any]:
    base = {"name": "a", "algorithm": {"name": "cmaes", "pop_size": 6}, "generations": 2}
    return {"name": "s", "env": "CartPole-v1", "seeds": 2, "settings": [{**base, **setting}]}


@pytest.mark.parametrize(
    ("key", "value", "instead"),
    [
        ("seed", 5, "'seeds'"),
        ("out", "/elsewhere", "--out"),
        ("env.id", "CartPole-v1", "the study's 'env'"),
        ("env", None, "the study's 'env'"),
        ("env", {"id": "Pendulum-v1"}, "the study's 'env'"),
        ("env.kwargs.sensor_grid", [5, 9], "'env_kwargs'"),
        ("env.kwargs", {"sensor_grid": [5, 9]}, "'env_kwargs'"),
        ("algorithm.name", "neat", "the setting's 'algorithm'"),
        ("algorithm", {"name": "neat"}, "the setting's 'algorithm'"),
        ("algorithm.sigma0", 1.0, "the setting's 'algorithm'"),
        ("generations", 100, "the setting's 'generations'"),
        ("max_env_steps", 1000, "the setting's 'env_steps'"),
        ("target", 400.0, "the setting's 'generations' or 'env_steps'"),
        ("evaluator.name", "process", "--workers or --ray"),
        ("evaluator.workers", 8, "--workers or --ray"),
        ("evaluator.ray_address", "auto", "--workers or --ray"),
    ],
)
def test_set_refuses_keys_the_study_decides(tmp_path, capsys, key, value, instead):
    config = write_study(tmp_path, _one_setting(set={key: value}))
    out = tmp_path / "out"
    assert main(["study", str(config), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert f"setting 'a': set: '{key}'" in err[0] and "decided by the study" in err[0]
    assert instead in err[0]
    assert not out.exists()


def test_set_keeps_the_keys_a_setting_may_change():
    study = StudySpec.from_dict(
        _one_setting(set={"env.max_steps": 150, "substrate": {"hidden": 2}, "env.episodes": 2})
    )
    data = run_data(study, study.settings[0], 1, Path("x"))
    assert data["env"]["max_steps"] == 150 and data["substrate"] == {"hidden": 2}
    assert data["env"]["episodes"] == 2 and data["seed"] == 1


@pytest.mark.parametrize("key", ["a=b", "", "env..id", "seed x", 3])
def test_set_keys_must_be_dotted_config_keys(key):
    with pytest.raises(ConfigError, match="not a dotted config key"):
        StudySpec.from_dict(_one_setting(set={key: 1}))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"seeds": 1_000_000_000}, "seeds=1000000000 is above the limit of 10 000"),
        ({"settings": [{"seeds": 10**9}]}, "setting 'a': seeds=1000000000 is above the limit"),
        ({"settings": [{"generations": 10**30}]}, "generations=" + "1" + "0" * 30),
        ({"settings": [{"generations": None, "env_steps": 10**13}]}, "env_steps=10000000000000"),
        ({"quick": {"seeds": 10**6}}, "quick.seeds=1000000 is above the limit"),
        ({"workers": 10**6}, "workers=1000000 is above the limit of 1024"),
        ({"milestones": [0.5] * 1001}, "milestones has 1001 entries; the limit is 1000"),
        ({"settings": [{"seeds": 10_000, "name": f"s{i}"} for i in range(11)]}, "110 000 runs"),
    ],
)
def test_counts_are_bounded_before_anything_is_planned(tmp_path, capsys, change, message):
    data = _one_setting()
    if "settings" in change:
        base = data["settings"][0]
        change = {"settings": [{**base, **s} for s in change["settings"]]}
    data.update(change)
    config = tmp_path / "big.json"
    config.write_text(json.dumps(data))
    # refused from the counts, before anything in proportion to them exists (work, not seconds)
    tracemalloc.start()
    try:
        with pytest.raises(ConfigError) as error:
            load_study(str(config))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert message in str(error.value)
    assert peak < 4 * 2**20, peak
    out = tmp_path / "out"
    assert main(["study", str(config), "--out", str(out)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not out.exists()


def test_transfer_lists_are_bounded():
    data = {**_one_setting(), "transfer": {"settings": ["a"], "grids": [[3, 5]] * 1001}}
    with pytest.raises(ConfigError, match="transfer.grids has 1001 entries; the limit is 1000"):
        StudySpec.from_dict(data)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "the study file is empty; a study needs at least name, settings"),
        ("# nothing yet\n", "the study file is empty"),
        ("- name: a\n", "holds a mapping of study keys (name, settings, …), not a list"),
        ("3\n", "not int 3"),
        ("name: x\n", "the study has no 'settings'"),
        ("name: x\nsettings: {name: a}\n", "settings: expected a list"),
        ("name: x\nsettings: [3]\n", "settings[0]: expected a mapping"),
        ("name: x\nsettings: [{name: a}]\n", "setting 'a': no 'algorithm'"),
        ("name: x\nsettings: [{algorithm: {name: cmaes}}]\n", "settings[0]: no 'name'"),
        (
            "name: x\nsettings: [{name: a, algorithm: {name: cmaes}, generations: many}]\n",
            "setting 'a': generations: expected an integer, got 'many'",
        ),
        (
            "name: x\nsettings: [{name: a, algorithm: cmaes, generations: 3}]\n",
            "setting 'a': algorithm: expected a mapping",
        ),
        ("name: x\nseeds: ten\nsettings: []\n", "seeds: expected an integer, got 'ten'"),
        ("name: x\ncolour: red\nsettings: []\n", "unknown key 'colour'"),
        ("name: 2024-05-01\nsettings: []\n", "a study needs at least one setting"),
        ("name: x\nname: y\nsettings: []\n", "duplicate key 'name' (line 2; first given at line 1"),
    ],
)
def test_a_malformed_study_file_is_one_line_naming_the_file(tmp_path, capsys, text, message):
    path = tmp_path / "study.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["study", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and message in err[0], err
    assert "__init__" not in err[0]
    assert not out.exists()
