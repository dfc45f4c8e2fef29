"""Several robots in one arena: the PettingZoo parallel env and the team vector env."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from pettingzoo.test import parallel_api_test, parallel_seed_test  # noqa: E402
from pettingzoo.utils import parallel_to_aec  # noqa: E402

import vivae_gym  # noqa: E402
from tests.vivae_gym.builders import scenario, surface  # noqa: E402
from vivae_gym import ViVAEVectorEnv, parallel_env  # noqa: E402
from vivae_gym.rendering import OTHER_ROBOT_FILL, ROBOT_FILL  # noqa: E402

#: Three robots close together among walls, a fixed and a movable obstacle and a puck, so
#: that they touch each other and everything else within a few dozen steps.
CROWD = scenario(
    240,
    180,
    [(60, 130, 0.0), (60, 70, math.pi), (120, 100, -math.pi / 2)],
    [surface("grass", (0, 0, 240, 180)), surface("road", (30, 30, 180, 40), (30, 30, 40, 120))],
    fixed=[(170, 100, 20, 20)],
    movable=[(90, 40, 30, 15)],
    pucks=[(120, 150, 7.5)],
    name="crowd",
)
NOISE = dict(start_position_noise=6.0, start_heading_noise=0.3)
#: Two robots facing each other 180 px apart on one straight road. They drive there with the
#: differential law: the ViVAE law turns left on equal wheels.
HEAD_ON = scenario(
    300,
    100,
    [(60, 50, math.pi / 2), (240, 50, -math.pi / 2)],
    [surface("grass", (0, 0, 300, 100)), surface("road", (0, 30, 300, 40))],
    name="head-on",
)
#: Two robots driving side by side; a block stands in the way of the first only.
WALLED = scenario(
    300,
    200,
    [(60, 50, math.pi / 2), (60, 150, math.pi / 2)],
    [surface("grass", (0, 0, 300, 200)), surface("road", (0, 0, 300, 200))],
    fixed=[(120, 30, 20, 40)],
    name="walled",
)


def plan(steps, n, seed=5):
    return np.random.default_rng(seed).uniform(-0.3, 1.0, (steps, n, 2)).astype(np.float32)


@pytest.mark.parametrize("layout", ["grid", "vivae"])
def test_one_robot_is_the_single_env_bit_for_bit(layout):
    options = dict(sensor_layout=layout, start="random", **NOISE)
    single = gym.make("ViVAE-Road-v0", scenario="road", max_episode_steps=40, **options)
    multi = parallel_env(scenario="road", max_episode_steps=40, **options)
    assert multi.possible_agents == ["robot_0"]
    assert multi.observation_space("robot_0") == single.observation_space
    assert multi.action_space("robot_0") == single.action_space
    assert multi.observation_grid == single.unwrapped.observation_grid
    np.testing.assert_array_equal(multi.sensor_polar, single.unwrapped.sensor_polar)
    for seed in (7, None):  # a seeded episode, then one that goes on drawing from the generator
        obs, info = single.reset(seed=seed)
        observations, infos = multi.reset(seed=seed)
        np.testing.assert_array_equal(observations["robot_0"], obs)
        assert infos["robot_0"] == info
        for action in plan(40, 1)[:, 0]:
            obs, reward, terminated, truncated, info = single.step(action)
            observations, rewards, terminations, truncations, infos = multi.step(
                {"robot_0": action}
            )
            np.testing.assert_array_equal(observations["robot_0"], obs)
            assert rewards["robot_0"] == reward and infos["robot_0"] == info
            assert (terminations["robot_0"], truncations["robot_0"]) == (terminated, truncated)
        assert truncated and multi.agents == []


@pytest.mark.parametrize("name", ["road", "paper", "convoy"])
def test_the_three_faces_report_the_same_average_speed_bits(name):
    """One formula (``vivae_gym.simulation.average_speed``) behind every face: for the same
    scenario, seed and actions, the single env (robot j from start pose j), the team vector
    env (one arena of every robot) and the parallel env report bit-identical average speeds."""
    steps, seed = 60, 4
    parallel = parallel_env(scenario=name)
    k = len(parallel.possible_agents)
    vector = ViVAEVectorEnv(num_envs=k, team_size="all", scenario=name)
    singles = [gym.make("ViVAE-Road-v0", scenario=name, start=j) for j in range(k)]
    parallel.reset(seed=seed)
    vector.reset(seed=seed)
    for single in singles:
        single.reset(seed=seed)
    actions = plan(steps, k, seed=9)
    for t in range(steps):
        _, _, _, _, infos = parallel.step({a: actions[t, j] for j, a in enumerate(agent_names(k))})
        _, _, _, _, info = vector.step(actions[t])
        alone = [single.step(actions[t, j])[4] for j, single in enumerate(singles)]
        # the same physics (the convoy's robots never meet in these steps) ...
        assert [i["odometer"] for i in alone] == info["odometer"].tolist()
        assert [infos[a]["odometer"] for a in agent_names(k)] == info["odometer"].tolist()
        # ... and the same bits of its measure
        speeds = info["average_speed"].tolist()
        assert [i["average_speed"] for i in alone] == speeds
        assert [infos[a]["average_speed"] for a in agent_names(k)] == speeds
    assert k == (4 if name == "convoy" else 1) and min(speeds) > 0.1
    assert not info["collisions"].any()


def agent_names(k):
    """The parallel env's agent names of a scenario of ``k`` robots."""
    return [f"robot_{j}" for j in range(k)]


def test_agents_spaces_and_infos_of_the_bundled_convoy():
    env = parallel_env(scenario="convoy")
    single = gym.make("ViVAE-Road-v0", scenario="convoy")
    assert env.possible_agents == ["robot_0", "robot_1", "robot_2", "robot_3"]
    observations, infos = env.reset(seed=0)
    poses = vivae_gym.load_scenario("convoy").robots
    for j, agent in enumerate(env.possible_agents):
        assert observations[agent] in single.observation_space
        assert env.observation_space(agent) == single.observation_space
        assert {"x", "y", "heading", "speed", "odometer", "average_speed", "collisions"} <= set(
            infos[agent]
        )
        assert (infos[agent]["x"], infos[agent]["y"]) == (poses[j].x, poses[j].y)
    assert env.max_episode_steps == 1000


@pytest.mark.parametrize("name", ["convoy", "arena1"])
def test_pettingzoo_api_seed_and_aec_tests(name, request):
    source = name
    if name == "arena1":
        source = request.getfixturevalue("reference") / "scenarios" / "arena1.svg"

    def make():
        return parallel_env(
            scenario=source, sensor_layout="vivae", max_episode_steps=30, start="random", **NOISE
        )

    env = make()
    assert env.max_num_agents == len(vivae_gym.load_scenario(source).robots) > 1
    parallel_api_test(env, num_cycles=40)
    parallel_seed_test(make)
    aec = parallel_to_aec(make())
    aec.reset(seed=1)
    steps = 0
    for agent in aec.agent_iter():
        _, _, terminated, truncated, _ = aec.last()
        aec.step(None if terminated or truncated else aec.action_space(agent).sample())
        steps += 1
    assert (
        steps == 30 * env.max_num_agents + env.max_num_agents
    )  # every robot, every step, then done


def test_a_team_replays_bit_for_bit_in_any_batch():
    steps, k = 120, 3
    actions = plan(steps, 3 * k)
    alone = parallel_env(scenario=CROWD, sensor_layout="vivae", start="random", **NOISE)
    observations, _ = alone.reset(seed=21)
    batch = ViVAEVectorEnv(
        num_envs=3 * k,
        team_size="all",
        scenario=CROWD,
        sensor_layout="vivae",
        start="random",
        **NOISE,
    )
    assert batch.team_size == k
    obs, info = batch.reset(seed=20)  # arenas seeded 20, 21, 22: robots 3..5 are arena 21's
    mine = slice(k, 2 * k)
    np.testing.assert_array_equal(obs[mine], np.stack(list(observations.values())))
    collisions = 0
    for t in range(steps):
        observations, rewards, _, _, infos = alone.step(
            {a: actions[t, k + j] for j, a in enumerate(alone.possible_agents)}
        )
        obs, reward, _, _, info = batch.step(actions[t])
        np.testing.assert_array_equal(obs[mine], np.stack(list(observations.values())))
        np.testing.assert_array_equal(reward[mine], list(rewards.values()))
        np.testing.assert_array_equal(info["x"][mine], [i["x"] for i in infos.values()])
        collisions = int(info["collisions"][mine].sum())
    assert collisions > 0  # the replay went through contacts


def test_team_sizes_resets_and_seeds_are_checked():
    with pytest.raises(ValueError, match="num_envs=5 is not a whole number of teams of 2"):
        ViVAEVectorEnv(num_envs=5, team_size=2, scenario=CROWD)
    with pytest.raises(ValueError, match="team_size=4 but scenario 'crowd' has 3 start pose"):
        ViVAEVectorEnv(num_envs=4, team_size=4, scenario=CROWD)
    with pytest.raises(ValueError, match="team_size and shared_arena exclude each other"):
        ViVAEVectorEnv(num_envs=4, team_size=2, scenario=CROWD, shared_arena=True)
    with pytest.raises(ValueError, match="team_size must be a positive integer, got 0"):
        ViVAEVectorEnv(num_envs=4, team_size=0, scenario=CROWD)
    with pytest.raises(ValueError, match="team_size must be a positive integer or 'all'"):
        ViVAEVectorEnv(num_envs=4, team_size="every", scenario=CROWD)
    envs = ViVAEVectorEnv(num_envs=6, team_size=3, scenario=CROWD)
    _, by_team = envs.reset(seed=[4, 9])
    _, by_robot = envs.reset(seed=[4, 4, 4, 9, 9, 9])
    np.testing.assert_array_equal(by_team["x"], by_robot["x"])
    assert by_team["start_index"].tolist() == [0, 1, 2, 0, 1, 2]
    with pytest.raises(ValueError, match="different seeds within a team of 3"):
        envs.reset(seed=[4, 4, 5, 9, 9, 9])
    with pytest.raises(ValueError, match=r"reset got 3 seeds for 6 envs \(2 teams of 3"):
        envs.reset(seed=[1, 2, 3])
    for _ in range(5):
        envs.step(np.ones((6, 2), np.float32))
    with pytest.raises(ValueError, match=r"whole teams of 3 robots; team\(s\) \[1\]"):
        envs.reset(options={"reset_mask": np.array([0, 0, 0, 1, 1, 0], bool)})
    _, info = envs.reset(options={"reset_mask": np.array([0, 0, 0, 1, 1, 1], bool)})
    assert (info["odometer"][:3] > 0).all() and (info["odometer"][3:] == 0).all()


def test_a_team_ends_together():
    envs = ViVAEVectorEnv(
        num_envs=4,
        team_size=2,
        scenario=WALLED,
        control="differential",
        max_episode_steps=150,
        terminate_on_collision=True,
    )
    envs.reset(seed=0)
    for _ in range(150):
        _, _, terminated, truncated, info = envs.step(np.ones((4, 2), np.float32))
        if terminated.any() or truncated.any():
            break
    # robot 0 of each arena hits the block, robot 1 touches nothing: yet both teams end
    assert info["collisions"].tolist() == [1, 0, 1, 0]
    assert terminated.tolist() == [True] * 4 and not truncated.any()


def test_two_robots_driven_at_each_other_see_each_other_and_collide():
    env = parallel_env(scenario=HEAD_ON, sensor_layout="vivae", control="differential")
    rays = env.simulation.sensors.num_probes
    ahead = rays // 2  # the straight-ahead distance ray
    observations, _ = env.reset(seed=0)
    assert all(observations[a][ahead] == 0 for a in env.agents)  # 180 px apart: out of reach
    full = {a: np.ones(2, np.float32) for a in env.agents}
    readings, speeds, collisions = [], [], []
    for _ in range(200):
        observations, _, _, _, infos = env.step(full)
        readings.append([observations[a][ahead] for a in env.possible_agents])
        speeds.append([infos[a]["speed"] for a in env.possible_agents])
        collisions.append([infos[a]["collisions"] for a in env.possible_agents])
    readings, speeds, collisions = map(np.array, (readings, speeds, collisions))
    hit = int(np.argmax(collisions.sum(axis=1) > 0))
    assert hit > 0 and (collisions[-1] >= 1).all()  # both counted the contact
    seen = np.argmax(readings > 0, axis=0)  # the first step each saw the other
    assert (seen > 0).all() and (seen < hit).all()
    closing = readings[seen.max() : hit]
    assert (np.diff(closing, axis=0) >= 0).all()  # nearer and nearer while they approach
    assert (readings[hit:] > 0.75).all()  # touching: the other fills the ray
    assert (speeds[hit - 5] > 40).all() and (speeds[-1] < 5).all()  # they stopped
    # a robot alone on the same road sees nothing the whole way
    solo = parallel_env(
        scenario=scenario(300, 100, [(60, 50, math.pi / 2)], HEAD_ON.surfaces),
        sensor_layout="vivae",
        control="differential",
    )
    solo.reset(seed=0)
    for _ in range(hit):
        observations, *_ = solo.step({"robot_0": np.ones(2, np.float32)})
        assert observations["robot_0"][ahead] == 0


def test_terminated_robot_is_parked_for_the_others():
    env = parallel_env(
        scenario=HEAD_ON, sensor_layout="vivae", control="differential", terminate_on_collision=True
    )
    env.reset(seed=0)
    for _ in range(200):
        actions = {a: np.ones(2, np.float32) for a in env.agents}
        _, _, terminations, _, _ = env.step(actions)
        if any(terminations.values()):
            break
    assert env.agents == [] and all(terminations.values())  # head on: both at once
    with pytest.raises(RuntimeError, match="every agent is done"):
        env.step({})
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"no action for live agent\(s\) \['robot_1'\]"):
        env.step({"robot_0": np.ones(2)})


def test_render_draws_every_robot_of_the_arena():
    env = parallel_env(scenario="convoy", render_mode="rgb_array")
    env.reset(seed=0)
    env.step({a: np.ones(2, np.float32) for a in env.agents})
    image = env.render()
    assert image.shape[2] == 3
    red = np.all(image == ROBOT_FILL, axis=-1).sum()
    blue = np.all(image == OTHER_ROBOT_FILL, axis=-1).sum()
    # robot_0 in red, the three others blue; each body is about 12 × 12 px less its outline
    assert 50 < red < 144 and 3 * 50 < blue < 3 * 144
    env.close()
    assert parallel_env(scenario="convoy").render() is None


def test_a_robot_that_hits_a_wall_is_parked_while_the_other_drives_on():
    env = parallel_env(scenario=WALLED, control="differential", terminate_on_collision=True)
    env.reset(seed=0)
    full = np.ones(2, np.float32)
    for _ in range(100):
        _, _, terminations, _, _ = env.step({a: full for a in env.agents})
        if terminations.get("robot_0"):
            break
    assert terminations == {"robot_0": True, "robot_1": False} and env.agents == ["robot_1"]
    parked = env.simulation.position[0].copy()
    for _ in range(20):
        _, _, _, _, infos = env.step({"robot_1": full})
    assert list(infos) == ["robot_1"] and infos["robot_1"]["speed"] > 40
    np.testing.assert_array_equal(env.simulation.position[0], parked)


def test_pickling_rebuilds_the_env_from_its_arguments():
    import pickle

    env = parallel_env(scenario="convoy", sensor_layout="vivae", max_episode_steps=7)
    copy = pickle.loads(pickle.dumps(env))
    assert copy.possible_agents == env.possible_agents and copy.max_episode_steps == 7
    first, _ = env.reset(seed=3)
    again, _ = copy.reset(seed=3)
    for agent in env.possible_agents:
        np.testing.assert_array_equal(first[agent], again[agent])


def test_human_render_mode_draws_through_pygame():
    env = parallel_env(scenario="convoy", render_mode="human", max_episode_steps=3)
    env.reset(seed=0)
    while env.agents:
        env.step({a: np.ones(2, np.float32) for a in env.agents})
    env.close()
