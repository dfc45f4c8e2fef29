"""Tests for vivae_gym/demo.py: the Quickstart CLI and its road follower."""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium
import numpy as np
import pygame
import pytest

from vivae_gym import demo, load_scenario
from vivae_gym.demo import RoadFollower
from vivae_gym.rendering import to_array

# The original's arena2 layout as an Inkscape-style SVG: the demo on a file path.
ARENA_SVG = """<?xml version="1.0" encoding="UTF-8"?>
<svg xmlns="http://www.w3.org/2000/svg" xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape"
     width="640" height="480">
  <rect inkscape:label="Grass" x="0" y="0" width="640" height="480" />
  <rect inkscape:label="Road" x="160" y="50" width="430" height="40" />
  <rect inkscape:label="Road" x="550" y="90" width="40" height="330" />
  <rect inkscape:label="Road" x="120" y="320" width="160" height="40" />
  <rect inkscape:label="Road" x="120" y="50" width="40" height="270" />
  <rect inkscape:label="Road" x="340" y="320" width="210" height="40" />
  <rect inkscape:label="FixedObstacle" x="90" y="130" width="80" height="30" />
  <rect inkscape:label="Robot" x="564" y="434" width="12" height="12" />
</svg>
"""


def decoded(path) -> np.ndarray:
    return to_array(pygame.image.load(str(path)))


def test_demo_writes_a_png_of_the_default_scenario(tmp_path, capsys):
    out = tmp_path / "d.png"
    assert demo.main(["--out", out, "--steps", "200"]) == 0
    road = load_scenario("road")
    image = decoded(out)
    assert image.shape == (int(road.height), int(road.width), 3)
    printed = capsys.readouterr().out
    assert "average speed" in printed and str(out) in printed


def test_demo_runs_a_scenario_file_with_a_scale_into_a_new_folder(tmp_path):
    svg = tmp_path / "arena2.svg"
    svg.write_text(ARENA_SVG)
    out = tmp_path / "pictures" / "arena.png"
    assert demo.main(["--scenario", svg, "--out", out, "--steps", "50", "--scale", "2"]) == 0
    assert decoded(out).shape == (960, 1280, 3)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--scenario", "no-such-arena"], "no-such-arena"),
        (["--steps", "0"], "--steps"),
        (["--scale", "0.5"], "--scale"),
        (["--out", "picture.jpg"], ".png"),
    ],
)
def test_bad_arguments_exit_2_with_a_message(tmp_path, capsys, argv, message):
    argv = ["--out", tmp_path / "d.png", *argv]
    with pytest.raises(SystemExit) as exit_info:
        demo.main(argv)
    assert exit_info.value.code == 2
    error = capsys.readouterr().err
    assert message in error
    assert not (tmp_path / "d.png").exists()


def test_a_bad_scenario_is_reported_in_one_line(tmp_path, capsys):
    broken = tmp_path / "broken.svg"
    broken.write_text("<svg")
    with pytest.raises(SystemExit) as exit_info:
        demo.main(["--scenario", broken, "--out", tmp_path / "d.png"])
    assert exit_info.value.code == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "broken.svg" in error


def test_the_follower_keeps_to_the_default_road():
    """The Quickstart's claim: a decent average speed, on the road rather than the grass."""
    episode = demo.run_episode("road", 1000, 0)
    assert episode.positions.shape == (1001, 2)
    assert episode.average_speed > 0.6  # grass alone tops out at 0.71 driving straight
    friction = load_scenario("road").friction_at(*episode.positions.T)
    assert np.mean(friction == 1.0) > 0.8


# ------------------------------------------------------------------------- the follower


def wheels_sum_and_turn(action: np.ndarray) -> tuple[float, float]:
    left, right = action
    return left + right, np.sign(right - left)


def test_follower_steers_towards_the_road_and_crawls_over_grass():
    follower = RoadFollower()
    road_right = np.ones((3, 5), dtype=np.float32)
    road_right[:, 3:] = 0.0
    turns = [wheels_sum_and_turn(follower(road_right))[1] for _ in range(20)]
    assert all(t > 0 for t in turns)
    grass = np.ones((3, 5), dtype=np.float32)
    thrust, _ = wheels_sum_and_turn(follower(grass))
    assert thrust == pytest.approx(follower.crawl)


def test_follower_drives_straight_on_average_on_a_straight_road():
    follower = RoadFollower()
    straight = np.ones((3, 5), dtype=np.float32)
    straight[:, 1:4] = 0.0
    actions = np.array([follower(straight) for _ in range(40)])
    thrust = actions.sum(axis=1)
    turns = np.sign(actions[:, 1] - actions[:, 0])
    assert np.all(thrust > 1.5)  # full thrust: l + r >= 0.42 already caps the speed on road
    assert abs(turns.mean()) <= 0.05  # left and right turns alternate


def test_follower_turns_away_when_stuck_and_forgets_it_on_reset():
    follower = RoadFollower(patience=5, recovery=10)
    straight = np.zeros((3, 5), dtype=np.float32)
    actions = [follower(straight, speed=0.0) for _ in range(8)]
    thrust, turn = wheels_sum_and_turn(actions[-1])
    assert thrust == pytest.approx(follower.crawl)  # backing off
    assert all(wheels_sum_and_turn(follower(straight, 0.0)) == (thrust, turn) for _ in range(5))
    follower.reset()
    assert wheels_sum_and_turn(follower(straight, speed=0.0))[0] > 1.5


def test_follower_reads_the_envs_flat_observation_as_its_grid():
    # docs/images/make_images.py hands it the env's observation as it comes: flat, row-major
    road_right = np.ones((3, 5), dtype=np.float32)
    road_right[:, 3:] = 0.0
    flat, grid = RoadFollower(), RoadFollower()
    for _ in range(10):
        np.testing.assert_array_equal(flat(road_right.ravel(), 30.0), grid(road_right, 30.0))
    wide = RoadFollower(grid=(2, 7))
    assert wide(np.zeros(14, dtype=np.float32)).shape == (2,)
    with pytest.raises(ValueError, match=r"grid=\(3, 5\).*shape \(14,\)"):
        RoadFollower()(np.zeros(14, dtype=np.float32))


def test_follower_drives_an_env_of_another_grid():
    env = gymnasium.make("ViVAE-Road-v0", sensor_grid=(2, 7))
    follower = RoadFollower(env.unwrapped.observation_grid)
    observation, info = env.reset(seed=0)
    for _ in range(50):
        observation, _, _, _, info = env.step(follower(observation, info["speed"]))
    env.close()
    assert info["odometer"] > 0
