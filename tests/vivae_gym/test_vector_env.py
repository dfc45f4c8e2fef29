"""The batched env: robot i of a vector env is a single env seeded ``seed + i``, step for step."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import vivae_gym  # noqa: F401
from tests.vivae_gym.builders import scenario, surface
from vivae_gym import ViVAEEnv, ViVAEVectorEnv

#: A busy arena: surfaces, fixed and movable obstacles, a puck, several start poses.
BUSY = scenario(
    320,
    240,
    [(60, 200, 0.0), (250, 200, -0.5), (160, 120, 1.5)],
    [
        surface("grass", (0, 0, 320, 240)),
        surface("road", (40, 20, 40, 200), (40, 20, 240, 40)),
        surface("sand", (200, 100, 60, 60)),
    ],
    fixed=[(120, 150, 30, 30)],
    movable=[(50, 120, 30, 15)],
    pucks=[(250, 150, 7.5)],
    name="busy",
)
OPTIONS = dict(scenario=BUSY, start="random", start_position_noise=8.0, start_heading_noise=0.4)


def actions(steps, n, seed=5):
    # Mostly forward with a bias per robot, so robots hit walls, obstacles and the puck.
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.3, 1.0, (steps, n, 2)).astype(np.float32)


@pytest.mark.parametrize("layout", ["grid", "vivae"])
def test_vector_robot_equals_single_env_seeded_alike(layout):
    n, steps, seed = 6, 400, 11
    plan = actions(steps, n)
    envs = gym.make_vec(
        "ViVAE-Road-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        sensor_layout=layout,
        control="differential",
        **OPTIONS,
    )
    assert isinstance(envs.unwrapped, ViVAEVectorEnv)
    obs, infos = envs.reset(seed=seed)
    vector_obs, vector_x, vector_rewards = [obs], [infos["x"]], []
    for t in range(steps):
        obs, reward, terminated, truncated, infos = envs.step(plan[t])
        vector_obs.append(obs)
        vector_x.append(infos["x"])
        vector_rewards.append(reward)
    vector_obs, vector_x = np.array(vector_obs), np.array(vector_x)
    assert infos["collisions"].sum() > 0  # the comparison covered contacts
    for i in range(n):
        env = ViVAEEnv(sensor_layout=layout, control="differential", **OPTIONS)
        obs, info = env.reset(seed=seed + i)
        single_obs, single_x, single_rewards = [obs], [info["x"]], []
        for t in range(steps):
            obs, reward, _, _, info = env.step(plan[t, i])
            single_obs.append(obs)
            single_x.append(info["x"])
            single_rewards.append(reward)
        np.testing.assert_array_equal(vector_obs[:, i], np.array(single_obs))
        np.testing.assert_array_equal(vector_x[:, i], np.array(single_x))
        np.testing.assert_array_equal(np.array(vector_rewards)[:, i], single_rewards)


def test_an_episode_does_not_depend_on_its_position_in_the_batch():
    # Walls, fixed obstacles and pucks; a movable *polygon* is the documented exception (a
    # robot-polygon pair's orientation in chipmunk depends on the rest of the space).
    pucks_only = scenario(
        BUSY.width,
        BUSY.height,
        [(p.x, p.y, p.heading) for p in BUSY.robots],
        BUSY.surfaces,
        fixed=[(120, 150, 30, 30)],
        pucks=[(250, 150, 7.5), (65, 130, 7.5)],
    )
    options = dict(OPTIONS, scenario=pucks_only)
    plan = actions(300, 8, seed=9)
    big = ViVAEVectorEnv(num_envs=8, control="differential", **options)
    small = ViVAEVectorEnv(num_envs=3, control="differential", **options)
    big.reset(seed=100)
    small.reset(seed=105)  # the big batch's robots 5, 6, 7
    for t in range(300):
        _, _, _, _, big_info = big.step(plan[t])
        _, _, _, _, small_info = small.step(plan[t, 5:])
        np.testing.assert_array_equal(big_info["x"][5:], small_info["x"])
        np.testing.assert_array_equal(big_info["y"][5:], small_info["y"])
    assert big_info["collisions"][5:].sum() > 0
    moved = big.simulation.position[8:].reshape(8, 2, 2) != np.array([(250, 150), (65, 130)])
    assert moved.any()  # some robot pushed a puck


def test_next_step_autoreset_and_truncation():
    envs = ViVAEVectorEnv(num_envs=3, max_episode_steps=5, scenario=BUSY)
    first, _ = envs.reset(seed=0)
    go = np.ones((3, 2), np.float32)
    for _ in range(5):
        _, reward, terminated, truncated, info = envs.step(go)
    assert truncated.all() and not terminated.any() and (reward > 0).all()
    obs, reward, terminated, truncated, info = envs.step(go)
    np.testing.assert_array_equal(obs, first)  # the reset observation, not a moved one
    assert (reward == 0).all() and not truncated.any()
    assert (info["odometer"] == 0).all()
    _, reward, _, _, _ = envs.step(go)
    assert (reward > 0).all()


def test_reset_mask_resets_only_selected_envs():
    envs = ViVAEVectorEnv(num_envs=2, scenario=BUSY)
    envs.reset(seed=0)
    for _ in range(30):
        envs.step(np.ones((2, 2), np.float32))
    _, info = envs.reset(options={"reset_mask": np.array([True, False])})
    assert info["odometer"][0] == 0 and info["odometer"][1] > 0
    with pytest.raises(ValueError, match="reset_mask must be a boolean array of shape"):
        envs.reset(options={"reset_mask": np.array([True])})


def test_seed_list_and_spaces():
    envs = ViVAEVectorEnv(num_envs=4, **OPTIONS)
    assert envs.observation_space.shape == (4, 15)  # the single env's flat observations
    assert envs.single_observation_space == ViVAEEnv(**OPTIONS).observation_space
    assert envs.observation_grid == (3, 5)
    assert envs.action_space.shape == (4, 2)
    _, a = envs.reset(seed=[3, 4, 5, 6])
    _, b = envs.reset(seed=3)
    np.testing.assert_array_equal(a["x"], b["x"])
    with pytest.raises(ValueError, match="reset got 2 seeds for 4 envs"):
        envs.reset(seed=[1, 2])


def test_independent_envs_do_not_collide_but_a_shared_arena_does():
    same_start = dict(scenario=BUSY, start=0)
    apart = ViVAEVectorEnv(num_envs=2, **same_start)
    shared = ViVAEVectorEnv(num_envs=2, shared_arena=True, **same_start)
    for envs in (apart, shared):
        envs.reset(seed=0)
        envs.step(np.array([[1.0, 1.0], [0.2, 0.2]], np.float32))
    _, _, _, _, info = apart.step(np.zeros((2, 2), np.float32))
    assert info["collisions"].sum() == 0
    _, _, _, _, info = shared.step(np.zeros((2, 2), np.float32))
    assert info["collisions"].sum() > 0


def test_shared_arena_robots_see_each_other_with_rays():
    scn = scenario(
        300, 300, [(150, 150, 0.0), (150, 120, 0.0)], [surface("grass", (0, 0, 300, 300))]
    )
    shared = ViVAEVectorEnv(
        num_envs=2, scenario=scn, shared_arena=True, sensor_layout="vivae", start="random"
    )
    obs, info = shared.reset(seed=[0, 1])
    first_pose = [i for i in range(2) if info["start_index"][i] == 0]
    if first_pose and 1 in info["start_index"]:
        ahead = obs[first_pose[0], 2]  # the straight-ahead ray of the lower robot
        assert ahead == pytest.approx(1 - 24 / 50, abs=0.02)  # the other's face is 24 px away


def test_bad_vector_arguments():
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        ViVAEVectorEnv(num_envs=0)
    envs = ViVAEVectorEnv(num_envs=2, scenario=BUSY)
    with pytest.raises(RuntimeError, match="reset"):
        envs.step(np.zeros((2, 2)))
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must have shape \(2, 2\)"):
        envs.step(np.zeros((3, 2)))


def test_vector_render_trails_restart_with_their_env():
    envs = ViVAEVectorEnv(num_envs=2, scenario=BUSY, render_mode="rgb_array")
    envs.reset(seed=0)
    for _ in range(5):
        envs.step(np.ones((2, 2), np.float32))
        frames = envs.render()
    assert len(frames) == 2 and frames[0].shape == (240, 320, 3)
    assert all(len(r.trail.points) == 5 for r in envs._renderers)
    envs.reset(options={"reset_mask": np.array([False, True])})
    assert [len(r.trail.points) for r in envs._renderers] == [5, 0]
    envs.close()


def test_select_info_reports_only_the_chosen_keys_with_the_same_values():
    n, steps = 5, 120
    plan = actions(steps, n, seed=8)
    full = ViVAEVectorEnv(num_envs=n, max_episode_steps=50, **OPTIONS)
    lean = ViVAEVectorEnv(num_envs=n, max_episode_steps=50, **OPTIONS)
    lean.select_info(["average_speed", "not_a_key"])
    _, info_full = full.reset(seed=3)
    _, info_lean = lean.reset(seed=3)
    assert set(info_lean) == {"average_speed", "_average_speed"}
    for t in range(steps):
        obs_f, r_f, te_f, tr_f, info_full = full.step(plan[t])
        obs_l, r_l, te_l, tr_l, info_lean = lean.step(plan[t])
        np.testing.assert_array_equal(obs_l, obs_f)
        np.testing.assert_array_equal(r_l, r_f)
        np.testing.assert_array_equal(tr_l, tr_f)
        np.testing.assert_array_equal(info_lean["average_speed"], info_full["average_speed"])
        np.testing.assert_array_equal(info_lean["_average_speed"], info_full["_average_speed"])
    lean.select_info(())
    assert lean.step(plan[0])[4] == {}
    info_full = full.step(plan[0])[4]
    now = lean.current_info(["average_speed"])
    assert set(now) == {"average_speed", "_average_speed"}
    np.testing.assert_array_equal(now["average_speed"], info_full["average_speed"])
    for key, value in lean.current_info().items():
        np.testing.assert_array_equal(value, info_full[key])
    lean.select_info(None)  # back to the full info
    assert set(lean.step(plan[0])[4]) == set(full.step(plan[0])[4])
