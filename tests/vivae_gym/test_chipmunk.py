"""The free-motion step: arenas in which nothing can touch are stepped by our own loop, with the
bits a full ``cpSpaceStep`` gives, field by field; a chipmunk laid out otherwise steps in full."""

# pymunk.batch's ffi is chipmunk's C API, through which this test reads what a step changed
# pyright: reportPrivateImportUsage=false

from __future__ import annotations

import numpy as np
import pymunk.batch as pb
import pytest

from vivae_gym import chipmunk
from vivae_gym.robot import RobotSpec
from vivae_gym.scenario import load_scenario
from vivae_gym.vector_env import ViVAEVectorEnv
from vivae_gym.world import World

#: scenario → robots per arena: walls and fixed obstacles (road, paper, oval), crates (arena),
#: a team of four robots sharing an arena (convoy)
SCENARIOS = {"road": 1, "paper": 1, "oval": 1, "arena": 1, "convoy": 4}


def _episode(scenario: str, team_size: int, free_motion: bool, steps: int = 1000):
    """Everything a vector env of 16 robots reports, and its physics state, step by step, driven
    forwards by seeded actions so that robots run into walls, obstacles and each other."""
    envs = ViVAEVectorEnv(
        num_envs=16, scenario=scenario, team_size=team_size, max_episode_steps=750
    )  # episodes end and restart: arenas renewed mid-run
    envs.reset(seed=5)
    world = envs.simulation.world
    world.free_motion = free_motion
    rng = np.random.default_rng(11)
    record, full, collisions = [], [], 0
    for _ in range(steps):
        actions = (rng.uniform(-1, 1, (16, 2)) + 0.5).astype(np.float32)
        obs, reward, terminated, truncated, info = envs.step(actions)
        record += [obs, reward, terminated, truncated, info["x"], world.state.copy()]
        full.append(world._batch.full.copy())
        collisions += int(info["collisions"].sum())
    return record, np.array(full), collisions


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_free_motion_steps_every_arena_as_a_full_step_does(scenario):
    fast, full, collisions = _episode(scenario, SCENARIOS[scenario], True)
    slow, always, _ = _episode(scenario, SCENARIOS[scenario], False)
    assert always.all()
    assert 0.05 < full.mean() < 0.95  # both kinds of step were taken, often
    assert collisions > 0  # robots touched walls or obstacles: contacts came and went
    for a, b in zip(fast, slow, strict=True):
        assert np.asarray(a).tobytes() == np.asarray(b).tobytes()


def _fields(world: World) -> list[list[int]]:
    """The words a step may change, pointers left out: every cpBody's numbers (mass to
    transform, bias velocities), every space's settings, stamp and time step, every dynamic
    tree's stamp, its root's box and stamp."""
    out = []
    for body in world.bodies:
        words = pb.ffi.cast("uintptr_t *", body._body)
        out.append([words[i] for i in [*range(2, 23), 24, 25, 26]])
    for space in world.spaces:
        words = pb.ffi.cast("uintptr_t *", space._space)
        tree = pb.ffi.cast("uintptr_t *", words[chipmunk.SPACE_LAYOUT["dynamic_shapes"]])
        root = pb.ffi.cast("uintptr_t *", tree[chipmunk.TREE_LAYOUT["root"]])
        out.append([words[i] for i in (*range(9), 10, 11)])
        out.append([tree[chipmunk.TREE_LAYOUT["stamp"]], *(root[i] for i in range(1, 5)), root[6]])
    return out


def test_a_free_step_leaves_chipmunk_as_a_full_step_does():
    scenario = load_scenario("road")
    worlds = [World(scenario, 4, 1, RobotSpec()) for _ in range(2)]
    worlds[1].free_motion = False
    rng = np.random.default_rng(2)
    free_steps = 0
    for step in range(400):
        push = rng.uniform(-40, 40, (4, 3)) if step % 50 == 0 else None
        for world in worlds:
            if push is not None:  # new velocities now and then: towards walls, away, spinning
                world.state[:, 3:6] = push
            world.advance(1 / 60)
        free_steps += int((worlds[0]._batch.full == 0).sum())
        if step % 25 == 24:  # the counters free steps left behind, caught up
            worlds[0]._batch.catch_up()
            assert _fields(worlds[0]) == _fields(worlds[1])
        else:
            assert _fields(worlds[0])[: len(worlds[0].bodies)] == _fields(worlds[1])[:4]
    assert free_steps > 400


def test_a_chipmunk_laid_out_otherwise_steps_every_arena_in_full(monkeypatch):
    assert chipmunk.free_layout_matches()
    monkeypatch.setattr(chipmunk, "TREE_LAYOUT", {**chipmunk.TREE_LAYOUT, "root": 6})
    chipmunk.free_layout_matches.cache_clear()
    try:
        assert not chipmunk.free_layout_matches()
        envs = ViVAEVectorEnv(num_envs=4)
        envs.reset(seed=0)
        for _ in range(20):
            envs.step(np.full((4, 2), 0.5, np.float32))
            assert envs.simulation.world._batch.full.all()
    finally:
        monkeypatch.undo()
        chipmunk.free_layout_matches.cache_clear()


def test_a_renewed_arena_is_watched_anew():
    """A robot put back near where it stood and renewed, then driven out of its new tree leaf
    but not out of its old one: chipmunk reinserts its leaf, so this must be a full step."""
    worlds = [World(load_scenario("road"), 1, 1, RobotSpec()) for _ in range(2)]
    worlds[1].free_motion = False
    robot = np.array([0])
    for world in worlds:
        world.set_local_pose(robot, np.array([[300.0, 300.0]]), np.array([0.0]))
        world.write()
        world.advance(1 / 60)  # at rest: quiet, its leaf box 1.2 px around the robot's
        world.set_local_pose(robot, np.array([[301.0, 300.0]]), np.array([0.0]))
        world.write()
        world.settle(robot)
        world.renew(robot)  # the new leaf: 1.2 px around the robot at x = 301
        world.state[0, 3] = -102.0  # 1.7 px to the left: out of it, not out of the old one
        world.advance(1 / 60)
    assert worlds[0]._batch.full[0] == 1
    worlds[0]._batch.catch_up()
    assert _fields(worlds[0]) == _fields(worlds[1])
