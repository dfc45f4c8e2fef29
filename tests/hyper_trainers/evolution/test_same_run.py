"""Same seed, same run: fitness does not depend on how a population is split or evaluated.

On a scenario whose robots push crates and pucks (the bundled ``arena``), where chipmunk's
contact order once depended on the other arenas of a batch (see docs/environment.md).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from hyper_testing import requires_vivae

from hyper_trainers.core.evaluators import auto
from hyper_trainers.core.evaluators.base import EvaluatorOptions
from hyper_trainers.core.evaluators.costs import Choice
from hyper_trainers.core.evaluators.process import ProcessEvaluator
from hyper_trainers.core.evaluators.serial import SerialEvaluator
from hyper_trainers.evolution.config import TrainConfig
from hyper_trainers.evolution.prepare import prepare

pytestmark = requires_vivae


def arena_spec(robots: str, steps: int):
    config = TrainConfig.from_dict(
        {
            "env": {
                "robots": robots,
                "kwargs": {"scenario": "arena", "max_episode_steps": steps, "start": "random"},
            },
            "algorithm": {"name": "hypergp", "pop_size": 10},
        }
    )
    return prepare(config).spec


@pytest.mark.parametrize(("robots", "pop"), [("first", 50), ("all", 24)])
def test_a_population_scores_the_same_under_every_split(robots, pop):
    """With one physics space per batch, one individual of each of these populations scored
    differently in a batch of pop/2 than in the whole."""
    spec = arena_spec(robots, 1000)
    substrate = spec.adapter.substrate
    rng = np.random.default_rng(0)
    params = substrate.assemble(rng.uniform(-3, 3, (pop, substrate.n_parameters)))
    whole = SerialEvaluator(spec).evaluate(params, 7)
    assert np.ptp(whole.fitness) > 0.1  # the controllers differ (and some crash or push)
    for chunk in (pop // 2, 7, 1):
        got = SerialEvaluator(spec, EvaluatorOptions(chunk_size=chunk)).evaluate(params, 7)
        np.testing.assert_array_equal(got.episode_fitness, whole.episode_fitness, f"chunk {chunk}")
        np.testing.assert_array_equal(got.episode_returns, whole.episode_returns)
    with ProcessEvaluator(spec, EvaluatorOptions(workers=2, chunk_size=5)) as process:
        got = process.evaluate(params, 7)
    np.testing.assert_array_equal(got.episode_fitness, whole.episode_fitness)
    assert got.env_steps == whole.env_steps


def metrics_without_clock(folder: Path) -> list[list[str]]:
    """metrics.csv's rows, every column but the wall clock."""
    rows = list(csv.reader((folder / "metrics.csv").open()))
    clock = rows[0].index("wall_time_s")
    return [row[:clock] + row[clock + 1 :] for row in rows]


@pytest.mark.slow  # ~30 s on 2 cores: four HyperGP generations of 50, one in worker processes
@pytest.mark.parametrize("robots", ["first", "all"])
def test_auto_forced_to_either_choice_writes_the_run_serial_writes(
    reference, robots, tmp_path, monkeypatch
):
    """The issue's case: generation 0's mean fitness differed in the 9th digit between chunk
    sizes 50 and 25 (single robots) and between serial and process (teams)."""
    from hyper_trainers.cli import main

    arena1 = reference / "scenarios" / "arena1.svg"
    args = [
        *"--algo hypergp --generations 1 --seed 2".split(),
        *["--set", f"env.kwargs.scenario={arena1}", "--set", f"env.robots={robots}"],
    ]
    assert main([*args, "--evaluator", "serial", "--out", str(tmp_path / "serial")]) == 0
    chunked = ["--evaluator", "serial", "--set", "evaluator.chunk_size=25"]
    assert main([*args, *chunked, "--out", str(tmp_path / "chunked")]) == 0
    for forced in ("serial", "process"):

        def decide(costs, population, cores, options, generations=None, forced=forced):
            return Choice(forced, "forced by the test", cores, 2, population)

        monkeypatch.setattr(auto, "decide", decide)
        monkeypatch.setattr(auto, "available_cores", lambda: 2)
        out = tmp_path / f"auto-{forced}"
        assert main([*args, "--evaluator", "auto", "--out", str(out)]) == 0
        saved = json.loads((out / "config.json").read_text())
        assert saved["evaluator"]["chose"] == forced
    expected = metrics_without_clock(tmp_path / "serial")
    best = (tmp_path / "serial" / "best.json").read_bytes()
    for name in ("chunked", "auto-serial", "auto-process"):
        assert metrics_without_clock(tmp_path / name) == expected, name
        assert (tmp_path / name / "best.json").read_bytes() == best, name
