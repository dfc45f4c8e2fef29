"""``--algo ppo``: SB3's PPO writes a run folder that replay and plot understand."""

from __future__ import annotations

import csv
import importlib.util
import json
import re
from pathlib import Path

import pytest
from hyper_testing import requires_vivae

pytest.importorskip("stable_baselines3")

from hyper_trainers.cli import main  # noqa: E402

SMALL = [
    "--algo",
    "ppo",
    "--timesteps",
    "1024",
    "--set",
    "algorithm.n_steps=256",
    "--set",
    "algorithm.eval_every=512",
    "--seed",
    "3",
]


@pytest.fixture(scope="module")
def cartpole(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ppo") / "run"
    tensorboard = ["--tensorboard"] if importlib.util.find_spec("tensorboard") else []
    argv = ["--env", "CartPole-v1", "--episodes", "2", *SMALL, *tensorboard, "--out", str(out)]
    assert main(argv) == 0
    return out


def test_run_folder(cartpole):
    rows = list(csv.DictReader((cartpole / "metrics.csv").open()))
    assert [int(r["env_steps"]) for r in rows] == [0, 512, 1024]
    assert [int(r["evaluations"]) for r in rows] == [2, 4, 6]
    best = json.loads((cartpole / "best.json").read_text())
    assert best["fitness"] == max(float(r["mean_fitness"]) for r in rows)
    assert (cartpole / "model.zip").exists() and (cartpole / "best_model.zip").exists()
    config = json.loads((cartpole / "config.json").read_text())
    assert config["config"]["algorithm"]["name"] == "ppo" and config["seed"] == 3
    if importlib.util.find_spec("tensorboard"):  # SB3's own TensorBoard logging
        assert list((cartpole / "tensorboard").rglob("events.out.tfevents.*"))


def test_replay_gives_the_logged_fitness(cartpole, capsys):
    capsys.readouterr()
    assert main(["replay", str(cartpole)]) == 0
    match = re.search(r"fitness (\S+) over .*; logged (\S+)", capsys.readouterr().out)
    assert match and float(match[1]) == float(match[2])


def test_plot_by_env_steps(cartpole, tmp_path):
    assert main(["plot", str(cartpole), "--x", "env_steps", "--out", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--algo", "ppo"], "--algo ppo needs --timesteps"),
        (["--algo", "ppo", "--timesteps", "10", "--generations", "3"], "--generations is not used"),
        (["--algo", "ppo", "--timesteps", "10", "--set", "algorithm.lr=1"], "'algorithm.lr'"),
        (["--algo", "cmaes", "--timesteps", "10"], "--timesteps is not used by --algo cmaes"),
        (["--algo", "ppo", "--timesteps", "10", "--target", "0.5"], "--target is not used"),
        (
            ["--algo", "ppo", "--timesteps", "10", "--set", "env.descriptors=[road_share]"],
            "env.descriptors: PPO collects no behaviour descriptors",
        ),
    ],
)
def test_bad_input(tmp_path, capsys, argv, message):
    out = tmp_path / "run"
    assert main(["--env", "CartPole-v1", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and not out.exists()


def test_ppo_runs_cannot_be_resumed(cartpole, capsys):
    assert main(["--resume", str(cartpole)]) == 2
    assert "PPO runs cannot be resumed" in capsys.readouterr().err


@requires_vivae
def test_vivae_grid_is_flattened(tmp_path, capsys):
    out = tmp_path / "run"
    argv = [*SMALL, "--timesteps", "256", "--set", "algorithm.n_steps=128"]
    assert main([*argv, "--set", "algorithm.eval_every=256", "--out", str(out)]) == 0
    best = json.loads((out / "best.json").read_text())
    assert 0.0 <= best["fitness"] <= 1.0 and best["fitness_measure"] == "average_speed"


def test_several_envs_are_deterministic(tmp_path):
    argv = [*SMALL, "--set", "algorithm.n_envs=4", "--set", "algorithm.n_steps=64"]
    rows = []
    for name in ("a", "b"):
        assert main(["--env", "CartPole-v1", *argv, "--out", str(tmp_path / name)]) == 0
        rows.append(list(csv.DictReader((tmp_path / name / "metrics.csv").open())))
    assert [int(r["env_steps"]) for r in rows[0]] == [0, 512, 1024]
    assert [r["mean_fitness"] for r in rows[0]] == [r["mean_fitness"] for r in rows[1]]
    config = json.loads((tmp_path / "a" / "config.json").read_text())
    assert config["config"]["algorithm"]["n_envs"] == 4


def test_n_envs_must_be_positive(tmp_path, capsys):
    argv = [*SMALL, "--set", "algorithm.n_envs=0", "--out", str(tmp_path / "run")]
    assert main(["--env", "CartPole-v1", *argv]) == 2
    assert "algorithm.n_envs must be at least 1" in capsys.readouterr().err
