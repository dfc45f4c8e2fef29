"""``hyper-train study FILE --pilot``: random search from each initializer, and the levels it
reaches in fewer than 10 % of its runs, to write into the study file before the main runs."""

from __future__ import annotations

import csv

import yaml
from hyper_testing import requires_vivae

from hyper_trainers.cli import main
from hyper_trainers.study.pilot import pilot_markdown, rare_level

pytestmark = requires_vivae

STUDY = {
    "name": "p",
    "env_kwargs": {"max_episode_steps": 100},
    "settings": [{"name": "gp", "algorithm": {"name": "hypergp"}, "generations": 2}],
    "pilot": {
        "initializers": ["hypergp"],
        "seeds": 5,
        "env_steps": 100000,
        "quick": {"seeds": 2, "env_steps": 5000},
    },
}


def test_the_pilot_runs_random_search_and_prints_the_levels(tmp_path, capsys):
    config = tmp_path / "study.yaml"
    config.write_text(yaml.safe_dump(STUDY))
    out = tmp_path / "out"
    argv = ["study", str(config), "--pilot", "--quick", "--out", str(out), "--workers", "1"]
    assert main([*argv, "--no-progress"]) == 0
    printed = capsys.readouterr().out.splitlines()
    with (out / "pilot" / "pilot.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["setting"], r["seed"]) for r in rows] == [
        ("random-hypergp", "0"),
        ("random-hypergp", "1"),
    ]
    for r in rows:  # each run's best is its metrics.csv's last best so far, at the quick budget
        with (
            out / "pilot" / "runs" / r["setting"] / f"seed-{r['seed']}" / "metrics.csv"
        ).open() as f:
            last = list(csv.DictReader(f))[-1]
        assert float(r["best"]) == float(last["best_so_far"]) and int(r["env_steps"]) >= 5000
    level = rare_level([float(r["best"]) for r in rows], 0.1, 0.01)
    assert printed[-1] == f"target: {level:g}"
    assert all(float(r["best"]) < level for r in rows)  # fewer than 10 % of 2 runs: none
    section = "\n".join(pilot_markdown(out))  # the main report's "Pilot", from pilot.csv
    assert (
        "## Pilot" in section
        and f"| hypergp | 2 | {max(float(r['best']) for r in rows):.3f} |" in section
    )
    assert main([*argv, "--report-only"]) == 2  # --pilot runs the pilot; it writes no report
    assert "goes with neither --report-only" in capsys.readouterr().err
