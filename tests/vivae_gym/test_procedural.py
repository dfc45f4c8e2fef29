"""Generated road tracks: the generator, their validity, their SVG, atlases of them, the env."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest
from scipy import ndimage

import vivae_gym  # noqa: F401
from vivae_gym import ViVAEEnv, ViVAEVectorEnv
from vivae_gym.raster import friction_raster
from vivae_gym.robot import RobotSpec
from vivae_gym.scenario import NO_SURFACE, SURFACE_FRICTION, Obstacle, Pose, load_scenario
from vivae_gym.scenario.atlas import MAX_TRACKS, gutter_for, procedural_scenario
from vivae_gym.scenario.procedural import (
    ROBOT_SIZE,
    TrackConfig,
    draw_track,
    generate_track,
)
from vivae_gym.scenario.svg_writer import save_scenario, scenario_to_svg
from vivae_gym.scenario.track_check import track_problems

ROAD, GRASS = SURFACE_FRICTION["road"], SURFACE_FRICTION["grass"]


def same_scenario(a, b) -> bool:
    """Whether two scenarios hold the same data, bit for bit."""
    rings = lambda s: [r for x in (*s.surfaces, *s.obstacles) for r in x.rings]  # noqa: E731
    return (
        (a.width, a.height, a.robots) == (b.width, b.height, b.robots)
        and [s.kind for s in a.surfaces] == [s.kind for s in b.surfaces]
        and len(rings(a)) == len(rings(b))
        and all(np.array_equal(p, q) for p, q in zip(rings(a), rings(b), strict=True))
        and all(
            np.array_equal(p.points, q.points)
            for p, q in zip(a.centre_lines, b.centre_lines, strict=True)
        )
    )


# ------------------------------------------------------------------------------ the generator


def test_a_track_is_a_function_of_its_seed_and_config():
    # another config object with the same draws (only the attempts' bound differs): computed
    # afresh, not taken from the cache
    for seed in (0, 1, 12345, 2**63 - 1):
        first = generate_track(seed)
        again = generate_track(seed, TrackConfig(attempts=499))
        assert first is not again and same_scenario(first, again)
        assert np.array_equal(friction_raster(first), friction_raster(again))
    assert generate_track(3) is generate_track(3)  # cached: worker processes build envs often


def test_different_seeds_give_different_tracks():
    tracks = [generate_track(seed) for seed in range(20)]
    lengths = {round(t.centre_lines[0].length, 6) for t in tracks}
    assert len(lengths) == 20
    assert len({t.robots[0] for t in tracks}) == 20


def test_the_config_shapes_the_tracks():
    narrow = TrackConfig(road_width=(30.0, 30.0), obstacles=(0, 0), gap_probability=0.0)
    track = draw_track(5, narrow)
    assert track.road_width == 30.0 and not track.scenario.obstacles and not track.gaps
    gappy = TrackConfig(gap_probability=1.0, obstacles=(3, 3), on_road_probability=1.0)
    tracks = [draw_track(seed, gappy) for seed in range(5)]
    assert all(len(t.gaps) == 1 for t in tracks)
    assert sum(len(t.scenario.obstacles) for t in tracks) >= 10
    big = generate_track(1, TrackConfig(width=1000.0, height=800.0))
    assert (big.width, big.height) == (1000.0, 800.0)


def independent_check(track) -> None:
    """The track checked on the friction raster the simulator paints (not the check's masks)."""
    scenario = track.scenario
    raster = friction_raster(scenario)
    road = raster == ROAD
    _, pieces = ndimage.label(road)  # pyright: ignore[reportGeneralTypeIssues]
    assert pieces == max(1, len(track.gaps)), scenario.name
    line = scenario.centre_lines[0]
    points = np.array([line.point_at(a) for a in np.arange(0, line.length, 3.0)])
    cells = raster[points[:, 1].astype(int), points[:, 0].astype(int)]
    assert np.mean(cells == ROAD) > (0.9 if track.gaps else 0.99), scenario.name
    pose = scenario.robots[0]
    assert raster[int(pose.y), int(pose.x)] == ROAD
    ahead = (pose.x + 8 * math.sin(pose.heading), pose.y - 8 * math.cos(pose.heading))
    assert raster[int(ahead[1]), int(ahead[0])] == ROAD  # facing along the road, not off it
    assert np.all(raster != NO_SURFACE)


def test_every_track_of_many_seeds_is_valid():
    features = {"gaps": 0, "obstacles": 0, "widths": [], "lengths": []}
    for seed in range(60):
        track = draw_track(seed)
        assert track_problems(track) == []
        independent_check(track)
        features["gaps"] += len(track.gaps)
        features["obstacles"] += len(track.scenario.obstacles)
        features["widths"].append(track.road_width)
        features["lengths"].append(track.scenario.centre_lines[0].length)
    assert features["gaps"] >= 5 and features["obstacles"] >= 30
    assert min(features["widths"]) < 34 and max(features["widths"]) > 46
    assert max(features["lengths"]) - min(features["lengths"]) > 300


@pytest.mark.slow
def test_every_track_of_hundreds_of_seeds_is_valid():
    for seed in range(60, 360):
        track = draw_track(seed)
        assert track_problems(track) == []
        independent_check(track)


def test_the_check_finds_what_is_wrong():
    track = draw_track(4, TrackConfig(gap_probability=0.0, obstacles=(0, 0)))
    scenario = track.scenario
    assert track_problems(track) == []
    pose = scenario.robots[0]

    def broken(**changes):
        return dataclasses.replace(track, scenario=dataclasses.replace(scenario, **changes))

    off = broken(robots=(Pose(5.0, 5.0, pose.heading),))
    assert any("start is not on road" in p for p in track_problems(off))
    backwards = broken(robots=(Pose(pose.x, pose.y, pose.heading + math.pi),))
    assert any("face along" in p for p in track_problems(backwards))
    # a block across the whole road, 100 px ahead of the start
    x, y = scenario.centre_lines[0].point_at(100.0)
    block = np.array([[x - 40, y - 40], [x + 40, y - 40], [x + 40, y + 40], [x - 40, y + 40]])
    closed = broken(obstacles=(Obstacle(False, (block,), "block"),))
    assert any("closes the road" in p for p in track_problems(closed))
    at_start = np.array([[pose.x + 10, pose.y], [pose.x + 14, pose.y], [pose.x + 14, pose.y + 4]])
    crowded = broken(obstacles=(Obstacle(False, (at_start,), "pebble"),))
    assert any("within reach of the start" in p for p in track_problems(crowded))
    gap = dataclasses.replace(track, gaps=((10.0, 50.0),))  # a gap that is not there
    assert any(
        "in 1 pieces with 1 gap" in p or "gap is not grass" in p for p in track_problems(gap)
    )
    wide = dataclasses.replace(track, road_width=track.road_width + 6)
    assert any("wide" in p for p in track_problems(wide))
    cramped = dataclasses.replace(track, margin=track.margin + 200)
    assert any("margin" in p for p in track_problems(cramped))


def test_the_robot_size_is_the_robots():
    assert ROBOT_SIZE == RobotSpec().size


@pytest.mark.parametrize(
    ("changes", "error", "match"),
    [
        ({"road_width": (20.0, 40.0)}, ValueError, "twice the robot"),
        ({"road_width": (44.0, 40.0)}, ValueError, "low <= high"),
        ({"road_width": 40.0}, TypeError, "pair"),
        ({"min_turn_radius": 20.0}, ValueError, "half the widest road"),
        ({"width": 150.0}, ValueError, "too small"),
        ({"width": 20000.0}, ValueError, "16384"),
        ({"bends": (2, 5)}, ValueError, "bends"),
        ({"bends": (5.0, 6.0)}, TypeError, "integers"),
        ({"gap_probability": 1.5}, ValueError, "probability"),
        ({"margin": float("nan")}, ValueError, "finite"),
        ({"margin": "30"}, TypeError, "number"),
        ({"min_passage": 8.0}, ValueError, "min_passage"),
        ({"attempts": 0}, ValueError, "attempts"),
        ({"attempts": 2.5}, TypeError, "attempts"),
    ],
)
def test_a_bad_config_is_refused(changes, error, match):
    with pytest.raises(error, match=match):
        TrackConfig(**changes)


def test_a_config_is_plain_data():
    config = TrackConfig(road_width=(36.0, 44.0), obstacles=(1, 2))
    assert TrackConfig.from_dict(config.to_dict()) == config
    assert TrackConfig.from_dict({"road_width": [36, 44]}).road_width == (36.0, 44.0)
    with pytest.raises(TypeError, match="unknown track config key.*'lanes'"):
        TrackConfig.from_dict({"lanes": 2})
    with pytest.raises(ValueError, match="too tight"):
        generate_track(0, TrackConfig(min_grass=400.0, attempts=3))


@pytest.mark.parametrize(
    ("seed", "error"), [(-1, ValueError), (2**63, ValueError), ("3", TypeError), (True, TypeError)]
)
def test_a_bad_seed_is_refused(seed, error):
    with pytest.raises(error, match="track seed"):
        generate_track(seed)


# ------------------------------------------------------------------------------ the SVG


def test_a_track_written_as_svg_reads_back_to_the_same_raster(tmp_path):
    for seed in range(25):
        scenario = generate_track(seed)
        back = load_scenario(save_scenario(scenario, tmp_path / f"track-{seed}.svg"))
        assert np.array_equal(friction_raster(back), friction_raster(scenario)), seed
        assert [s.kind for s in back.surfaces] == [s.kind for s in scenario.surfaces]
        for a, b in zip(back.obstacles, scenario.obstacles, strict=True):
            assert np.array_equal(a.rings[0], b.rings[0]) and not a.movable
        assert np.array_equal(back.centre_lines[0].points, scenario.centre_lines[0].points)
        (pose,), (drawn,) = back.robots, scenario.robots
        assert math.isclose(pose.x, drawn.x, abs_tol=1e-9)
        assert math.isclose(pose.y, drawn.y, abs_tol=1e-9)
        assert math.isclose(pose.heading, drawn.heading, abs_tol=1e-12)


@pytest.mark.parametrize("name", ["road", "arena", "paper-starts", "oval", "convoy"])
def test_a_bundled_scenario_written_as_svg_reads_back_to_it(name):
    scenario = load_scenario(name)
    back = vivae_gym.scenario.parse_scenario(scenario_to_svg(scenario), f"{name}.svg")
    assert np.array_equal(friction_raster(back), friction_raster(scenario))
    assert len(back.pucks) == len(scenario.pucks) and len(back.robots) == len(scenario.robots)
    for a, b in zip(back.pucks, scenario.pucks, strict=True):
        assert (a.kind, a.radius) == (b.kind, b.radius) or math.isclose(a.radius, b.radius)
        assert math.isclose(a.x, b.x, abs_tol=1e-3) and math.isclose(a.y, b.y, abs_tol=1e-3)
    for a, b in zip(back.centre_lines, scenario.centre_lines, strict=True):
        assert np.array_equal(a.points, b.points)


# ------------------------------------------------------------------------------ atlases


def test_an_atlas_lays_the_tracks_out_in_walled_tiles():
    seeds = [3, 1, 4, 1, 5]
    atlas = procedural_scenario(seeds)
    assert len(atlas.tiles) == len(atlas.robots) == len(atlas.centre_lines) == 5
    raster = friction_raster(atlas)
    for k, (seed, tile) in enumerate(zip(seeds, atlas.tiles, strict=True)):
        track = generate_track(seed)
        x, y, w, h = (int(v) for v in tile)
        assert (w, h) == (640, 480)
        own = raster[y : y + h, x : x + w]
        assert np.mean(own == friction_raster(track)) > 0.9999  # the track, shifted
        pose = atlas.robots[k]
        assert (pose.x - x, pose.y - y, pose.heading) == pytest.approx(
            (track.robots[0].x, track.robots[0].y, track.robots[0].heading), abs=1e-9
        )
        assert atlas.tile_at(pose.x, pose.y) == tile
    painted = np.zeros(raster.shape, dtype=bool)
    for x, y, w, h in atlas.tiles:
        painted[int(y) : int(y + h), int(x) : int(x + w)] = True
    assert np.all(raster[~painted] == NO_SURFACE)  # the gutters: nothing to sense
    walls = [o for o in atlas.obstacles if o.element_id.startswith("gutter")]
    assert walls and all(min(np.ptp(o.rings[0], axis=0)) >= gutter_for(45.0) for o in walls)
    assert procedural_scenario([7]) is generate_track(7)  # a list of one is the track


def test_an_atlas_too_large_is_refused_before_any_track_is_drawn():
    with pytest.raises(ValueError, match="at most about"):
        procedural_scenario(list(range(100)))
    with pytest.raises(ValueError, match=f"at most {MAX_TRACKS}"):
        procedural_scenario(list(range(MAX_TRACKS + 1)))
    with pytest.raises(ValueError, match="empty"):
        procedural_scenario([])
    with pytest.raises(TypeError, match="integer or a list"):
        procedural_scenario("1, 2")


# ------------------------------------------------------------------------------ the env


def test_the_env_drives_a_track_by_seed():
    env = gym.make("ViVAE-Road-v0", scenario="procedural", track_seed=7)
    track = generate_track(7)
    assert env.get_wrapper_attr("scenario") is track
    _, info = env.reset(seed=0)
    assert (info["x"], info["y"]) == pytest.approx((track.robots[0].x, track.robots[0].y))
    default = gym.make("ViVAE-Road-v0", scenario="procedural")
    assert default.get_wrapper_attr("scenario") is load_scenario("procedural")


def test_an_episode_drives_the_track_its_seed_picks_in_any_env():
    seeds = [11, 12, 13, 14, 15]
    single = ViVAEEnv(scenario="procedural", track_seed=seeds)
    atlas = single.scenario
    plan = np.random.default_rng(0).uniform(-0.2, 1.0, (120, 6, 2)).astype(np.float32)
    expected = []
    for s in range(6):
        observation, info = single.reset(seed=s)
        assert info["start_index"] == s % 5
        assert atlas.tile_at(info["x"], info["y"]) == atlas.tiles[s % 5]
        trace = [observation]
        for action in plan[:, s]:
            trace.append(single.step(action)[0])
        expected.append(np.array(trace))
    # the same episodes in one batch of six, and split into two batches of three
    for chunks in ([6], [3, 3]):
        first = 0
        for n in chunks:
            vector = ViVAEVectorEnv(num_envs=n, scenario="procedural", track_seed=seeds)
            observations, _ = vector.reset(seed=first)
            traces = [observations]
            for action in plan[:, first : first + n]:
                traces.append(vector.step(action)[0])
            got = np.array(traces).transpose(1, 0, 2)
            for k in range(n):
                np.testing.assert_array_equal(got[k], expected[first + k])
            first += n


def test_the_tiles_gutter_is_wider_than_the_sensors_reach():
    far = ViVAEEnv(scenario="procedural", track_seed=[1, 2], sensor_radii=(15.0, 120.0))
    near = ViVAEEnv(scenario="procedural", track_seed=[1, 2])
    (x0, _, w, _), (x1, _, _, _) = far.scenario.tiles
    assert x1 - x0 - w > 120 and near.scenario.width < far.scenario.width


def test_an_atlas_renders_the_robots_own_tile():
    env = ViVAEEnv(scenario="procedural", track_seed=[1, 2, 3], render_mode="rgb_array")
    env.reset(seed=2)
    picture = env.render()
    assert picture is not None and picture.shape == (480, 640, 3)
    alone = ViVAEEnv(scenario="procedural", track_seed=3, render_mode="rgb_array")
    alone.reset(seed=0)
    same = np.all(picture == alone.render(), axis=2)
    assert same.mean() > 0.99  # the same track (but for the readout's numbers)
    env.close()
    alone.close()


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        ({"scenario": "road", "track_seed": 3}, TypeError, "options of scenario='procedural'"),
        ({"scenario": "procedural", "track_seed": -2}, ValueError, "track seed"),
        ({"scenario": "procedural", "track_seed": [1, "2"]}, TypeError, "track seed"),
        ({"scenario": "procedural", "track_seed": 2.0}, TypeError, "integer or a list"),
        ({"scenario": "procedural", "track_config": {"lanes": 2}}, TypeError, "'lanes'"),
        ({"scenario": "procedural", "track_config": 3}, TypeError, "TrackConfig"),
        ({"scenario": "procedural", "sensor_grid": (0, 3)}, ValueError, "sensor_grid"),
    ],
)
def test_bad_track_options_are_refused(options, error, match):
    with pytest.raises(error, match=match):
        ViVAEEnv(**options)
    with pytest.raises(error, match=match):
        ViVAEEnv.blueprint(**options)


def test_the_blueprint_of_a_list_of_tracks_is_its_atlas():
    plan = ViVAEEnv.blueprint(scenario="procedural", track_seed=[4, 5])
    assert plan.scenario is procedural_scenario([4, 5], gutter=gutter_for(45.0))
