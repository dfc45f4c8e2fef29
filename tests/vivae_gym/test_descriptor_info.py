"""Behaviour descriptors of ViVAE (``info["tile_x"]``, ``["tile_y"]``, ``["road_share"]`` and
the ``descriptors`` trait): the position in the start's tile, the share of steps ending on road
(counted against the friction raster the robot drives on), the same bits from every face and
the lean info."""

from __future__ import annotations

import pickle
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np

import vivae_gym
from vivae_gym.scenario import Pose

ROAD = vivae_gym.SURFACE_FRICTION["road"]
NEW_KEYS = ("tile_x", "tile_y", "road_share")


def actions(steps: int, robots: int = 1, seed: int = 0) -> np.ndarray:
    """Forward driving with a slowly changing turn: the robot leaves the road and comes back."""
    turns = np.cumsum(np.random.default_rng(seed).normal(0, 0.08, (steps, robots)), axis=0)
    drive = np.stack([0.8 - np.clip(turns, -0.8, 0.8), 0.8 + np.clip(turns, -0.8, 0.8)], -1)
    return drive.astype(np.float32)


def inner(env: gym.Env | gym.vector.VectorEnv) -> Any:
    """The env under Gymnasium's wrappers (its own attributes typed as Any)."""
    return env.unwrapped


def drive(env: gym.Env, plan: np.ndarray, seed: int = 0) -> list[dict]:
    infos = [env.reset(seed=seed)[1]]
    infos += [env.step(a)[4] for a in plan]
    return infos


def standing(scenario: str, x: float, y: float) -> gym.Env:
    base = inner(gym.make("ViVAE-Road-v0", scenario=scenario)).scenario
    return gym.make("ViVAE-Road-v0", scenario=replace(base, robots=(Pose(x, y, 0.0),)))


def test_a_robot_standing_on_road_has_a_share_of_one_on_grass_zero():
    for (x, y), share in (((160.0, 60.0), 1.0), ((40.0, 40.0), 0.0)):
        env = standing("road", x, y)
        raster = inner(env).simulation.raster
        assert (raster[int(y), int(x)] == ROAD) == (share == 1.0)  # where it stands
        infos = drive(env, np.zeros((50, 2), np.float32))
        assert infos[0]["road_share"] == 0.0  # no step yet
        assert [i["road_share"] for i in infos[1:]] == [share] * 50


def test_the_share_counts_the_steps_ending_with_the_centre_on_road():
    """Counted independently from the friction raster at each step's reported position."""
    env = gym.make("ViVAE-Road-v0", scenario="road")
    raster = inner(env).simulation.raster
    infos = drive(env, actions(400, seed=3))
    on_road = np.cumsum([raster[int(i["y"]), int(i["x"])] == ROAD for i in infos[1:]])
    shares = [i["road_share"] for i in infos[1:]]
    assert shares == (on_road / np.arange(1, 401)).tolist()
    assert 0.1 < shares[-1] < 0.9  # it drove off the road and back on
    env.reset(seed=1)
    assert env.step(np.zeros(2, np.float32))[4]["road_share"] == 1.0  # a reset starts afresh


def test_the_final_position_is_the_tile_local_position():
    """On one track the page's position; on an atlas the position in the start's tile, so the
    descriptors of different tracks compare, within the declared ranges."""
    env = gym.make("ViVAE-Road-v0", scenario="road")
    last = drive(env, actions(200, seed=1))[-1]
    assert (last["tile_x"], last["tile_y"]) == (last["x"], last["y"])
    atlas = gym.make("ViVAE-Road-v0", scenario="procedural", track_seed=[4, 5, 6])
    tiles = inner(atlas).scenario.tiles
    ranges = inner(atlas).descriptors
    for seed in range(3):  # episode s drives track s % 3
        info = drive(atlas, actions(150, seed=seed), seed=seed)[-1]
        left, top, _, _ = tiles[seed]
        assert left > 0 or seed == 0
        assert (info["tile_x"], info["tile_y"]) == (info["x"] - left, info["y"] - top)
        for key in ("tile_x", "tile_y"):
            low, high = ranges[key]
            assert low <= info[key] <= high


def test_the_descriptors_trait_declares_the_ranges_and_progress_with_a_loop():
    road = inner(gym.make("ViVAE-Road-v0", scenario="road"))
    assert road.descriptors == {
        "tile_x": (0.0, 640.0),
        "tile_y": (0.0, 480.0),
        "road_share": (0.0, 1.0),
        "progress": (-1.0, 1.0),
    }
    arena = inner(gym.make("ViVAE-Road-v0", scenario="arena"))
    assert set(arena.descriptors) == set(NEW_KEYS)  # no centre line, no progress
    assert set(vivae_gym.parallel_env(scenario="arena").descriptors) == set(NEW_KEYS)


def test_every_face_and_the_lean_info_report_the_same_bits():
    plan = actions(130, robots=3, seed=7)
    envs = gym.make_vec(
        "ViVAE-Road-v0", num_envs=3, vectorization_mode="vector_entry_point",
        start_position_noise=20.0, start_heading_noise=0.5, max_episode_steps=100,
    )  # fmt: skip
    lean = gym.make_vec(
        "ViVAE-Road-v0", num_envs=3, vectorization_mode="vector_entry_point",
        start_position_noise=20.0, start_heading_noise=0.5, max_episode_steps=100,
    )  # fmt: skip
    inner(lean).select_info(list(NEW_KEYS))
    batch = [envs.reset(seed=10)[1]]
    lean.reset(seed=10)
    for a in plan:
        batch.append(envs.step(a)[4])
        thin = lean.step(a)[4]
        assert set(thin) == {*NEW_KEYS, *("_" + k for k in NEW_KEYS)}
        for key in NEW_KEYS:
            assert thin[key].tolist() == batch[-1][key].tolist()
    for robot in range(3):
        env = gym.make("ViVAE-Road-v0", start_position_noise=20.0, start_heading_noise=0.5)
        alone = drive(env, plan[:100, robot], seed=10 + robot)
        for key in NEW_KEYS:
            assert [b[key][robot] for b in batch[:101]] == [i[key] for i in alone]
        assert batch[101]["road_share"][robot] == 0.0  # the autoreset's step: a new episode
    parallel = vivae_gym.parallel_env()
    single = gym.make("ViVAE-Road-v0")
    parallel.reset(seed=3)
    single.reset(seed=3)
    for a in plan[:, 0]:
        ours, theirs = parallel.step({"robot_0": a})[4]["robot_0"], single.step(a)[4]
        assert [ours[k] for k in NEW_KEYS] == [theirs[k] for k in NEW_KEYS]


def test_a_copy_goes_on_with_the_same_share():
    env = gym.make("ViVAE-Road-v0")
    plan = actions(200, seed=2)
    drive(env, plan[:100])
    twin = pickle.loads(pickle.dumps(env))
    for a in plan[100:]:
        assert env.step(a)[4]["road_share"] == twin.step(a)[4]["road_share"]
