"""Bounds checked up front: non-finite numbers, episode caps and memory limits."""

import csv
import dataclasses
import json
import math
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest

from hyper_trainers.cli import main
from hyper_trainers.core import envs
from hyper_trainers.core.envs import DEFAULT_MAX_STEPS, has_time_limit
from hyper_trainers.core.limits import MemoryLimitError, check_memory
from hyper_trainers.core.typed_config import ConfigError, parse_override
from hyper_trainers.evolution.config import TrainConfig
from hyper_trainers.study.config import StudySpec

CARTPOLE = ["--env", "CartPole-v1", "--generations", "1", "--pop-size", "4"]


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_target_refuses_non_finite_values_on_the_command_line(tmp_path, capsys, value):
    out = tmp_path / "run"
    assert main([*CARTPOLE, f"--target={value}", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"hyper-train: error: target: expected a finite number, got {float(value)}"]
    assert not out.exists()


@pytest.mark.parametrize(
    ("key", "raw"),
    [
        ("target", ".nan"),
        ("algorithm.sigma0", ".nan"),
        ("algorithm.init_mean", ".inf"),
        ("substrate.weight_threshold", ".nan"),
        ("substrate.weight_amplitude", ".inf"),
        ("algorithm.name=neat --set algorithm.add_link_probability", ".nan"),
        ("algorithm.name=neat --set algorithm.compatibility_threshold", ".inf"),
        ("algorithm.name=hypergp --set algorithm.mutation_probability", ".nan"),
        ("algorithm.name=hyperneat --set algorithm.weight_amplitude", "-.inf"),
    ],
)
def test_config_keys_refuse_nan_and_infinity(key, raw):
    data: dict = {}
    for item in f"{key}={raw}".split(" --set "):
        path, value = parse_override(item)
        node = data
        for part in path[:-1]:
            node = node.setdefault(part, {})
        node[path[-1]] = value
    name = key.split(" --set ")[-1]
    with pytest.raises(ConfigError, match=f"^{name}: expected a finite number, got"):
        TrainConfig.from_dict(data)


def test_huge_integers_for_float_keys_are_refused_not_overflowed():
    with pytest.raises(ConfigError, match="target: expected a finite number"):
        TrainConfig.from_dict({"target": 10**400})


def test_study_numbers_refuse_nan():
    with pytest.raises(ConfigError, match="finite number"):
        StudySpec.from_dict({"name": "x", "target": math.nan})


@pytest.mark.parametrize(
    "kwargs",
    [
        {"sensor_radii": [15.0, math.nan]},
        {"sensor_radii": [math.inf, math.inf]},
        {"start_position_noise": math.nan},
        {"start_heading_noise": math.inf},
    ],
)
def test_vivae_options_refuse_non_finite_values(kwargs):
    from vivae_gym.config import ViVAEConfig

    with pytest.raises(ValueError, match="finite"):
        ViVAEConfig.from_kwargs(**kwargs)


ENDLESS = ["--env", "endless_env:Endless-v0", "--generations", "1", "--pop-size", "2"]


def test_an_env_without_a_time_limit_gets_the_default_cap_and_says_so(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*ENDLESS, "--out", str(out)]) == 0
    err = capsys.readouterr().err
    notice = (
        f"hyper-train: env 'endless_env:Endless-v0' has no time limit: episodes end after "
        f"{DEFAULT_MAX_STEPS} steps (change with --set env.max_steps=N)"
    )
    assert err.count(notice) == 1
    config = json.loads((out / "config.json").read_text())
    assert config["config"]["env"]["max_steps"] == DEFAULT_MAX_STEPS
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert int(rows[-1]["env_steps"]) == 2 * DEFAULT_MAX_STEPS


def test_an_explicit_cap_is_used_silently(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*ENDLESS, "--set", "env.max_steps=7", "--out", str(out)]) == 0
    assert "no time limit" not in capsys.readouterr().err
    config = json.loads((out / "config.json").read_text())
    assert config["config"]["env"]["max_steps"] == 7


def test_envs_with_a_time_limit_keep_it(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*CARTPOLE, "--out", str(out)]) == 0
    assert "no time limit" not in capsys.readouterr().err
    assert json.loads((out / "config.json").read_text())["config"]["env"]["max_steps"] is None


def test_has_time_limit_sees_specs_and_wrappers():
    import endless_env  # noqa: F401 - registers Endless-v0
    import gymnasium as gym

    endless = gym.make("Endless-v0")
    assert not has_time_limit(endless)
    assert has_time_limit(gym.wrappers.TimeLimit(endless, 5))
    assert has_time_limit(gym.make("Endless-v0", max_episode_steps=5))
    assert has_time_limit(gym.make("CartPole-v1"))


def test_ppo_honours_the_default_cap(tmp_path, capsys, monkeypatch):
    pytest.importorskip("stable_baselines3")
    monkeypatch.setattr(envs, "DEFAULT_MAX_STEPS", 40)  # evaluation episodes of 40 steps, not 10⁴
    out = tmp_path / "ppo"
    argv = ["--algo", "ppo", "--env", "endless_env:Endless-v0", "--timesteps", "64"]
    argv += ["--set", "algorithm.n_steps=32", "--set", "algorithm.batch_size=32"]
    argv += ["--set", "algorithm.n_epochs=1", "--out", str(out)]
    assert main(argv) == 0
    assert "has no time limit: episodes end after 40 steps" in capsys.readouterr().err
    config = json.loads((out / "config.json").read_text())
    assert config["config"]["env"]["max_steps"] == 40
    # the evaluation episodes ended at the cap: a return is at most one per step
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert rows and all(0 <= float(row["best_fitness"]) <= 40 for row in rows)


# Memory bounds. The sizes below exceed any machine's budget (half its physical memory), so
# the tests hold everywhere; tracemalloc shows that refusing allocated nothing of that size.

BIG = 2**30  # a refusal that allocated even 1 GiB has tried the allocation


def refused(argv, tmp_path, capsys):
    """Run hyper-train; return its one error line and Python's peak allocation meanwhile."""
    out = tmp_path / "run"
    budget = [] if "--timesteps" in argv else ["--generations", "1"]
    tracemalloc.start()
    try:
        status = main([*argv, *budget, "--out", str(out)])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and not out.exists()
    return err[0], peak


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (
            ["--set", "env.kwargs.sensor_grid=[200, 200]", "--pop-size", "1000000"],
            "env.kwargs.sensor_grid=[200, 200] gives a substrate of 40 000 inputs and 9 neurons; "
            "its weights and env copies for a population of 1 000 000 would need 13.7 TiB (limit",
        ),
        (
            ["--env", "CartPole-v1", "--pop-size", "10000000000"],
            "env 'CartPole-v1' gives a substrate of 4 inputs and 2 neurons; its weights and env "
            "copies for a population of 10 000 000 000 would need 4.5 TiB (limit",
        ),
        (
            ["--env", "CartPole-v1", "--pop-size", "1000000", "--episodes", "10000"],
            "for a population of 1 000 000 × 10 000 episodes would need",
        ),
        (
            ["--env", "CartPole-v1", "--set", "substrate.hidden=1000000000"],
            "substrate.hidden=1000000000 gives a substrate of 4 inputs and 1 000 000 002 "
            "neurons; its weights and env copies for a population of 72 would need",
        ),
    ],
)
def test_sizes_are_refused_before_allocating(tmp_path, capsys, argv, expected):
    line, peak = refused(argv, tmp_path, capsys)
    assert line.startswith("hyper-train: error: ")
    assert expected in line
    assert any(why in line for why in ("physical memory", "fallback", "available", "RLIMIT_AS"))
    assert peak < BIG


ADDRESS_SPACE_CHILD = """
import resource, sys
from hyper_trainers.cli import main
used = next(int(l.split()[1]) * 1024 for l in open("/proc/self/status") if l.startswith("VmSize"))
hard = resource.getrlimit(resource.RLIMIT_AS)[1]
resource.setrlimit(resource.RLIMIT_AS, (used + 1500 * 2**20, hard))
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_AS and /proc: Linux")
def test_the_budget_is_what_the_process_may_allocate(tmp_path):
    """Under ``prlimit --as`` the budget is what the address-space limit leaves, not half the
    machine: 20 000 arena copies (~7 GiB) are refused in one line before the run folder,
    instead of chipmunk's segfault while the evaluator builds them."""
    out = tmp_path / "run"
    argv = ["--algo", "cmaes", "--pop-size", "20000", "--generations", "1"]
    argv += ["--evaluator", "serial", "--set", "env.kwargs={scenario: arena}", "--out", str(out)]
    done = subprocess.run(
        [sys.executable, "-c", ADDRESS_SPACE_CHILD, *argv],
        capture_output=True,
        text=True,
        timeout=300,
    )
    err = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(err) == 1 and not out.exists(), (done.returncode, err[-3:])
    assert "for a population of 20 000 would need" in err[0]
    assert "what is left of the process's RLIMIT_AS of " in err[0]


def test_hypergp_offspring_are_sized(tmp_path, capsys):
    argv = ["--env", "CartPole-v1", "--algo", "hypergp", "--pop-size", "2"]
    line, peak = refused([*argv, "--set", "algorithm.offspring=100000000000"], tmp_path, capsys)
    assert "for a population of 100 000 000 000 would need" in line and peak < BIG


def test_cmaes_covariance_is_sized_and_names_the_diagonal_option(tmp_path, capsys):
    # 40 000 inputs × 9 neurons: 360 090 weights, a covariance of 1.3e11 entries
    argv = ["--set", "env.kwargs.sensor_grid=[200, 200]", "--pop-size", "2"]
    line, peak = refused(argv, tmp_path, capsys)
    assert "cmaes on 360 090 weights: its covariance matrix would need 2.8 TiB" in line
    assert line.endswith("; set algorithm.diagonal=true (sep-CMA-ES, linear memory)")
    assert peak < BIG


def test_vivae_refuses_a_sensor_grid_too_large_to_allocate(tmp_path, capsys):
    from vivae_gym.config import ViVAEConfig

    with pytest.raises(ValueError) as error:
        ViVAEConfig(sensor_grid=(100_000, 100_000))
    assert str(error.value) == (
        "sensor_grid=[100000, 100000] gives 10 000 000 000 sensors; their arrays would need "
        "1192.1 GiB per env (limit 1.0 GiB)"
    )
    line, peak = refused(["--set", "env.kwargs.sensor_grid=[100000,100000]"], tmp_path, capsys)
    assert "gives 10 000 000 000 sensors" in line and peak < BIG


def test_ppo_buffer_and_layers_are_sized(tmp_path, capsys):
    argv = ["--algo", "ppo", "--env", "CartPole-v1", "--timesteps", "10"]
    line, peak = refused(
        [*argv, "--set", "algorithm.n_steps=1000000000", "--set", "algorithm.n_envs=1000"],
        tmp_path,
        capsys,
    )
    assert "--algo ppo with algorithm.n_steps=1000000000, n_envs=1000" in line
    assert "its rollout buffer and networks would need" in line and peak < BIG
    line, _ = refused([*argv, "--set", "algorithm.net_arch=[1000000, 1000000]"], tmp_path, capsys)
    assert "net_arch=[1000000, 1000000]" in line


def test_check_memory_names_value_need_and_limit():
    with pytest.raises(MemoryLimitError) as error:
        check_memory("x=3 gives 3 things", 3 * 2**40, budget=(6 * 2**30, "a test budget"))
    assert (
        str(error.value) == "x=3 gives 3 things would need 3.0 TiB (limit 6.0 GiB, a test budget)"
    )
    check_memory("small", 2**20, budget=(2**21, "fine"))  # within: no error


def test_substrate_duplicate_connections_are_still_found():
    from hyper_trainers.core.substrate import ConnectionGroup, Substrate

    def substrate(*groups):
        return Substrate(np.zeros((3, 2)), np.zeros((2, 2)), [1], groups)

    substrate(ConnectionGroup("a", "input", [0, 1, 2], [0, 0, 1]), ConnectionGroup.bias([0, 1]))
    with pytest.raises(ValueError, match="group 'a': a connection appears twice"):
        substrate(ConnectionGroup("a", "input", [0, 1, 0], [0, 0, 0]))
    with pytest.raises(ValueError, match="group 'b': a connection appears twice"):
        substrate(
            ConnectionGroup("a", "input", [0, 1], [0, 0]),
            ConnectionGroup("b", "input", [2, 1], [1, 0]),
        )
    with pytest.raises(ValueError, match="group 'bias': a connection appears twice"):
        substrate(ConnectionGroup.bias([0, 0]))


def test_a_teams_robots_are_counted(tmp_path, capsys):
    """Each robot of a team has its own env copy and recurrent state: P × R of them."""
    pytest.importorskip("vivae_gym")
    argv = ["--set", "env.robots=all", "--set", "env.kwargs={scenario: convoy}"]
    line, peak = refused([*argv, "--pop-size", "10000000000"], tmp_path, capsys)
    assert "for a population of 10 000 000 000 × 4 robots would need" in line and peak < BIG


def test_a_sensor_grid_too_large_for_the_population_is_refused_before_the_substrate(
    tmp_path, capsys, monkeypatch
):
    """[2000, 2000] fits the env and its substrate alone (seconds and ~2 GB to build), but not
    a generation of 100 networks: refused from the planned sizes, nothing built."""
    from hyper_trainers.core import adapter

    def never(*args, **kwargs):
        raise AssertionError("the substrate was built")

    monkeypatch.setattr(adapter, "vivae_substrate", never)
    argv = ["--algo", "hypergp", "--set", "env.kwargs.sensor_grid=[2000, 2000]"]
    assert main([*argv, "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and not (tmp_path / "run").exists()
    assert "gives a substrate of 4 000 000 inputs and 9 neurons" in err[0]
    assert "for a population of 100 would need" in err[0]


def test_a_sensor_grid_too_large_is_refused_before_the_env_is_built(tmp_path, capsys, monkeypatch):
    """ViVAE's class says what an env of these arguments would be (its ``blueprint``): the
    2000 × 2000 grid is refused from it, without the 3.8 s and 660 MB of building the env's
    4 M sensors."""
    from hyper_trainers.evolution import prepare as experiment

    def never(*args, **kwargs):
        raise AssertionError("the env was built")

    monkeypatch.setattr(experiment, "make_env", never)
    argv = ["--algo", "hypergp", "--set", "env.kwargs.sensor_grid=[2000, 2000]"]
    line, peak = refused(argv, tmp_path, capsys)
    assert "gives a substrate of 4 000 000 inputs and 9 neurons" in line
    assert "for a population of 100 would need" in line and peak < 2**28


def test_a_blueprint_that_refuses_its_arguments_leaves_them_to_the_env(tmp_path, capsys):
    """A refused argument is the env's to name, in its own words, as before."""
    line, _ = refused(["--set", "env.kwargs.sensor_grid=[0, 5]"], tmp_path, capsys)
    assert "cannot create env 'ViVAE-Road-v0'" in line and "sensor_grid must be two" in line
    assert envs.env_blueprint("ViVAE-Road-v0", {"sensor_grid": [0, 5]}) is None
    assert envs.env_blueprint("CartPole-v1", {}) is None  # a class without the trait


@pytest.mark.parametrize("evaluator", ["serial", "process"])
def test_the_env_copies_own_memory_is_counted_alike_for_every_evaluator(
    tmp_path, capsys, monkeypatch, evaluator
):
    """ViVAE says what a copy holds (its arena's physics space, ~320 KiB): 1000 of them exceed a
    budget of 100 MiB that the networks alone fit, whichever evaluator would split them."""
    from hyper_trainers.core import limits
    from hyper_trainers.evolution import prepare as experiment

    monkeypatch.setattr(limits, "memory_budget", lambda: (100 * 2**20, "a test's budget"))
    argv = ["--algo", "hyperneat", "--pop-size", "1000", "--evaluator", evaluator]
    assert main([*argv, "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "for a population of 1 000 would need 3" in err[0], err
    assert not (tmp_path / "run").exists()
    # without the copies' own bytes the same population fits the budget
    real = experiment.env_traits
    monkeypatch.setattr(
        experiment, "env_traits", lambda env: dataclasses.replace(real(env), copy_nbytes=0)
    )
    assert (
        main(
            [
                *argv,
                "--set",
                "env.kwargs.max_episode_steps=2",
                "--generations",
                "1",
                "--out",
                str(tmp_path / "run"),
            ]
        )
        == 0
    )


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (
            ["--algo", "eshyperneat", "--set", "algorithm.activation_steps=1000000000"],
            "algorithm.activation_steps=1000000000 is above the limit of 1000",
        ),
        (
            ["--algo", "eshyperneat", "--set", "algorithm.iteration_level=100000"],
            "algorithm.iteration_level=100000 is above the limit of 998",
        ),
        (["--generations", "2000000000"], "generations=2000000000 is above the limit of"),
        (
            ["--set", "max_env_steps=10000000000000"],
            "max_env_steps=10000000000000 is above the limit of 1 000 000 000 000",
        ),
        (["--set", "env.episodes=100000"], "env.episodes=100000 is above the limit of 10 000"),
        (["--set", "env.max_steps=10000000000"], "env.max_steps=10000000000 is above the limit"),
        (["--algo", "hypergp", "--set", "algorithm.max_depth=50"], "max_depth=50 is above"),
        (
            ["--algo", "random", "--set", "algorithm.max_depth=50"],
            "algorithm.max_depth=50 is above the limit of 20",
        ),
        (["--algo", "ppo", "--timesteps", "10000000000000"], "timesteps=10000000000000 is above"),
        (
            ["--algo", "ppo", "--timesteps", "9", "--set", "algorithm.n_epochs=100000"],
            "algorithm.n_epochs=100000 is above the limit of 10 000",
        ),
        (
            ["--algo", "ppo", "--timesteps", "9", "--set", "algorithm.eval_episodes=100000"],
            "algorithm.eval_episodes=100000 is above the limit of 10 000",
        ),
        (
            ["--algo", "ppo", "--timesteps", "9", "--set", "algorithm.n_envs=100000"],
            "algorithm.n_envs=100000 is above the limit of 4096",
        ),
    ],
)
def test_counts_a_user_sets_are_bounded_in_one_line(tmp_path, capsys, argv, expected):
    """A count of work above its bound would run without end: refused before the run folder."""
    out = tmp_path / "run"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hyper-train: error: ")
    assert expected in err[0]
    assert not out.exists()


def test_the_python_api_bounds_generations():
    with pytest.raises(ConfigError, match="^generations=10{30} is above the limit of 1 000 000"):
        TrainConfig.from_dict({"generations": 10**30})
