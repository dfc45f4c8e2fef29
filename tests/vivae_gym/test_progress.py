"""Progress along the centre line (``vivae_gym/progress.py``, ``info["progress"]``): the kernel
projects as :class:`CentreLine` does, to the bit; every face reports the same progress for the
same robot, through copies and resets; nothing else changes; scenarios without a loop have
none."""

from __future__ import annotations

import copy
import pickle
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import vivae_gym
from tests.vivae_gym import builders
from vivae_gym.progress import Progress
from vivae_gym.scenario import CentreLine, Pose

LOOPS = ("road", "oval", "paper")


def wiggle() -> CentreLine:
    """A 400-point loop whose buckets fill (its infield is near many segments at once)."""
    angle = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    radius = 200 + 30 * np.sin(5 * angle)
    return CentreLine(
        np.stack([400 + radius * np.cos(angle), 300 + 0.7 * radius * np.sin(angle)], 1)
    )


def probe_points(line: CentreLine, rng: np.random.Generator) -> np.ndarray:
    """Points everywhere: far off the grid, in the infield, on the vertices, midway along the
    segments, on a corner's bisector (equally near two segments) and just off the line."""
    lo, hi = line.points.min(axis=0), line.points.max(axis=0)
    span = hi - lo
    anywhere = rng.uniform(lo - 1.5 * span, hi + 1.5 * span, (20_000, 2))
    near = line.points[rng.integers(len(line.points), size=5000)] + rng.normal(0, 3, (5000, 2))
    middles = (line.points + np.roll(line.points, -1, axis=0)) / 2
    corner = line.points[0] + np.linspace(-40, 40, 81)[:, None] * np.array([1.0, 1.0])
    return np.concatenate([anywhere, near, line.points, middles, corner])


@pytest.mark.parametrize("line", [*LOOPS, "wiggle"])
def test_the_kernel_projects_every_point_as_the_centre_line_does(line):
    line = wiggle() if line == "wiggle" else builders.centre_line(line)
    xy = probe_points(line, np.random.default_rng(0))
    progress = Progress([line], len(xy))
    progress.start(xy, np.arange(len(xy)))
    arc, _ = line.project(xy)
    assert np.array_equal(progress.arc, arc)
    assert not progress.total.any() and not progress.line.any()


@pytest.mark.parametrize("line", [*LOOPS, "wiggle"])
def test_progress_along_a_path_is_the_centre_lines_to_the_bit(line):
    line = wiggle() if line == "wiggle" else builders.centre_line(line)
    rng = np.random.default_rng(1)
    paths = line.points[0] + np.cumsum(rng.normal(0, 4, (1500, 3, 2)), axis=0)  # 3 robots
    progress = Progress([line], 3)
    progress.start(paths[0], np.arange(3))
    for step in paths[1:]:
        progress.advance(step)
    expected = [line.progress(paths[:, r])[-1] for r in range(3)]
    assert progress.total.tolist() == expected
    moved = Progress([line], 3)  # a teleport moves the arc position, not the sum
    moved.start(paths[0], np.arange(3))
    moved.move(paths[-1], np.arange(3))
    assert not moved.total.any() and np.array_equal(moved.arc, line.project(paths[-1])[0])


def test_each_robot_takes_the_nearest_of_several_centre_lines():
    near, far = (
        builders.centre_line("paper"),
        CentreLine(builders.centre_line("paper").points + 500),
    )
    xy = probe_points(near, np.random.default_rng(2))
    progress = Progress([near, far], len(xy))
    progress.start(xy, np.arange(len(xy)))
    (arc_near, gap_near), (arc_far, gap_far) = near.project(xy), far.project(xy)
    on_far = gap_far < gap_near
    assert np.array_equal(progress.line, on_far.astype(int)) and 0 < on_far.sum() < len(xy)
    assert np.array_equal(progress.arc, np.where(on_far, arc_far, arc_near))


def drive(env: gym.Env, actions: np.ndarray) -> tuple[np.ndarray, list[dict]]:
    """Positions (the start first) and infos of an episode of ``actions``."""
    _, info = env.reset(seed=3)
    infos = [info]
    for action in actions:
        infos.append(env.step(action)[4])
    return np.array([(i["x"], i["y"]) for i in infos]), infos


def wander(steps: int, robots: int = 1, seed: int = 0) -> np.ndarray:
    """Mostly forward, turning either way: a route on and off the road."""
    rng = np.random.default_rng(seed)
    turns = np.repeat(rng.uniform(-0.6, 0.6, (steps // 25 + 1, robots)), 25, axis=0)[:steps]
    actions = np.stack([0.7 - turns, 0.7 + turns], axis=-1).astype(np.float32)
    return actions[:, 0] if robots == 1 else actions


@pytest.mark.parametrize("name", LOOPS)
def test_the_envs_progress_is_the_centre_lines_over_steps_and_unit(name):
    scenario = builders.with_centre_line(name)
    env = gym.make("ViVAE-Road-v0", scenario=scenario, fitness_scale="road_speed")
    positions, infos = drive(env, wander(400))
    unit = env.unwrapped.simulation.fitness_unit
    assert infos[0]["progress"] == 0.0
    for t in (1, 57, 400):
        expected = scenario.centre_lines[0].progress(positions[: t + 1])[-1] / (t * unit)
        assert infos[t]["progress"] == expected
    assert len({i["progress"] for i in infos}) > 100


def test_every_face_reports_the_same_progress_per_robot():
    scenario = builders.with_centre_line("paper")
    actions = wander(150, robots=3, seed=4)
    envs = gym.make_vec(
        "ViVAE-Road-v0", num_envs=3, vectorization_mode="vector_entry_point", scenario=scenario,
        start_position_noise=20.0, start_heading_noise=0.5, max_episode_steps=120,
    )  # fmt: skip
    _, info = envs.reset(seed=10)
    batch = [info["progress"].copy()]
    for a in actions:
        batch.append(envs.step(a)[4]["progress"].copy())
    for robot in range(3):
        env = gym.make("ViVAE-Road-v0", scenario=scenario, start_position_noise=20.0,
                       start_heading_noise=0.5)  # fmt: skip
        alone = [env.reset(seed=10 + robot)[1]["progress"]]
        alone += [env.step(a)[4]["progress"] for a in actions[:120, robot]]
        assert [b[robot] for b in batch[:121]] == alone
        assert batch[121][robot] == 0.0  # the autoreset's step: a new episode
    parallel = vivae_gym.parallel_env(scenario=scenario)
    _, infos = parallel.reset(seed=10)
    single = gym.make("ViVAE-Road-v0", scenario=scenario)
    assert infos["robot_0"]["progress"] == single.reset(seed=10)[1]["progress"] == 0.0
    for a in actions[:, 0]:
        ours = parallel.step({"robot_0": a})[4]["robot_0"]
        assert ours["progress"] == single.step(a)[4]["progress"]


@pytest.mark.parametrize("copier", [copy.deepcopy, lambda e: pickle.loads(pickle.dumps(e))])
def test_a_copy_goes_on_with_the_same_progress(copier):
    scenario = builders.with_centre_line("road")
    actions = wander(200, robots=2, seed=5)
    envs = gym.make_vec(
        "ViVAE-Road-v0", num_envs=2, vectorization_mode="vector_entry_point", scenario=scenario
    )
    envs.reset(seed=1)
    for a in actions[:100]:
        envs.step(a)
    twin = copier(envs)
    for a in actions[100:]:
        ours, theirs = envs.step(a)[4]["progress"], twin.step(a)[4]["progress"]
        assert ours.tolist() == theirs.tolist()
    env = gym.make("ViVAE-Road-v0", scenario=scenario)
    env.reset(seed=2)
    for a in actions[:100, 0]:
        env.step(a)
    twin_env = copier(env)
    for a in actions[100:, 0]:
        assert env.step(a)[4]["progress"] == twin_env.step(a)[4]["progress"]
    assert "tables" not in envs.unwrapped.simulation.progress.__getstate__()


def test_a_centre_line_changes_nothing_else():
    """Observations, rewards, ends and every other info entry, bit for bit, with and without
    the paper's centre line (collisions ending episodes, autoresets)."""
    lined = builders.with_centre_line("paper")
    plain = replace(lined, centre_lines=())
    runs = []
    for scenario in (plain, lined):
        envs = gym.make_vec(
            "ViVAE-Road-v0", num_envs=4, vectorization_mode="vector_entry_point",
            scenario=scenario, terminate_on_collision=True, start="random",
            start_heading_noise=1.0, max_episode_steps=90,
        )  # fmt: skip
        steps = [envs.reset(seed=7)]
        steps += [envs.step(a) for a in wander(300, robots=4, seed=6)]
        runs.append(steps)
    for without, with_line in zip(*runs, strict=True):
        info = dict(with_line[-1])
        assert info.pop("progress").shape == (4,) and info.pop("_progress").all()
        assert pickle.dumps((*without[:-1], without[-1])) == pickle.dumps((*with_line[:-1], info))


@pytest.mark.parametrize("name", ["arena"])
def test_a_scenario_without_a_loop_reports_no_progress(name):
    env = gym.make("ViVAE-Road-v0", scenario=name)
    assert "progress" not in env.reset(seed=0)[1]
    assert "progress" not in env.step(np.zeros(2, np.float32))[4]
    assert name in env.unwrapped.absent_info["progress"]
    envs = gym.make_vec("ViVAE-Road-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        scenario=name)  # fmt: skip
    envs.reset(seed=0)
    assert "progress" not in envs.step(np.zeros((2, 2), np.float32))[4]
    envs.unwrapped.select_info(["progress"])
    assert "progress" not in envs.step(np.zeros((2, 2), np.float32))[4]
    assert builders.with_centre_line("paper").centre_lines  # and one with a loop does
    assert not gym.make(
        "ViVAE-Road-v0", scenario=builders.with_centre_line("oval")
    ).unwrapped.absent_info


def test_circling_on_the_grass_makes_no_progress():
    scenario = replace(builders.with_centre_line("oval"), robots=(Pose(40.0, 40.0, 0.0),))
    env = gym.make("ViVAE-Road-v0", scenario=scenario)
    env.reset(seed=0)
    for _ in range(1000):
        info = env.step(np.array([0.1, 0.8], np.float32))[4]
    assert info["average_speed"] > 0.2 and abs(info["progress"]) < 0.01


def test_the_lean_info_reports_progress_as_the_full_one():
    scenario = builders.with_centre_line("road")
    envs = gym.make_vec("ViVAE-Road-v0", num_envs=3, vectorization_mode="vector_entry_point",
                        scenario=scenario)  # fmt: skip
    envs.reset(seed=0)
    envs.unwrapped.select_info(["progress"])
    for a in wander(50, robots=3):
        lean = envs.step(a)[4]
    assert set(lean) == {"progress", "_progress"}
    assert lean["progress"].tolist() == envs.unwrapped.current_info()["progress"].tolist()
