"""Held-out evaluation (issue 30, item 3): each generation's best scored on episodes selection
never sees, and the measures reported beside the fitness (``best_<measure>``)."""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hyper_testing import metrics, requires_vivae

from hyper_trainers.cli import main
from hyper_trainers.core.envs import make_vector_env
from hyper_trainers.core.heldout import heldout_columns, ranked
from hyper_trainers.core.rollout import Rollout
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.evolution.config import TrainConfig, run_identity
from hyper_trainers.evolution.prepare import prepare

CARTPOLE = {
    "env": {"id": "CartPole-v1"},
    "algorithm": {"name": "cmaes", "pop_size": 6},
    "seed": 3,
    "heldout": {"fresh": {"episodes": 3, "seed": 1000}, "short": {"episodes": 2}},
    "heldout_top": 4,
}


def rows(folder: Path) -> list[dict[str, str]]:
    with open(folder / "metrics.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def train(tmp_path: Path, data: dict, name: str, generations: int | None, *flags: str) -> Path:
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps({**data, "generations": generations}))
    out = tmp_path / name
    assert main(["--config", str(path), "--out", str(out), *flags]) == 0
    return out


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"heldout": {"a": {"episodes": 2, "seeds": 1}}}, "unknown key 'heldout.a.seeds'"),
        ({"heldout": {"a": {"episodes": 0}}}, "heldout.a.episodes must be at least 1"),
        ({"heldout": {"a": {"episodes": 10**6}}}, "heldout.a.episodes=1000000 is above"),
        ({"heldout": {"a": {"seed": 2**31 - 1, "episodes": 2}}}, "last episode seed"),
        ({"heldout": {"a-b": {}}}, "'a-b' is not a held-out set's name"),
        ({"heldout": {"a": []}}, "heldout.a: expected a mapping"),
        ({"heldout": {"a": {"env_kwargs": {"render_mode": "human"}}}}, "not rendered"),
        ({"heldout_top": 0}, "heldout_top must be at least 1"),
        ({"env": {"measures": ["fitness"]}}, "best_fitness, a column already"),
        ({"env": {"measures": ["x", "x"]}}, "a measure named twice"),
        ({"env": {"measures": ["a.b"]}}, "'a.b' is not a measure name"),
    ],
)
def test_bad_heldout_and_measures_are_refused_in_one_line(data, message):
    with pytest.raises(ConfigError, match=message) as caught:
        TrainConfig.from_dict(data)
    assert "\n" not in str(caught.value)


def test_an_unreported_measure_is_refused_and_builtins_are_measures():
    config = TrainConfig.from_dict({**CARTPOLE, "env": {"id": "CartPole-v1", "measures": ["x"]}})
    with pytest.raises(ConfigError, match="env.measures: 'x' is neither return nor mean_reward"):
        prepare(config)
    ok = TrainConfig.from_dict(
        {**CARTPOLE, "env": {"id": "CartPole-v1", "measures": ["mean_reward"]}}
    )
    assert prepare(ok).spec.measures == ("mean_reward",)
    assert prepare(TrainConfig.from_dict(CARTPOLE)).config.env.measures == ()  # no trait


def test_the_identity_of_runs_without_heldout_or_measures_is_unchanged():
    plain = {"env": {"id": "CartPole-v1"}, "seed": 2}
    before = run_identity(TrainConfig.from_dict(plain))
    resolved = TrainConfig.from_dict({**plain, "env": {"id": "CartPole-v1", "measures": []}})
    assert run_identity(resolved) == before
    assert run_identity(TrainConfig.from_dict({**plain, "heldout_top": 3})) == before
    with_set = TrainConfig.from_dict({**plain, "heldout": {"a": {}}})
    assert run_identity(with_set) != before


def test_ranked_puts_the_generations_best_first_and_nan_last():
    f = np.array([1.0, np.nan, 3.0, 3.0, -1.0])
    assert ranked(f, 5).tolist() == [2, 3, 0, 4, 1]
    assert heldout_columns("s", 5, ("progress",)) == (
        "heldout_s_best",
        "heldout_s_top5_median",
        "heldout_s_progress",
    )


def test_shared_episodes_are_the_same_for_every_individual():
    """The held-out rollout resets every individual with seeds seed … seed + K - 1: the same
    network twice in a batch scores the same per episode, and as alone; the seeding contract
    (shared_episodes off) gives the second copy other episodes."""
    prepared = prepare(TrainConfig.from_dict(CARTPOLE))
    held = prepared.heldout[0]
    substrate = prepared.adapter.substrate
    one = substrate.assemble(np.random.default_rng(1).uniform(-1, 1, (1, substrate.n_parameters)))
    two = type(one).concatenate([one, one])
    rollout = Rollout()
    try:
        alone = rollout.run(held.spec, one, 1000)
        both = rollout.run(held.spec, two, 1000)
        contract = rollout.run(replace(held.spec, shared_episodes=False), two, 1000)
    finally:
        rollout.close()
    np.testing.assert_array_equal(both.episode_fitness[0], alone.episode_fitness[0])
    np.testing.assert_array_equal(both.episode_fitness[1], alone.episode_fitness[0])
    assert not np.array_equal(contract.episode_fitness[1], contract.episode_fitness[0])
    assert held.spec.episodes == 3 and len(set(alone.episode_lengths[0].tolist())) > 1


def test_heldout_columns_are_written_and_change_nothing_of_the_training(tmp_path):
    out = train(tmp_path, CARTPOLE, "run", 3)
    got = rows(out)
    assert list(got[0])[-5:] == [
        "heldout_fresh_best",
        "heldout_fresh_top4_median",
        "heldout_short_best",
        "heldout_short_top4_median",
        "heldout_env_steps",
    ]
    plain = train(tmp_path, {k: v for k, v in CARTPOLE.items() if k != "heldout"}, "plain", 3)
    for a, b in zip(got, rows(plain), strict=True):  # the same run: selection never sees them
        assert a["best_fitness"] == b["best_fitness"] and a["env_steps"] == b["env_steps"]
    steps = [int(r["heldout_env_steps"]) for r in got]
    assert 0 < steps[0] < steps[1] < steps[2]  # counted over the run, apart from env_steps
    # CartPole's return is its length: 4 controllers × (3 + 2) episodes of 8 to 500 steps
    each = np.diff([0, *steps])
    assert all(4 * 5 * 8 <= n <= 4 * 5 * 500 for n in each)
    config = json.loads((out / "config.json").read_text())["config"]
    assert config["heldout_top"] == 4 and config["heldout"]["fresh"]["seed"] == 1000


def test_heldout_env_steps_count_in_no_budget(tmp_path):
    budget = {**CARTPOLE, "max_env_steps": 400, "generations": None}
    with_sets = train(tmp_path, budget, "with", None)
    without = train(tmp_path, {k: v for k, v in budget.items() if k != "heldout"}, "without", None)
    a, b = rows(with_sets), rows(without)
    assert len(a) == len(b) and a[-1]["env_steps"] == b[-1]["env_steps"]
    assert int(a[-1]["heldout_env_steps"]) > 0


def test_resume_gives_the_uninterrupted_heldout_columns(tmp_path):
    whole = train(tmp_path, CARTPOLE, "whole", 4)
    part = train(tmp_path, CARTPOLE, "part", 2)
    assert main(["--resume", str(part), "--generations", "4"]) == 0
    assert metrics(part) == metrics(whole)
    assert "heldout_env_steps" in metrics(part)[0]


@pytest.mark.slow
def test_heldout_columns_are_the_same_serial_or_on_processes(tmp_path):
    serial = train(tmp_path, CARTPOLE, "serial", 2, "--evaluator", "serial")
    process = train(tmp_path, CARTPOLE, "process", 2, "--evaluator", "process", "--workers", "2")
    assert metrics(process) == metrics(serial)


ROAD = {
    "algorithm": {"name": "cmaes", "pop_size": 6},
    "env": {"max_steps": 150},
    "seed": 1,
    "heldout": {"same": {"episodes": 1}},
}


@requires_vivae
def test_a_heldout_set_of_the_training_episodes_scores_as_training(tmp_path):
    """Road's episodes do not depend on the seed: a held-out set of them (one episode, the
    training env) gives the generation's best its training fitness exactly, the top 5's median
    the median of the 5 best training fitnesses, and average_speed (the fitness) as a measure
    the same number again."""
    out = train(tmp_path, ROAD, "road", 2)
    got = rows(out)
    population = np.load(out / "population.npz")
    for g, row in enumerate(got):
        fitness = population["fitness"][population["generation"] == g]
        assert row["heldout_same_best"] == row["best_fitness"] == row["best_average_speed"]
        assert row["heldout_same_average_speed"] == row["best_fitness"]
        top5 = np.sort(fitness)[::-1][:5]
        assert float(row["heldout_same_top5_median"]) == float(np.median(top5))
        assert float(row["heldout_same_top5_median"]) != float(row["median_fitness"])


@requires_vivae
def test_a_heldout_env_of_other_spaces_is_refused_before_the_folder(tmp_path, capsys):
    data = {**ROAD, "heldout": {"coarse": {"env_kwargs": {"sensor_grid": [2, 3]}}}}
    path = tmp_path / "c.json"
    path.write_text(json.dumps({**data, "generations": 1}))
    assert main(["--config", str(path), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "heldout.coarse: its env's observation space" in err
    assert "differs from the training env's" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "run").exists()


@requires_vivae
def test_starts_heldout_drives_every_pose_once(tmp_path):
    data = {
        **ROAD,
        "heldout": {
            "starts": {
                "env_kwargs": {"scenario": "paper-starts", "start": [1, 2, 3]},
                "episodes": 3,
            }
        },
    }
    prepared = prepare(TrainConfig.from_dict({**data, "out": str(tmp_path / "x")}))
    (held,) = prepared.heldout
    assert held.spec.env_kwargs["start"] == [1, 2, 3] and held.spec.shared_episodes
    envs = make_vector_env(held.spec.env_id, held.spec.env_kwargs, 6, "native")
    try:  # the env the held-out batch of 2 controllers runs in, reset as the rollout resets it
        seeds: Any = held.spec.reset_seeds(held.seed, 2, 0)  # a list: vector envs take one
        _, info = envs.reset(seed=seeds)
    finally:
        envs.close()
    assert info["start_index"].tolist() == [1, 2, 3, 1, 2, 3]


def test_tensorboard_logs_the_heldout_columns(tmp_path):
    pytest.importorskip("tensorboard")
    out = train(tmp_path, CARTPOLE, "run", 2, "--log", "tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    accumulator = EventAccumulator(str(out / "tensorboard"))
    accumulator.Reload()
    logged = accumulator.Scalars("metrics/heldout_fresh_top4_median")
    expected = [float(r["heldout_fresh_top4_median"]) for r in rows(out)]
    np.testing.assert_allclose([e.value for e in logged], expected, rtol=1e-6)  # float32
    assert "metrics/heldout_env_steps" in accumulator.Tags()["scalars"]


@requires_vivae
def test_measures_are_the_same_bits_under_every_split():
    from hyper_trainers.core.evaluators.base import EvaluatorOptions
    from hyper_trainers.core.evaluators.serial import SerialEvaluator

    config = TrainConfig.from_dict(
        {**ROAD, "env": {"max_steps": 120, "episodes": 2, "measures": ["return", "odometer"]}}
    )
    spec = prepare(config).spec
    substrate = spec.adapter.substrate
    params = substrate.assemble(
        np.random.default_rng(2).uniform(-3, 3, (5, substrate.n_parameters))
    )
    whole = SerialEvaluator(spec).evaluate(params, 11)
    assert set(whole.episode_measures) == {"return", "odometer"}
    assert whole.episode_measures["odometer"].shape == (5, 2)
    np.testing.assert_array_equal(whole.episode_measures["return"], whole.episode_returns)
    for chunk in (1, 2):
        got = SerialEvaluator(spec, EvaluatorOptions(chunk_size=chunk)).evaluate(params, 11)
        for key, values in whole.episode_measures.items():
            np.testing.assert_array_equal(got.episode_measures[key], values)


def test_replay_flags_build_the_episodes_env_kwargs():
    from hyper_trainers.cli.replay import replay_episodes

    assert replay_episodes(None, None) is None
    starts = replay_episodes((1, 2, 3), None)
    assert starts is not None and starts.env_kwargs == {"start": [1, 2, 3]}
    assert starts.seeds() == (0, 1, 2)
    tracks = replay_episodes(None, (1000, 1001))
    assert tracks is not None and tracks.episodes == 2
    assert tracks.env_kwargs == {"scenario": "procedural", "track_seed": [1000, 1001]}
    both = replay_episodes((4, 5), (7, 8, 9))
    assert both is not None and both.episodes == 6  # every (pose, track) pair: s % 2, s % 3
    assert both.env_kwargs == {"start": [4, 5], "scenario": "procedural", "track_seed": [7, 8, 9]}


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--starts", "1,x"], "argument --starts: expected an integer, got 'x'"),
        (["--starts", "-1"], "argument --starts: must be at least 0"),
        (["--heldout", "fresh", "--starts", "1"], "choose --heldout NAME or --starts/--tracks"),
        (["--heldout", "nope"], "--heldout nope: the run has no such held-out set (it has fresh"),
    ],
)
def test_replay_refuses_bad_episode_flags(tmp_path, capsys, flags, message):
    out = train(tmp_path, CARTPOLE, "run", 1)
    capsys.readouterr()
    assert main(["replay", str(out), *flags]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_replay_heldout_prints_the_logged_heldout_score(tmp_path, capsys):
    out = train(tmp_path, CARTPOLE, "run", 2)
    capsys.readouterr()
    assert main(["replay", str(out), "--generation", "1", "--heldout", "fresh"]) == 0
    printed = capsys.readouterr().out
    logged = rows(out)[1]["heldout_fresh_best"]
    assert (
        f"fitness {logged} over 3 episode(s) (seeds 1000, 1001, 1002); logged {logged}" in printed
    )


STARTS = {
    **ROAD,
    "env": {"max_steps": 150, "kwargs": {"scenario": "paper-starts", "start": 0}},
    "heldout": {"others": {"env_kwargs": {"start": [3, 7]}, "episodes": 2}},
}


@requires_vivae
def test_replay_starts_plays_the_heldout_poses(tmp_path, capsys):
    """``--starts 3,7`` plays the poses a held-out set of them scored the best on: the same
    number, by another code path (the replay's one episode at a time)."""
    out = train(tmp_path, STARTS, "run", 1)
    capsys.readouterr()
    assert main(["replay", str(out), "--starts", "3,7"]) == 0
    printed = capsys.readouterr().out
    logged = rows(out)[0]["heldout_others_best"]
    assert f"fitness {logged} over 2 episode(s) (seeds 0, 1); logged n/a" in printed
    assert main(["replay", str(out), "--heldout", "others"]) == 0
    assert (
        f"fitness {logged} over 2 episode(s) (seeds 0, 1); logged {logged}"
        in capsys.readouterr().out
    )


def _has_procedural() -> bool:
    try:
        import vivae_gym
    except ImportError:
        return False
    return "procedural" in vivae_gym.list_scenarios()


@pytest.mark.skipif(not _has_procedural(), reason="vivae_gym has no procedural scenario yet")
def test_replay_tracks_plays_procedural_tracks(tmp_path, capsys):
    out = train(tmp_path, ROAD, "run", 1)
    capsys.readouterr()
    assert main(["replay", str(out), "--tracks", "1000,1001"]) == 0
    assert "over 2 episode(s) (seeds 0, 1); logged n/a" in capsys.readouterr().out


@pytest.mark.slow
def test_a_study_reports_the_final_bests_heldout_scores(tmp_path):
    """runs.csv: each run's final best's held-out score (its generation's heldout_…_best);
    results.csv and results.md: their median over the seeds, a column per set."""
    import yaml

    heldout = {"fresh": {"episodes": 2, "seed": 500}, "other": {"episodes": 3}}
    study = {
        "name": "held",
        "env": "CartPole-v1",
        "seeds": 3,
        "settings": [
            {
                "name": "cma",
                "algorithm": {"name": "cmaes", "pop_size": 6},
                "generations": 3,
                "set": {"heldout": heldout},
            },
            {"name": "plain", "algorithm": {"name": "cmaes", "pop_size": 6}, "generations": 2},
        ],
    }
    config = tmp_path / "study.yaml"
    config.write_text(yaml.safe_dump(study))
    out = tmp_path / "out"
    assert main(["study", str(config), "--out", str(out), "--no-progress"]) == 0
    runs = rows_of(out / "report" / "runs.csv")
    scores = []
    for run in (r for r in runs if r["setting"] == "cma"):
        metrics_rows = rows(out / "runs" / "cma" / f"seed-{run['seed']}")
        best = [float(r["best_so_far"]) for r in metrics_rows]
        at = best.index(best[-1])
        assert float(run["heldout_fresh"]) == float(metrics_rows[at]["heldout_fresh_best"])
        assert float(metrics_rows[at]["best_fitness"]) == best[-1]
        scores.append(float(run["heldout_other"]))
    assert all(r["heldout_fresh"] == "" for r in runs if r["setting"] == "plain")
    results = {r["setting"]: r for r in rows_of(out / "report" / "results.csv")}
    assert float(results["cma"]["median_heldout_other"]) == float(np.median(scores))
    assert results["plain"]["median_heldout_other"] == ""
    page = (out / "report" / "results.md").read_text()
    assert "| setting | mean final best | held-out `fresh` | held-out `other` |" in page
    assert f"| {float(np.median(scores)):.3f} |" in page


def rows_of(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_the_final_bests_heldout_score_is_its_generations():
    from hyper_trainers.study.report_page import heldout_markdown
    from hyper_trainers.study.summaries import heldout_names, heldout_of_final_best

    m = {
        "best_so_far": np.array([1.0, 3.0, 3.0, 3.0]),
        "heldout_a_best": np.array([0.5, 2.5, 2.9, 1.0]),
        "heldout_a_top5_median": np.array([0.1, 0.2, 0.3, 0.4]),
        "heldout_b_c_best": np.array([9.0, 8.0, 7.0, 6.0]),
    }
    assert heldout_of_final_best(m) == {"heldout_a": 2.5, "heldout_b_c": 8.0}
    assert heldout_of_final_best({"best_so_far": np.array([1.0])}) == {}
    assert heldout_names([{"heldout_a": 1.0, "heldout_b": 2.0}, {"heldout_a": 3.0}]) == ["a"]
    table = heldout_markdown(
        [
            {"label": "X", "mean_final_best": 1.0, "median_heldout_a": 0.25},
            {"label": "Y", "mean_final_best": 2.0},
        ]
    )
    assert table.splitlines() == [
        "| setting | mean final best | held-out `a` |",
        "|---|---|---|",
        "| X | 1.000 | 0.250 |",
    ]
    assert heldout_markdown([{"label": "Y", "mean_final_best": 2.0}]) == ""


def test_ppo_runs_score_their_evaluated_policy_on_the_heldout_sets(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "ppo"
    argv = ["--env", "CartPole-v1", "--algo", "ppo", "--timesteps", "300", "--out", str(out)]
    argv += ["--set", "algorithm.n_steps=128", "--set", "algorithm.eval_every=256"]
    argv += ["--set", "heldout={fresh: {episodes: 2, seed: 77}}"]
    assert main(argv) == 0
    got = rows(out)
    assert list(got[0])[-2:] == ["heldout_fresh_best", "heldout_env_steps"]
    assert [int(r["env_steps"]) for r in got] == [0, 256, 384]  # SB3 steps whole rollouts
    capsys.readouterr()
    assert main(["replay", str(out), "--heldout", "fresh"]) == 0
    best = json.loads((out / "best.json").read_text())["generation"]
    logged = got[best]["heldout_fresh_best"]
    assert f"over 2 episode(s) (seeds 77, 78); logged {logged}" in capsys.readouterr().out
    bad = [*argv[:-1], "heldout={x: {env_kwargs: {nope: 1}}}"]
    bad[bad.index(str(out))] = str(tmp_path / "bad")
    assert main(bad) == 2
    assert "heldout.x: cannot create its env" in capsys.readouterr().err


def test_a_run_from_before_measures_resumes_without_them(tmp_path):
    from hyper_trainers.evolution.kind import resumed_config

    saved = {"config": {"env": {"id": "ViVAE-Road-v0"}, "seed": 1}}
    assert resumed_config(tmp_path, saved, {}).env.measures == ()
    saved["config"]["env"]["measures"] = ["average_speed"]
    assert resumed_config(tmp_path, saved, {}).env.measures == ("average_speed",)
