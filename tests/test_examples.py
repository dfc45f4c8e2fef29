"""Every script in examples/ runs with a small budget (each about 10-35 s on 2 cores)."""

from __future__ import annotations

import csv
import importlib
import json
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run(tmp_path: Path, script: str, *args: str) -> str:
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / script), *args],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=900,  # a guard against a hang, not a speed bound: a slow machine must pass
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


def rows(folder: Path) -> list[dict[str, str]]:
    with open(folder / "metrics.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def test_train_from_python(tmp_path):
    out = run(tmp_path, "train_from_python.py", "--out", "run", "--generations", "2")
    assert "after resuming" in out
    assert [int(r["generation"]) for r in rows(tmp_path / "run")] == [0, 1, 2, 3]


def test_quickstart_notebook(tmp_path, monkeypatch):
    """The notebook runs top to bottom (a tiny budget), and its replay scores the logged
    fitness; run again in the same folder it trains into a new run folder (it used to stop
    at its own previous run's folder)."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    for key, value in {"QUICKSTART_GENERATIONS": "2", "QUICKSTART_POP": "4"}.items():
        monkeypatch.setenv(key, value)
    monkeypatch.delenv("QUICKSTART_OUT", raising=False)
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    for before in range(2):
        notebook = nbformat.read(EXAMPLES / "quickstart.ipynb", as_version=4)
        client = nbclient.NotebookClient(
            notebook, timeout=600, kernel_name="python3", resources={"metadata": {"path": tmp_path}}
        )
        client.execute()
        text = "".join(
            output.get("text", "")
            for cell in notebook.cells
            if cell.cell_type == "code"
            for output in cell.outputs
        )
        match = re.search(r"replayed fitness (\S+) over 1000 steps \(logged (\S+)\)", text)
        assert match and match.group(1) == match.group(2), text
        assert "f_input" in text
        runs = sorted((tmp_path / "runs").glob("quickstart-*"))
        assert len(runs) == before + 1, runs
        assert len(rows(runs[-1])) == 2 and (runs[-1] / "best.gif").stat().st_size > 10_000


def test_the_notebook_links_nowhere_relative():
    """It is read at examples/quickstart.ipynb (GitHub, Jupyter) and as a page of the docs site:
    no relative link works in both, so it names the pages instead."""
    notebook = json.loads((EXAMPLES / "quickstart.ipynb").read_text(encoding="utf-8"))
    text = "".join(
        "".join(cell["source"]) for cell in notebook["cells"] if cell["cell_type"] == "markdown"
    )
    assert not re.findall(r"\]\((?!https?://)[^)]*\)", text)


def test_custom_scenario(tmp_path):
    out = run(tmp_path, "custom_scenario.py", "--out", "runs/ring", "--generations", "2")
    assert "ring: 400 x 400 px" in out and "best fitness" in out
    assert (tmp_path / "runs" / "ring.png").exists() and len(rows(tmp_path / "runs/ring")) == 2


def test_sb3_vivae(tmp_path):
    pytest.importorskip("stable_baselines3")
    out = run(tmp_path, "sb3_vivae.py", "--timesteps", "2048")
    assert "PPO after 2048 steps: fitness" in out


def test_pettingzoo_ppo(tmp_path):
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("supersuit")
    out = run(tmp_path, "pettingzoo_ppo.py", "--short")
    assert "PPO (one policy, 4 robots) after 256 steps: mean average speed" in out
    assert out.count("robot_") == 4


def test_team_evolution(tmp_path):
    pytest.importorskip("pettingzoo")
    out = run(tmp_path, "team_evolution.py", "--short", "--out", "runs/team")
    assert out.count("robot_") == 4
    mean, logged = re.search(r"team of 4: mean (\S+), logged (\S+)", out).groups()
    assert mean == logged  # the robots' mean on the PettingZoo env is the logged fitness
    assert (tmp_path / "runs" / "team" / "team.png").stat().st_size > 1000


@pytest.mark.slow
def test_ray_cluster(tmp_path):
    pytest.importorskip("ray")
    out = run(tmp_path, "ray_cluster.py", "--out", "runs/ray")
    assert "give the same metrics: True" in out


def test_hypergp_trajectory(tmp_path):
    from hyper_trainers.cli import main

    args = "--algo hypergp --pop-size 4 --set algorithm.offspring=4 --generations 1"
    assert main([*args.split(), "--out", str(tmp_path / "run")]) == 0
    out = run(tmp_path, "hypergp_trajectory.py", str(tmp_path / "run" / "best.json"))
    assert "f_input = " in out and (tmp_path / "trajectory.png").stat().st_size > 1000


def test_cartpole_descriptors(tmp_path, monkeypatch):
    """The wrapper's descriptors are the means of the episode's observations so far, and a
    run collects them as columns of the generation's best."""
    monkeypatch.syspath_prepend(str(EXAMPLES))
    example = importlib.import_module("cartpole_descriptors")  # registers its env
    env = gym.make(example.ENV_ID)
    observation, info = env.reset(seed=4)
    seen = [observation]
    for action in [0, 1, 1, 0, 1, 1, 1, 0]:
        observation, _, _, _, info = env.step(action)
        seen.append(observation)
    means = np.mean(np.array(seen, dtype=np.float64), axis=0)
    assert info["mean_cart_position"] == pytest.approx(means[0], rel=1e-12)
    assert info["mean_pole_angle"] == pytest.approx(means[2], rel=1e-12)
    out = run(tmp_path, "cartpole_descriptors.py", "--out", "run", "--generations", "2")
    assert "run folder" in out
    got = rows(tmp_path / "run")
    assert len(got) == 2
    for row in got:
        assert abs(float(row["best_desc_mean_cart_position"])) <= 2.4
        assert float(row["best_desc_mean_pole_angle"]) != 0.0
