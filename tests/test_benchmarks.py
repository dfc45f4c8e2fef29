"""Every benchmark runs end to end in its quick mode and prints its table, so that none can rot
(issue 31: ``evaluation_throughput.py`` failed on every case for weeks and nothing noticed).

What is checked is that the script works as documented (docs/benchmarks.md), not its timings:
the machine running the tests is shared and its numbers mean nothing. ``study_comparisons.py``
is tested by ``test_study_comparisons_script.py``.
"""

from __future__ import annotations

import importlib.util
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
#: script → lines its quick mode prints besides its table: the ceiling (issue 31), and the
#: peers' table when the bench extra is installed (without it, a notice line per peer)
ALSO = {
    "evaluation_throughput.py": ["ceiling: pure-Python loop"],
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
