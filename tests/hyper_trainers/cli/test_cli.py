import csv
import json
import subprocess
import sys

import pytest
from hyper_testing import REQUIRED_METRIC_COLUMNS, requires_vivae

from hyper_trainers import __version__
from hyper_trainers.algorithms import ALGORITHMS
from hyper_trainers.cli import main
from hyper_trainers.cli.train import build_parser
from hyper_trainers.core.evaluators import EVALUATORS

SOLVE = [
    "--env",
    "CartPole-v1",
    "--algo",
    "cmaes",
    "--pop-size",
    "16",
    "--episodes",
    "3",
    "--generations",
    "40",
    "--target",
    "475",
    "--seed",
    "1",
]


def test_cmaes_solves_cartpole_in_process(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*SOLVE, "--out", str(out)]) == 0
    printed = capsys.readouterr()
    assert "stopped by target_fitness" in printed.out and str(out) in printed.out
    config = json.loads((out / "config.json").read_text())
    assert config["version"] == __version__ and config["seed"] == 1
    resolved = config["config"]
    assert resolved["env"]["fitness"] == "return" and resolved["algorithm"]["pop_size"] == 16
    assert resolved["algorithm"]["sigma0"] == 0.5  # defaults are written out
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert rows[0].keys() >= REQUIRED_METRIC_COLUMNS
    assert float(rows[-1]["best_so_far"]) >= 475
    best = json.loads((out / "best.json").read_text())
    assert best["fitness"] >= 475 and len(best["genotype"]) == 10


def test_config_file_flags_and_set_precedence(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "env:\n  id: CartPole-v1\n  episodes: 1\ngenerations: 1\nalgorithm:\n"
        "  sigma0: 0.2\n  pop_size: 4\n"
    )
    out = tmp_path / "run"
    code = main(
        [
            "--config",
            str(cfg),
            "--generations",
            "2",
            "--set",
            "algorithm.sigma0=0.4",
            "--set",
            "env.kwargs={}",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    resolved = json.loads((out / "config.json").read_text())["config"]
    assert resolved["generations"] == 2 and resolved["algorithm"]["sigma0"] == 0.4
    assert resolved["algorithm"]["pop_size"] == 4


def test_resolved_config_reproduces_the_run(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    args = ["--env", "CartPole-v1", "--generations", "3", "--pop-size", "6", "--seed", "3"]
    assert main([*args, "--out", str(a)]) == 0
    assert main(["--config", str(a / "config.json"), "--out", str(b)]) == 0

    def fitness_columns(path):
        rows = list(csv.DictReader((path / "metrics.csv").open()))
        return [(r["best_fitness"], r["mean_fitness"], r["env_steps"]) for r in rows]

    assert fitness_columns(a) == fitness_columns(b)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--env", "NoSuchEnv-v0"], "unknown env 'NoSuchEnv-v0'"),
        (["--env", "nosuchmodule:Foo-v0"], "cannot import module 'nosuchmodule'"),
        (["--algo", "nope"], "argument --algo: invalid choice: 'nope'"),
        (["--evaluator", "gpu"], "argument --evaluator: invalid choice"),
        (["--generations", "abc"], "argument --generations: invalid int value: 'abc'"),
        (["--generations", "0"], "generations must be at least 1"),
        (["--episodes", "0"], "env.episodes must be at least 1"),
        (["--pop-size", "1"], "algorithm.pop_size must be at least 2"),
        (["--config", "/no/such/file.yaml"], "cannot read config file"),
        (["--set", "env.episodez=2"], "unknown key 'env.episodez'; allowed keys:"),
        (["--set", "algorithm.sigma=2"], "unknown key 'algorithm.sigma'"),
        (["--set", "novalue"], "--set expects KEY=VALUE"),
        (["--env", "Blackjack-v1"], "observation space Tuple"),
        (["--set", "env.fitness=no_such_info"], "env.fitness 'no_such_info' is neither"),
        (["--set", "env.kwargs={bogus: 1}"], "cannot create env 'CartPole-v1'"),
        (["--bogus-flag"], "unrecognized arguments: --bogus-flag"),
        (["--ray-address", "auto"], "--ray-address (evaluator.ray_address) is read by"),
        (["--evaluator", "process", "--ray-address", "auto"], "only, not 'process'"),
        (["--set", "evaluator.ray_address=auto"], "--evaluator ray only, not 'auto'"),
        (["--evaluator", "serial", "--workers", "2"], "unused by --evaluator serial"),
        (["--set", "evaluator={name: serial, workers: 2}"], "unused by --evaluator serial"),
        (["--evaluator", "serial", "--set", "evaluator.max_retries=5"], "evaluator.max_retries"),
        (["--set", "env={id: CartPole-v1, id: Pendulum-v1}"], "duplicate key 'id'"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(
    args, message, tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "run"
    argv = ["--env", "CartPole-v1", "--generations", "1", "--out", str(out), *args]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1 and err.startswith("hyper-train: error: ")
    assert not out.exists() and not (tmp_path / "runs").exists()


def test_refuses_a_non_empty_run_folder(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert main(["--env", "CartPole-v1", "--generations", "1", "--out", str(out)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_help_lists_the_registries():
    text = build_parser().format_help()
    for name in [*ALGORITHMS, *EVALUATORS]:
        assert name in text
    # ViVAE's scenarios, and how to list them (there is no vivae_gym.SCENARIOS)
    assert "env.kwargs.scenario=NAME" in text and "vivae_gym.list_scenarios()" in text


def test_console_script_end_to_end(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "hyper_trainers.cli",
            *SOLVE,
            "--evaluator",
            "process",
            "--workers",
            "2",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert proc.returncode == 0, proc.stderr
    assert "stopped by target_fitness" in proc.stdout
    assert json.loads((out / "best.json").read_text())["fitness"] >= 475


@requires_vivae
def test_vivae_defaults(tmp_path):
    out = tmp_path / "run"
    assert main(["--generations", "1", "--pop-size", "4", "--out", str(out)]) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["config"]["env"]["fitness"] == "average_speed"
    assert config["substrate"]["neurons"] == 9
    best = json.loads((out / "best.json").read_text())
    assert 0.0 <= best["fitness"] <= 1.0 and best["network"]["outputs"] == [3, 5]
