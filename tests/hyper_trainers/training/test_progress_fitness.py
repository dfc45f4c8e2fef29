"""Training on ViVAE's progress along the road (``env.fitness=progress``) end to end, and the
one-line refusal on a scenario without a road loop."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hyper_testing import requires_vivae

from hyper_trainers import load_policy, train
from hyper_trainers.cli import main
from hyper_trainers.runs.replay import play

pytestmark = requires_vivae


def test_a_run_trains_on_progress_and_its_controller_replays_its_progress(tmp_path):
    config = {
        "env": {
            "id": "ViVAE-Road-v0",
            "kwargs": {"scenario": "paper", "fitness_scale": "road_speed"},
            "max_steps": 300,
            "fitness": "progress",
        },
        "algorithm": {"name": "cmaes", "pop_size": 6},
        "evaluator": {"name": "serial"},
        "generations": 3,
    }
    result = train(config, out=tmp_path / "run")
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert saved["config"]["env"]["fitness"] == "progress"
    policy = load_policy(tmp_path / "run")
    env = policy.make_env()
    policy.reset()
    fitness = play(env, policy, policy.seeds[0], "progress", max_steps=policy.max_steps)[0]
    assert fitness == policy.fitness == result.best_fitness
    policy.reset()
    speed = play(env, policy, policy.seeds[0], "average_speed", max_steps=policy.max_steps)[0]
    assert speed != fitness and np.isfinite(fitness)  # scored by progress, not by speed


def test_the_cli_trains_on_progress(tmp_path):
    out = tmp_path / "run"
    argv = ["--generations", "2", "--pop-size", "4", "--out", str(out), "--set",
            "env.fitness=progress", "--set", "env.kwargs={scenario: paper}",
            "--set", "env.max_steps=200"]  # fmt: skip
    assert main(argv) == 0
    best = json.loads((out / "best.json").read_text())
    assert np.isfinite(best["fitness"])
    assert json.loads((out / "config.json").read_text())["config"]["env"]["fitness"] == "progress"


@pytest.mark.parametrize("scenario", ["arena"])
def test_progress_on_a_scenario_without_a_loop_is_refused_in_one_line(scenario, tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["--generations", "1", "--out", str(out), "--set", "env.fitness=progress",
            "--set", f"env.kwargs={{scenario: {scenario}}}"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == (
        f"hyper-train: error: env.fitness 'progress' is not reported by this env: scenario "
        f"'{scenario}' has no centre line (no road loop to measure progress along)\n"
    )
    assert not out.exists()
