"""Every benchmark runs end to end in its quick mode and prints its table, so that none can rot
(issue 31: ``evaluation_throughput.py`` failed on every case for weeks and nothing noticed).

What is checked is that the script works as documented (docs/benchmarks.md), not its timings:
the machine running the tests is shared and its numbers mean nothing. ``study_comparisons.py``
is tested by ``test_study_comparisons_script.py``.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "benchmarks"

#: script → (its quick mode's arguments, a line of its table); ``{out}`` is a fresh folder
QUICK = {
    "env_throughput.py": (["--quick", "--repeats", "1"], "CartPole-v1"),
    "eshyperneat_decode.py": (["--repeat", "1", "--generations", "1"], "MultiNEAT / ours"),
    "evaluation_throughput.py": (["--quick", "--case", "vivae-100"], "(c) / (a) speed-up"),
    "hypergp_paper.py": (["--seeds", "1", "--generations", "2", "--out", "{out}"], "crossover"),
    "hyperneat_paper.py": (["--seeds", "1", "--generations", "2", "--out", "{out}"], "generations"),
    "neat_vs_neat_python.py": (
        ["--seeds", "1", "--generations", "2", "--timing-seeds", "1", "--timing-generations", "1"]
        + ["--out", "{out}"],
        "neat-python",
    ),
    "paper_calibration.py": (["--quick", "--out", "{out}"], "calibration.md"),
    "scenario_parsing.py": (["--repeats", "1"], "paper-starts"),
}
#: script → lines its quick mode prints besides its table: the ceiling and neat-python's
#: ParallelEvaluator (issue 31), and the peers' table when the bench extra is installed
#: (without it, a notice line per peer)
ALSO = {
    "evaluation_throughput.py": ["ceiling: pure-Python loop", "(d)/(b) = "],
    "env_throughput.py": [
        "ViVAE / peer" if importlib.util.find_spec("envpool") else "EnvPool CartPole-v1",
        "ViVAE / peer" if importlib.util.find_spec("gymnax") else "gymnax CartPole-v1",
    ],
}


def test_every_benchmark_has_a_quick_mode_here():
    scripts = {p.name for p in BENCHMARKS.glob("*.py")} - {"study_comparisons.py"}
    assert scripts == set(QUICK)


@pytest.mark.slow
@pytest.mark.parametrize("script", sorted(QUICK))
def test_the_benchmark_runs_and_prints_its_table(script, tmp_path):
    if script == "eshyperneat_decode.py":
        pytest.importorskip("multineat")
    if script == "neat_vs_neat_python.py":
        pytest.importorskip("neat")
    args, line = QUICK[script]
    args = [a.replace("{out}", str(tmp_path / "out")) for a in args]
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, str(BENCHMARKS / script), *args],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=600,
    )
    output = done.stdout + done.stderr
    assert done.returncode == 0, output[-3000:]
    assert "Traceback" not in output, output[-3000:]
    for expected in [line, *ALSO.get(script, [])]:
        assert expected in output, output[-3000:]


@pytest.mark.slow
def test_the_progress_mode_prints_its_table(tmp_path):
    """``env_throughput.py --progress``: what ``info["progress"]`` costs (docs/benchmarks.md)."""
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy"}
    done = subprocess.run(
        [sys.executable, str(BENCHMARKS / "env_throughput.py"), "--progress", "--quick"]
        + ["--repeats", "1"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "with / without" in done.stdout and "vector env, N = 1000" in done.stdout


@pytest.mark.slow
def test_env_throughput_times_another_revision_beside_this_one(tmp_path):
    """``--against REV`` checks REV out beside this checkout, times both and removes it."""
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy"}
    command = [sys.executable, str(BENCHMARKS / "env_throughput.py"), "--quick", "--repeats", "1"]
    done = subprocess.run(
        [*command, "--against", "HEAD"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=600,
    )
    assert done.returncode == 0, (done.stdout + done.stderr)[-3000:]
    assert "this / HEAD" in done.stdout and "N = 100 " in done.stdout, done.stdout
    trees = subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "list"], capture_output=True, text=True
    ).stdout
    assert "vivae-against-" not in trees


RESULTS = BENCHMARKS / "results"


#: each shipped paper result → a run of it (setting folder, seed) and runs.csv's setting column
SHIPPED = {
    "hypergp_paper": ("mutation-only/seed1", "mutation only", 1),
    "hypergp_paper_offspring50": (
        "crossover-0.75-mutation-0.25/seed2",
        "crossover 0.75 / mutation 0.25",
        2,
    ),
    "hypergp_paper_offspring200": ("mutation-only/seed1", "mutation only", 1),
    "hyperneat_paper": ("seed3", "", 3),
    "hyperneat_paper_threshold3": ("seed4", "", 4),
}


@pytest.mark.parametrize("result", sorted(SHIPPED))
def test_a_shipped_result_replays_with_its_logged_fitness(result, capsys):
    # each run of the result's best.json is a run folder under runs/ (the benchmark's --export)
    from hyper_trainers import load_policy
    from hyper_trainers.cli import main

    best = json.loads((RESULTS / result / "best.json").read_text())
    with (RESULTS / result / "runs.csv").open(newline="") as handle:
        logged = {
            (r.get("setting", ""), int(r["seed"])): float(r["final_best"])
            for r in csv.DictReader(handle)
        }
    runs = best if isinstance(best, list) else [run for runs in best.values() for run in runs]
    assert len(list((RESULTS / result / "runs").glob("**/seed*"))) == len(runs)
    run, setting, seed = SHIPPED[result]
    folder = RESULTS / result / "runs" / run
    assert main(["replay", str(folder)]) == 0
    out = capsys.readouterr().out
    fitness = logged[setting, seed]
    assert f"logged {fitness!r}" in out, out
    replayed = float(out.split("fitness ")[1].split()[0])
    assert replayed == pytest.approx(fitness, abs=1e-9)
    assert load_policy(folder).fitness == fitness


@pytest.mark.slow
@pytest.mark.parametrize(
    ("script", "run"),
    [("hypergp_paper.py", "mutation-only/seed0"), ("hyperneat_paper.py", "seed0")],
)
def test_a_paper_benchmark_writes_run_folders_that_replay(script, run, tmp_path, capsys):
    from hyper_trainers.cli import main

    out = tmp_path / "out"
    args = ["--seeds", "1", "--generations", "2", "--out", str(out)]
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, str(BENCHMARKS / script), *args], capture_output=True, text=True, env=env
    )
    assert done.returncode == 0, done.stderr[-3000:]
    best = json.loads((out / "best.json").read_text())
    entry = best[0] if isinstance(best, list) else best["mutation only"][0]
    assert main(["replay", str(out / "runs" / run)]) == 0
    assert f"logged {entry['fitness']!r}" in capsys.readouterr().out
    assert "note" not in json.loads((out / "runs" / run / "best.json").read_text())
