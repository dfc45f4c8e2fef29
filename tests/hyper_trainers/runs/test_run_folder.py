import csv
import json
import os

import pytest
from test_trainer import make_trainer

from hyper_trainers.core.trainer import Budget
from hyper_trainers.runs.atomic import atomic_write_text
from hyper_trainers.runs.folder import RunFolder


def test_atomic_write_replaces_and_leaves_no_temp_files(tmp_path, monkeypatch):
    target = tmp_path / "a.txt"
    atomic_write_text(target, "one")
    atomic_write_text(target, "two")
    assert target.read_text() == "two"

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError):
        atomic_write_text(target, "three")
    assert target.read_text() == "two"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_run_folder_artefacts(tmp_path):
    folder = RunFolder(tmp_path / "run", {"seed": 1}, extra={"env": "CartPole-v1"})
    result = make_trainer(Budget(generations=3), callbacks=[folder]).run()
    assert json.loads((tmp_path / "run" / "config.json").read_text()) == {"seed": 1}
    rows = list(csv.DictReader((tmp_path / "run" / "metrics.csv").open()))
    assert [int(r["generation"]) for r in rows] == [0, 1, 2]
    assert float(rows[-1]["best_so_far"]) == result.best.fitness
    best = json.loads((tmp_path / "run" / "best.json").read_text())
    assert best["fitness"] == result.best.fitness and best["env"] == "CartPole-v1"
    assert best["genotype"] == result.best.genotype.tolist()
    assert len(best["network"]["w_in"]) == 2 and best["network"]["outputs"] == [0, 1]
    state = json.loads((tmp_path / "run" / "state.json").read_text())
    assert state["generation"] == 2 and state["algorithm"]["generation"] == 3
    assert state["env_steps"] == result.records[-1].env_steps
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == [
        "best.json",
        "checkpoint-000003.npz",
        "checkpoint.json",
        "config.json",
        "generations",
        "metrics.csv",
        "population.npz",
        "state.json",
    ]  # no temp files left
    assert sorted(p.name for p in (tmp_path / "run" / "generations").iterdir()) == [
        "000000.json",
        "000001.json",
        "000002.json",
    ]


@pytest.mark.parametrize("algo", ["cmaes", "ppo"])
@pytest.mark.parametrize("kind", ["file", "folder"])
def test_a_run_never_starts_over_what_it_did_not_make(tmp_path, capsys, algo, kind):
    """Evolution and PPO refuse an --out that is a file or a non-empty folder, and touch it not."""
    if algo == "ppo":
        pytest.importorskip("stable_baselines3")
    from hyper_trainers.cli import main

    out = tmp_path / "out"
    mine = out if kind == "file" else out / "notes.txt"
    mine.parent.mkdir(exist_ok=True)
    mine.write_text("my data")
    argv = ["--env", "CartPole-v1", "--algo", algo, "--out", str(out), "--seed", "0"]
    budget = ["--timesteps", "64"] if algo == "ppo" else ["--generations", "1"]
    assert main([*argv, *budget]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    problem = (
        "is a file, not a folder; choose another"
        if kind == "file"
        else ("already exists and is not empty; choose another (--out, or out= in Python)")
    )
    assert err == [f"hyper-train: error: run folder '{out}' {problem}"]
    assert mine.read_text() == "my data"
    assert sorted(p.name for p in tmp_path.rglob("*")) == sorted(
        ["out"] if kind == "file" else ["out", "notes.txt"]
    )
