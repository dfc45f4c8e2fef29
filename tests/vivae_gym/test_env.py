"""The Gymnasium contract of ViVAE-Road-v0: registration, checkers, seeding, pickling, errors."""

from __future__ import annotations

import dataclasses
import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import vivae_gym
from tests.vivae_gym.builders import scenario, surface
from vivae_gym import ViVAEEnv
from vivae_gym.config import ViVAEConfig


def rollout(env, seed, steps=200, action_seed=1):
    rng = np.random.default_rng(action_seed)
    observation, info = env.reset(seed=seed)
    trace = [observation.copy()]
    infos = [info]
    for _ in range(steps):
        observation, reward, terminated, truncated, info = env.step(
            rng.uniform(-1, 1, 2).astype(np.float32)
        )
        trace.append(observation.copy())
        infos.append(info)
    return np.array(trace), infos


def test_registered_on_import_and_idempotent():
    assert "ViVAE-Road-v0" in gym.registry
    spec = gym.spec("ViVAE-Road-v0")
    assert spec.max_episode_steps == 1000
    import importlib

    importlib.reload(vivae_gym)  # registering again must not warn or fail
    env = gym.make("ViVAE-Road-v0")
    assert isinstance(env.unwrapped, ViVAEEnv)


def test_make_with_module_prefix_in_a_fresh_interpreter():
    code = (
        "import gymnasium as gym; env = gym.make('vivae_gym:ViVAE-Road-v0'); "
        "o, i = env.reset(seed=0); print(o.shape, i['average_speed'])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "(15,) 0.0"


def test_gymnasium_env_checker_passes_without_warnings():
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(ViVAEEnv(), skip_render_check=True)
        check_env(ViVAEEnv(sensor_layout="vivae"), skip_render_check=True)


@pytest.mark.parametrize(
    "make",
    [
        lambda: gym.make("ViVAE-Road-v0"),
        lambda: ViVAEEnv(sensor_grid=(5, 9), scenario="paper"),
        lambda: ViVAEEnv(sensor_layout="vivae"),
    ],
    ids=["default", "grid-5x9", "vivae"],
)
def test_stable_baselines3_env_checker_says_nothing(make):
    sb3_env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_env_checker.check_env(make(), warn=True)
    assert [str(w.message) for w in caught] == []


def test_stable_baselines3_env_checker_says_nothing_about_the_vector_envs_spaces():
    """SB3 checks single envs; the native vector env's single spaces are the single env's, so
    the single env's silence covers them, and an env with them passes on its own too."""
    sb3_env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    envs = vivae_gym.ViVAEVectorEnv(num_envs=3)
    single = ViVAEEnv()
    assert envs.single_observation_space == single.observation_space
    assert envs.single_action_space == single.action_space
    assert envs.observation_space.shape == (3, 15)

    class FromVector(gym.Env):
        """Robot 0 of a vector env, as a single env with the vector env's single spaces."""

        observation_space, action_space = envs.single_observation_space, envs.single_action_space

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            observations, infos = envs.reset(seed=seed)
            return observations[0], {}

        def step(self, action):
            observations, rewards, terminated, truncated, _ = envs.step(np.stack([action] * 3))
            return observations[0], float(rewards[0]), bool(terminated[0]), bool(truncated[0]), {}

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_env_checker.check_env(FromVector(), warn=True)
    assert [str(w.message) for w in caught] == []


def test_spaces():
    env = ViVAEEnv(sensor_grid=(5, 9))
    # Flat, row-major: rings near to far, angles left to right; the grid's shape is on the env.
    assert env.observation_space == gym.spaces.Box(0, 1, (45,), np.float32)
    assert env.observation_grid == (5, 9)
    assert env.action_space == gym.spaces.Box(-1, 1, (2,), np.float32)
    assert env.sensor_polar.shape == (5, 9, 2)
    np.testing.assert_allclose(env.sensor_polar[0, :, 1], np.linspace(-np.pi / 2, np.pi / 2, 9))
    observation, _ = env.reset(seed=0)
    grid = observation.reshape(env.observation_grid)
    memory = env.simulation.memory[0]  # the probes, in the order of sensor_polar's cells
    np.testing.assert_array_equal(grid, memory.reshape(5, 9).astype(np.float32))
    vivae = ViVAEEnv(sensor_layout="vivae", rays=3)
    assert vivae.observation_space.shape == (6,)
    assert vivae.observation_grid == (2, 3)
    observation, _ = vivae.reset(seed=0)
    assert vivae.observation_space.contains(observation)


def test_same_seed_same_run_and_different_seed_different_start():
    options = dict(start="random", start_position_noise=5.0, start_heading_noise=0.3)
    a, infos_a = rollout(gym.make("ViVAE-Road-v0", **options), seed=7)
    b, infos_b = rollout(gym.make("ViVAE-Road-v0", **options), seed=7)
    np.testing.assert_array_equal(a, b)
    assert infos_a == infos_b
    _, infos_c = rollout(gym.make("ViVAE-Road-v0", **options), seed=8, steps=0)
    assert (infos_c[0]["x"], infos_c[0]["y"]) != (infos_a[0]["x"], infos_a[0]["y"])


def test_deterministic_without_jitter_regardless_of_seed():
    a, _ = rollout(gym.make("ViVAE-Road-v0"), seed=1)
    b, _ = rollout(gym.make("ViVAE-Road-v0"), seed=2)
    np.testing.assert_array_equal(a, b)


def test_pickle_round_trip_gives_the_same_episode():
    env = gym.make("ViVAE-Road-v0", sensor_grid=(2, 7), control="differential")
    clone = pickle.loads(pickle.dumps(env))
    assert clone.unwrapped.config == env.unwrapped.config
    a, _ = rollout(env, seed=3)
    b, _ = rollout(clone, seed=3)
    np.testing.assert_array_equal(a, b)


def test_episode_truncates_at_1000_and_mean_reward_is_average_speed():
    env = gym.make("ViVAE-Road-v0")
    env.reset(seed=0)
    rewards = []
    for step in range(1000):
        _, reward, terminated, truncated, info = env.step(np.array([0.6, 0.5], np.float32))
        rewards.append(reward)
        assert not terminated
        assert truncated == (step == 999)
    assert np.mean(rewards) == pytest.approx(info["average_speed"])
    assert 0.0 < info["average_speed"] < 0.96
    assert set(info) >= {"x", "y", "heading", "speed", "odometer", "average_speed"}


def test_road_speed_scale_is_the_top_speed_scale_times_50_over_48():
    def episode(scale):
        env = gym.make("ViVAE-Road-v0", scenario="paper", fitness_scale=scale)
        env.reset(seed=0)
        steps = [env.step(np.array([0.7, 0.4], np.float32)) for _ in range(300)]
        return np.array([s[1] for s in steps]), steps[-1][4]

    top, top_info = episode("top_speed")
    road, road_info = episode("road_speed")
    np.testing.assert_allclose(road, top * 50 / 48, rtol=1e-12)
    assert road_info["average_speed"] == pytest.approx(top_info["average_speed"] * 50 / 48)
    assert road_info["x"] == top_info["x"]  # the scale changes the unit, not the drive


@pytest.mark.parametrize("steps", [300, 2000])
def test_flat_out_on_road_is_one_on_the_road_speed_scale(steps):
    # a long straight road: full thrust straight ahead cruises at 48 px/s, 0.96 of top speed
    strip = scenario(100, 2000, [(50, 1990, 0.0)], [surface("road", (0, 0, 100, 2000))])
    for scale, cruise in [("top_speed", 0.96), ("road_speed", 1.0)]:
        env = ViVAEEnv(scenario=strip, control="differential", fitness_scale=scale)
        env.reset(seed=0)
        for _ in range(steps):
            _, reward, *_ = env.step(np.ones(2, np.float32))
        assert reward == pytest.approx(cruise, abs=1e-9)


def test_vector_env_takes_the_fitness_scale():
    single = ViVAEEnv(scenario="paper", fitness_scale="road_speed")
    vector = vivae_gym.ViVAEVectorEnv(3, scenario="paper", fitness_scale="road_speed")
    single.reset(seed=0)
    vector.reset(seed=0)
    for _ in range(50):
        _, r, *_ = single.step(np.array([1.0, 0.2], np.float32))
        _, rv, *_ = vector.step(np.tile(np.array([1.0, 0.2], np.float32), (3, 1)))
    assert rv.tolist() == [r] * 3


def test_terminate_on_collision():
    scn = scenario(100, 200, [(50, 30, 0.0)], [surface("road", (0, 0, 100, 200))])
    env = ViVAEEnv(scenario=scn, terminate_on_collision=True, control="differential")
    env.reset(seed=0)
    for _ in range(300):
        _, _, terminated, _, info = env.step(np.ones(2, np.float32))
        if terminated:
            break
    assert terminated and info["collisions"] == 1


def test_scenario_object_and_start_index():
    scn = scenario(300, 300, [(50, 50, 0.0), (200, 250, 1.0)], [surface("grass", (0, 0, 300, 300))])
    env = ViVAEEnv(scenario=scn, start=1)
    _, info = env.reset(seed=0)
    assert (info["x"], info["y"], info["heading"], info["start_index"]) == (200, 250, 1.0, 1)
    with pytest.raises(ValueError, match="start=2 but scenario 'test' has 2 start pose"):
        ViVAEEnv(scenario=scn, start=2)


def test_paper_starts_drives_as_paper_from_start_zero():
    """The extra start poses are alternatives, not robots: from pose 0 every observation,
    reward and info is the ``paper`` scenario's, bit for bit, single and vector env alike."""
    traces = [
        rollout(ViVAEEnv(scenario=name), seed=3, steps=600) for name in ("paper", "paper-starts")
    ]
    assert np.array_equal(traces[0][0], traces[1][0])
    assert traces[0][1] == traces[1][1]
    actions = np.random.default_rng(2).uniform(-1, 1, (400, 3, 2)).astype(np.float32)
    actions[:150] = (0.9, 1.0)  # up the right road, then anything
    ends = []
    for name in ("paper", "paper-starts"):
        envs = vivae_gym.ViVAEVectorEnv(3, scenario=name)
        envs.reset(seed=5)
        for action in actions:
            _, reward, *_, infos = envs.step(action)
        ends.append((reward.tolist(), infos["x"].tolist(), infos["collisions"].tolist()))
    assert ends[0] == ends[1]


def test_a_start_list_takes_the_pose_its_seed_picks_and_then_the_next():
    """A reset seeded s starts from start[s % n], later unseeded resets from the next entries
    in turn; a vector env's robot i (seeded s + i) starts as a single env seeded s + i, and its
    autoresets go on to the next pose; a copy goes on from where the original is."""
    import copy

    start = [13, 2, 7, 13]
    env = ViVAEEnv(scenario="paper-starts", start=start)
    poses = env.unwrapped.scenario.robots
    _, info = env.reset(seed=6)
    assert info["start_index"] == start[6 % 4] == 7
    pose = poses[7]
    assert [info["x"], info["y"]] == pytest.approx([pose.x, pose.y])
    assert np.exp(1j * info["heading"]) == pytest.approx(np.exp(1j * pose.heading))  # facing down
    assert [env.reset()[1]["start_index"] for _ in range(5)] == [13, 13, 2, 7, 13]
    branch = copy.deepcopy(env)
    assert branch.reset()[1]["start_index"] == env.reset()[1]["start_index"] == 13
    assert env.reset(seed=4)[1]["start_index"] == 13
    assert env.reset(seed=5)[1]["start_index"] == 2

    envs = vivae_gym.ViVAEVectorEnv(6, scenario="paper-starts", start=start, max_episode_steps=3)
    observations, infos = envs.reset(seed=101)
    for i in range(6):
        single = ViVAEEnv(scenario="paper-starts", start=start)
        observation, info = single.reset(seed=101 + i)
        assert infos["start_index"][i] == info["start_index"] == start[(101 + i) % 4]
        assert np.array_equal(observations[i], observation)
    for _ in range(4):  # three steps, then the autoreset step
        _, _, _, truncated, infos = envs.step(np.zeros((6, 2), np.float32))
    assert infos["start_index"].tolist() == [start[(102 + i) % 4] for i in range(6)]


def test_a_start_list_changes_nothing_else():
    """A list of one pose drives as that pose's index; the list draws nothing from np_random."""
    runs = []
    for start in (9, [9], (9, 9, 9)):
        env = ViVAEEnv(scenario="paper-starts", start=start, start_position_noise=3.0)
        trace, infos = rollout(env, seed=12, steps=100)
        runs.append((trace, [i["x"] for i in infos], env.unwrapped.np_random.random()))
    for other in runs[1:]:
        assert np.array_equal(runs[0][0], other[0]) and runs[0][1:] == other[1:]


@pytest.mark.parametrize(
    ("start", "error", "message"),
    [
        ([], ValueError, "a non-empty list of indices, got \\[\\]"),
        ([0, -1], ValueError, "got \\[0, -1\\]"),
        ([0, 1.0], TypeError, "got \\[0, 1.0\\]"),
        ([True], TypeError, "got \\[True\\]"),
        ([0, 15], ValueError, "start lists pose 15 but scenario 'paper-starts' has 15 start pose"),
        (list(range(10_001)), ValueError, "start lists 10001 start poses; at most 10000"),
    ],
)
def test_bad_start_lists_are_named(start, error, message):
    with pytest.raises(error, match=message):
        ViVAEEnv(scenario="paper-starts", start=start)


def test_a_start_list_takes_no_teams():
    with pytest.raises(ValueError, match="takes one robot per arena"):
        vivae_gym.ViVAEVectorEnv(4, scenario="convoy", team_size=2, start=[0, 2])
    with pytest.raises(ValueError, match="takes one robot per arena"):
        vivae_gym.parallel_env(scenario="convoy", start=[0])


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"sensor_grids": (3, 5)}, TypeError, "unknown ViVAE option.*sensor_grids"),
        ({"sensor_grid": (3, 0)}, ValueError, "sensor_grid must be two positive integers"),
        ({"sensor_grid": 5}, TypeError, "sensor_grid must be two positive integers"),
        ({"sensor_grid": ("3", "5")}, TypeError, "sensor_grid must be two positive integers"),
        ({"sensor_grid": None}, TypeError, "sensor_grid must be two positive integers"),
        ({"sensor_grid": (3, 5, 7)}, ValueError, "sensor_grid must be two positive integers"),
        ({"scenario": ""}, ValueError, r"^scenario name is empty \(''\): give a bundled"),
        ({"scenario": "  "}, ValueError, "scenario name is empty"),
        ({"sensor_radii": (40, 10)}, ValueError, "sensor_radii"),
        ({"sensor_layout": "lidar"}, ValueError, "sensor_layout must be one of"),
        ({"control": "tank"}, ValueError, "unknown control law 'tank'"),
        ({"start": "first"}, ValueError, "start must be"),
        ({"start_heading_noise": float("nan")}, ValueError, "start_heading_noise"),
        ({"render_mode": "ascii"}, ValueError, "render_mode must be one of"),
        ({"scenario": "no-such-track"}, ValueError, "no-such-track"),
        ({"fitness_scale": "road"}, ValueError, "fitness_scale must be one of"),
    ],
)
def test_bad_arguments_are_named(kwargs, error, message):
    with pytest.raises(error, match=message):
        ViVAEEnv(**kwargs)
    with warnings.catch_warnings():  # gym.make itself warns about an unknown render mode
        warnings.simplefilter("ignore")
        with pytest.raises(error, match=message):
            gym.make("ViVAE-Road-v0", **kwargs)


def test_bad_actions_are_refused():
    env = ViVAEEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(2,\)"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="action must be finite"):
        env.step(np.array([np.nan, 0.0]))
    # Out-of-range actions are clipped, not refused.
    env.step(np.array([5.0, -5.0]))


def test_reset_after_a_crash_replays_the_episode_exactly():
    # The first episode ends pressed against a wall; chipmunk's contact-correction velocity
    # must not leak into the next episode's first step.
    scn = scenario(100, 200, [(50, 30, 0.0)], [surface("road", (0, 0, 100, 200))])

    def episode(env):
        env.reset(seed=0)
        return [env.step(np.ones(2, np.float32))[4] for _ in range(120)]

    env = ViVAEEnv(scenario=scn, control="differential")
    fresh = episode(env)
    assert fresh[-1]["collisions"] >= 1
    for _ in range(2):
        assert episode(env) == fresh
    assert episode(ViVAEEnv(scenario=scn, control="differential")) == fresh


#: values of the wrong type for each option (None, bool for int, dict, list, string)
WRONG_TYPES = {
    "sensor_layout": [{"a": 1}, ["grid"], None, 3],
    "sensor_grid": [{"a": 1}, None, [3.0, 5], [True, 5], "3x5", [[3], [5]]],
    "sensor_radii": [{"a": 1}, None, ["15", 45], [True, 45.0], 30],
    "rays": [{"a": 1}, [5], None, True, "5", 5.0],
    "ray_length": [{"a": 1}, [50], None, True, "50"],
    "friction_distance": [{"a": 1}, [25], None, False, "25"],
    "control": [{"a": 1}, ["vivae"], None, 1],
    "start": [{"a": 1}, [0.0], None, True, 1.5],
    "start_position_noise": [{"a": 1}, [1.0], None, True, "1"],
    "start_heading_noise": [{"a": 1}, [1.0], None, True, "1"],
    "terminate_on_collision": [{"a": 1}, [True], None, 1, "yes"],
    "fitness_scale": [{"a": 1}, ["top_speed"], None, 1.0],
    "scenario_rules": [{"a": 1}, ["ours"], None, True],
}


def test_every_option_is_covered():
    assert set(WRONG_TYPES) == {f.name for f in dataclasses.fields(ViVAEConfig)}


@pytest.mark.parametrize(
    ("key", "value"), [(k, v) for k, values in WRONG_TYPES.items() for v in values]
)
def test_a_value_of_the_wrong_type_is_named(key, value):
    """A TypeError, as docs/environment.md's "Accepted values and limits" says of every value
    of the wrong type."""
    with pytest.raises(TypeError) as error:
        ViVAEConfig.from_kwargs(**{key: value})
    message = str(error.value)
    assert key.replace("scenario_rules", "scenario rules") in message, message
    assert "must be" in message or "choose one of" in message, message
    assert len(message.splitlines()) == 1


def test_the_docstring_says_how_to_list_the_scenarios():
    """``vivae_gym.SCENARIOS`` does not exist: the env's docstring names the function that does
    and lists what it returns."""
    doc = " ".join((ViVAEEnv.__doc__ or "").split())
    assert "vivae_gym.list_scenarios()" in doc and not hasattr(vivae_gym, "SCENARIOS")
    assert all(f'``"{name}"``' in doc for name in vivae_gym.list_scenarios())


@pytest.mark.parametrize(
    "options",
    [{}, {"sensor_grid": (4, 7)}, {"sensor_layout": "vivae", "rays": 7}, {"scenario": "arena"}],
)
def test_the_blueprint_has_the_envs_sizes_without_building_it(options):
    plan = ViVAEEnv.blueprint(**options)
    env = ViVAEEnv(**options)
    assert plan.observation_space.shape == env.observation_space.shape
    assert plan.action_space == env.action_space
    assert plan.sensor_polar.shape == env.sensor_polar.shape
    assert plan.observation_grid == env.observation_grid
    assert 0 < plan.copy_nbytes <= env.copy_nbytes and plan.scenario is env.scenario
    assert plan.unwrapped is plan


def test_the_blueprint_of_a_huge_grid_costs_nothing_and_checks_as_the_env():
    import tracemalloc

    tracemalloc.start()
    try:
        plan = ViVAEEnv.blueprint(sensor_grid=(2000, 2000))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert plan.observation_space.shape == (4_000_000,) and peak < 2**27  # Box's bounds only
    with pytest.raises(TypeError, match="sensor_grid must be two positive integers"):
        ViVAEEnv.blueprint(sensor_grid=None)
    with pytest.raises(ValueError, match="render_mode must be one of"):
        ViVAEEnv.blueprint(render_mode="ascii")


def test_a_batch_of_sensors_beyond_memory_is_refused_before_any_is_built(monkeypatch):
    from vivae_gym import memory, sensors

    def never(*args, **kwargs):
        raise AssertionError("sensors were built")

    monkeypatch.setattr(memory, "memory_budget", lambda: (2**30, "a test's budget"))
    monkeypatch.setattr(sensors.SurfaceGrid, "__init__", never)
    with pytest.raises(ValueError) as error:
        vivae_gym.ViVAEVectorEnv(100, sensor_grid=(300, 300))
    assert str(error.value) == (
        "100 robots of 90000 sensors each ('grid' layout) would need about 1.1 GiB, more than "
        "this process may allocate (a test's budget); use fewer envs or a smaller sensor_grid"
    )


def test_numpy_numbers_are_options_as_pythons():
    """numpy integers and floats count as Python's, as ``num_envs`` takes them."""
    config = ViVAEConfig(
        sensor_grid=(np.int64(3), np.int32(5)),
        sensor_radii=(np.float32(10), np.int64(40)),
        rays=np.int64(7),
        ray_length=np.float64(30),
        start=np.int64(0),
        start_position_noise=np.float32(0.5),
        terminate_on_collision=np.bool_(True),
    )
    assert config.sensor_grid == (3, 5) and type(config.sensor_grid[0]) is int
    assert config.sensor_radii == (10.0, 40.0) and type(config.rays) is int
    assert type(config.terminate_on_collision) is bool and type(config.start) is int
    env = ViVAEEnv(sensor_grid=np.array([3, 5]))
    assert env.observation_space.shape == (15,)
    assert config == ViVAEConfig(**config.to_dict())


def test_an_unhashable_fitness_scale_is_one_line_from_the_cli(tmp_path, capsys):
    from hyper_trainers.cli import main

    out = tmp_path / "run"
    argv = ["--set", "env.kwargs={fitness_scale: {a: 1}}", "--generations", "1", "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "fitness_scale must be one of ['top_speed', 'road_speed']" in err[0]
    assert "unhashable" not in err[0] and not out.exists()
