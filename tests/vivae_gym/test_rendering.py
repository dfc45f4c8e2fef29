"""Tests for vivae_gym/rendering.py: pictures of hand-built arenas and frames, and the env path."""

from __future__ import annotations

import math
import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # before pygame opens any display

import gymnasium
import numpy as np
import pygame
import pytest

from tests.vivae_gym import builders
from tests.vivae_gym.builders import rect, surface
from vivae_gym import SURFACE_FRICTION, Scenario, ScenarioError, Surface, rendering
from vivae_gym.raster import friction_raster
from vivae_gym.rendering import (
    FIXED_FILL,
    HEADING_MARK,
    MOVABLE_FILL,
    NO_SURFACE_COLOUR,
    ROBOT_FILL,
    SENSOR_GRASS,
    SENSOR_ROAD,
    SURFACE_COLOURS,
    TRAIL,
    Renderer,
    render_trajectory,
    save_png,
)
from vivae_gym.simulation import Frame

ROAD = SURFACE_COLOURS["road"]
GRASS = SURFACE_COLOURS["grass"]


def rings_surface(kind: str, *rings: np.ndarray, fill_rule: str = "nonzero") -> Surface:
    return Surface(kind, SURFACE_FRICTION[kind], rings, fill_rule=fill_rule)


def arena2(**overrides) -> Scenario:
    """The original's arena2 layout, built by hand; ``overrides`` replace its parts."""
    roads = [(160, 50, 430, 40), (550, 90, 40, 330), (120, 320, 160, 40), (120, 50, 40, 270),
             (340, 320, 210, 40)]  # fmt: skip
    parts = {
        "robots": [(570, 440)],
        "surfaces": [surface("grass", (0, 0, 640, 480)), surface("road", *roads)],
        "fixed": [(90, 130, 80, 30), (110, 200, 80, 30), (270, 270, 80, 30)],
        **overrides,
    }
    return builders.scenario(640, 480, name="arena2", **parts)


def frame(
    x: float = 400.0,
    y: float = 200.0,
    angle: float = 0.0,
    steps: int = 0,
    probes=((0.0, 0.0),),
    readings=(0.0,),
    movables=(),
    pucks=(),
    others=(),
) -> Frame:
    """A hand-made frame; the default probe sits in a corner, out of the way."""
    return Frame(
        position=np.array([(x, y), *others], dtype=np.float64).reshape(-1, 2),
        angle=np.array([angle] + [0.0] * len(others)),
        probes=np.array(probes, dtype=np.float64).reshape(-1, 2),
        readings=np.array(readings, dtype=np.float64),
        rays=np.zeros((0, 2, 2)),
        ray_readings=np.zeros(0),
        movables=tuple(movables),
        pucks=np.array(pucks, dtype=np.float64).reshape(-1, 3),
        speed=12.5,
        average_speed=0.25,
        steps=steps,
    )


def pixel(image: np.ndarray, x: float, y: float, scale: float = 1.0) -> tuple[int, ...]:
    return tuple(int(v) for v in image[int(y * scale), int(x * scale)])


@pytest.fixture
def scenario() -> Scenario:
    return arena2()


@pytest.fixture
def renderer(scenario):
    renderer = Renderer(scenario, "rgb_array", 60)
    yield renderer
    renderer.close()


def default_env_or_skip(**kwargs):
    try:
        return gymnasium.make("ViVAE-Road-v0", **kwargs)
    except (ScenarioError, NotImplementedError) as exc:
        pytest.skip(f"the bundled default scenario does not load yet: {exc}")


# ------------------------------------------------------------------------- picture contract


@pytest.mark.parametrize("scale, size", [(1, (480, 640)), (2, (960, 1280)), (1.5, (720, 960))])
def test_rgb_array_is_uint8_of_the_scaled_arena_size(scenario, scale, size):
    renderer = Renderer(scenario, "rgb_array", 60, scale=scale)
    image = renderer.render(frame())
    assert image.shape == (*size, 3)
    assert image.dtype == np.uint8
    assert renderer.size == size[::-1]


@pytest.mark.parametrize("scale", [0.5, 0, -1, math.nan, "2", True])
def test_scale_below_one_or_not_a_number_is_refused(scenario, scale):
    with pytest.raises(ValueError, match="scale"):
        Renderer(scenario, "rgb_array", 60, scale=scale)


def test_unknown_render_mode_is_refused(scenario):
    with pytest.raises(ValueError, match="render_mode"):
        Renderer(scenario, "ansi", 60)


@pytest.mark.parametrize("scale", [1, 3])
def test_road_grass_and_obstacle_pixels_have_their_colours(scenario, scale):
    image = Renderer(scenario, "rgb_array", 60, scale=scale).render(frame())
    assert pixel(image, 300, 70, scale) == ROAD  # top road
    assert pixel(image, 570, 200, scale) == ROAD  # right road
    assert pixel(image, 400, 200, scale) != ROAD
    assert pixel(image, 300, 200, scale) == GRASS
    assert pixel(image, 130, 145, scale) == FIXED_FILL  # fixed obstacle over the left road
    assert pixel(image, 310, 285, scale) == FIXED_FILL


def test_background_matches_the_friction_raster_pixel_for_pixel(scenario):
    """At scale 1 the picture shows the surface the sensors read (the raster) at every pixel."""
    background = rendering.static_background(scenario, 1.0)
    fixed = np.zeros(friction_raster(scenario).shape, dtype=bool)
    for obstacle in scenario.obstacles:
        x0, y0 = obstacle.rings[0].min(axis=0).astype(int)
        x1, y1 = obstacle.rings[0].max(axis=0).astype(int)
        fixed[y0 - 1 : y1 + 2, x0 - 1 : x1 + 2] = True  # with the outline
    road = np.all(background == ROAD, axis=-1)
    grass = np.all(background == GRASS, axis=-1)
    cells = friction_raster(scenario)
    assert np.array_equal(road[~fixed], (cells == SURFACE_FRICTION["road"])[~fixed])
    assert np.array_equal(grass[~fixed], (cells == SURFACE_FRICTION["grass"])[~fixed])


def test_background_is_cached_per_scenario_and_scale(scenario):
    assert rendering.static_background(scenario, 1.0) is rendering.static_background(scenario, 1.0)
    assert rendering.static_background(scenario, 2.0).shape == (960, 1280, 3)
    assert not rendering.static_background(scenario, 1.0).flags.writeable


def test_holes_and_fill_rules_are_honoured():
    outer, inner = rect(20, 20, 160, 160), rect(60, 60, 80, 80)
    reversed_inner = inner[::-1]
    arena = builders.scenario(
        600,
        200,
        [(10, 10)],
        [
            surface("grass", (0, 0, 600, 200)),
            rings_surface("road", outer, inner, fill_rule="evenodd"),  # a hole
            rings_surface("sand", outer + (200, 0), inner + (200, 0)),  # nonzero, same winding
            rings_surface("water", outer + (400, 0), reversed_inner + (400, 0)),  # nonzero, hole
        ],
    )
    image = Renderer(arena, "rgb_array", 60).render(frame(x=300, y=195))
    assert pixel(image, 40, 100) == ROAD and pixel(image, 100, 100) == GRASS
    assert pixel(image, 240, 100) == SURFACE_COLOURS["sand"]
    assert pixel(image, 300, 100) == SURFACE_COLOURS["sand"]
    assert pixel(image, 440, 100) == SURFACE_COLOURS["water"] and pixel(image, 500, 100) == GRASS


def test_undrawn_ground_and_later_surfaces_on_top():
    arena = builders.scenario(
        200,
        100,
        [(10, 10)],
        [surface("road", (0, 0, 100, 100)), surface("target", (50, 0, 100, 100))],
    )
    image = Renderer(arena, "rgb_array", 60).render(frame(x=20, y=90))
    assert pixel(image, 25, 50) == ROAD
    assert pixel(image, 75, 50) == SURFACE_COLOURS["target"]
    assert pixel(image, 175, 50) == NO_SURFACE_COLOUR


# ------------------------------------------------------------------------- what a frame shows


def test_robot_is_drawn_where_the_frame_says_and_follows_it(renderer):
    first = renderer.render(frame(x=400, y=200))
    assert pixel(first, 400, 204) == ROBOT_FILL  # behind the heading mark
    assert pixel(first, 300, 204) == GRASS
    second = renderer.render(frame(x=300, y=200))
    assert pixel(second, 300, 204) == ROBOT_FILL
    assert pixel(second, 400, 204) != ROBOT_FILL


@pytest.mark.parametrize("angle, front", [(0.0, (0, -4)), (math.pi / 2, (4, 0)), (math.pi, (0, 4))])
def test_heading_mark_points_where_angle_says(renderer, angle, front):
    """Angle 0 faces up (-y), positive angles turn clockwise: pi/2 faces right."""
    image = renderer.render(frame(x=400, y=200, angle=angle))
    x, y = 400 + front[0], 200 + front[1]
    assert pixel(image, x, y) == HEADING_MARK
    assert pixel(image, 400 - front[0], 200 - front[1]) == ROBOT_FILL


def test_sensor_points_are_coloured_by_their_reading(renderer):
    image = renderer.render(frame(probes=[(300, 70), (300, 200)], readings=[0.0, 1.0]))
    assert pixel(image, 300, 70) == SENSOR_ROAD
    assert pixel(image, 300, 200) == SENSOR_GRASS


def test_rays_are_drawn_and_coloured_by_their_reading(renderer):
    rays = np.array([[(400, 150), (450, 150)], [(400, 250), (450, 250)]], dtype=np.float64)
    base = frame()
    shown = Frame(**{**base.__dict__, "rays": rays, "ray_readings": np.array([0.0, 0.8])})
    image = renderer.render(shown)
    clear, close = pixel(image, 445, 150), pixel(image, 405, 250)
    assert clear == rendering.RAY_CLEAR
    assert close[0] > 200 and close[1] < 150  # red: something 10 px away
    assert pixel(image, 445, 250) == rendering.RAY_CLEAR  # beyond the hit, only the reach


def test_movables_and_pucks_are_drawn_at_their_current_pose(renderer):
    box = rect(380, 120, 40, 20)
    image = renderer.render(frame(movables=[box], pucks=[(300, 260, 10)]))
    assert pixel(image, 400, 130) == MOVABLE_FILL
    assert pixel(image, 300, 260) == MOVABLE_FILL
    moved = renderer.render(frame(movables=[box + (0, 60)], pucks=[(330, 260, 10)]))
    assert pixel(moved, 400, 130) == GRASS and pixel(moved, 400, 190) == MOVABLE_FILL
    assert pixel(moved, 300, 260) == GRASS and pixel(moved, 330, 260) == MOVABLE_FILL


def test_other_robots_are_drawn_in_their_own_colour(renderer):
    image = renderer.render(frame(others=[(300, 200)]))
    assert pixel(image, 400, 204) == ROBOT_FILL
    assert pixel(image, 300, 204) == rendering.OTHER_ROBOT_FILL


def test_readout_box_darkens_the_top_left_corner(renderer):
    image = renderer.render(frame())
    assert sum(pixel(image, 2 + 6, 2 + 6)) < sum(GRASS)


def _trail_drawn_at(image: np.ndarray, x: float, y: float) -> bool:
    r, g, b = pixel(image, x, y)
    return r > GRASS[0] + 40 and b < GRASS[2]  # yellow blended onto the grass


def test_trail_follows_the_robot_and_is_cleared_on_reset(renderer):
    for x in range(250, 451, 10):  # along y = 200, over grass
        image = renderer.render(frame(x=x, y=200))
    assert _trail_drawn_at(image, 300, 200)
    renderer.reset()
    image = renderer.render(frame(x=450, y=200))
    assert pixel(image, 300, 200) == GRASS


def test_trail_is_cleared_when_the_step_count_goes_back(renderer):
    """A vector env autoresets without calling reset(): a new episode must not draw a jump."""
    for k, x in enumerate(range(250, 451, 10)):
        renderer.render(frame(x=x, y=200, steps=k + 1))
    image = renderer.render(frame(x=450, y=300, steps=0))
    assert pixel(image, 300, 200) == GRASS


def test_trail_fades_towards_its_oldest_end(renderer):
    for x in range(200, 501, 5):
        image = renderer.render(frame(x=x, y=200))
    old, new = pixel(image, 210, 200), pixel(image, 480, 200)
    assert new[0] - GRASS[0] > old[0] - GRASS[0] > 0


# ------------------------------------------------------------------------- modes and lifetime


def test_human_mode_draws_headless_into_a_window(scenario, monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    renderer = Renderer(scenario, "human", 1000)
    try:
        assert renderer.render(frame()) is None
        assert pygame.display.get_init()
        window = pygame.display.get_surface()
        # the arena, then the readout's band below it (the readout hides nothing of the arena)
        assert (
            window.get_size() == renderer.window_size == (640, 480 + renderer.readout.band_height)
        )
        assert tuple(window.get_at((400, 204)))[:3] == ROBOT_FILL
        assert 15 < renderer.readout.band_height < 40
    finally:
        renderer.close()
    assert not pygame.display.get_init()


def test_rgb_array_mode_never_opens_a_window(renderer):
    renderer.render(frame())
    assert pygame.display.get_surface() is None


def test_close_is_idempotent(scenario, monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    for mode in ("rgb_array", "human"):
        renderer = Renderer(scenario, mode, 1000)
        renderer.render(frame())
        renderer.close()
        renderer.close()
        with pytest.raises(RuntimeError, match="closed"):
            renderer.render(frame())


# ------------------------------------------------------------------------- trajectories, files


def test_render_trajectory_draws_the_whole_path_opaque(scenario):
    path = np.stack([np.linspace(250, 450, 100), np.full(100, 200.0)], axis=1)
    image = render_trajectory(scenario, path)
    assert image.shape == (480, 640, 3) and image.dtype == np.uint8
    assert pixel(image, 260, 200) == TRAIL  # no fading: the oldest part is as bright
    assert pixel(image, 440, 200) == TRAIL
    assert pixel(image, 350, 260) == GRASS


def test_render_trajectory_with_a_frame_draws_the_robot_and_a_scale(scenario):
    path = np.array([(300.0, 250.0), (400.0, 250.0)])
    image = render_trajectory(scenario, path, frame(x=400, y=200), scale=2)
    assert image.shape == (960, 1280, 3)
    assert pixel(image, 400, 204, scale=2) == ROBOT_FILL


def test_render_trajectory_without_frame_shows_movables_at_their_start():
    arena = arena2(movable=[(380, 120, 40, 20)], pucks=[(300, 260, 10)])
    image = render_trajectory(arena, np.zeros((0, 2)))
    assert pixel(image, 400, 130) == MOVABLE_FILL and pixel(image, 300, 260) == MOVABLE_FILL


def test_save_png_round_trips(tmp_path, renderer):
    image = renderer.render(frame())
    path = save_png(image, tmp_path / "picture.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    loaded = rendering.to_array(pygame.image.load(str(path)))
    assert np.array_equal(loaded, image)


def test_save_png_refuses_non_images(tmp_path):
    with pytest.raises(ValueError, match="uint8"):
        save_png(np.zeros((4, 4)), tmp_path / "x.png")


# ------------------------------------------------------------------------- through the envs


def test_env_renders_the_robot_at_its_info_position(scenario):
    env = gymnasium.make("ViVAE-Road-v0", scenario=scenario, render_mode="rgb_array")
    try:
        _, info = env.reset(seed=0)
        for _ in range(30):
            _, _, _, _, info = env.step(np.array([1.0, 0.9]))
        image = env.render()
        assert image.shape == (480, 640, 3) and image.dtype == np.uint8
        heading = info["heading"]
        # 4 px behind the centre, clear of the heading mark.
        x = info["x"] - 4 * math.sin(heading)
        y = info["y"] + 4 * math.cos(heading)
        assert pixel(image, x, y) == ROBOT_FILL
        renderer = env.unwrapped._renderer
        assert len(renderer.trail.points) == 1
        env.reset(seed=0)
        assert len(renderer.trail.points) == 0
    finally:
        env.close()
    env.close()


def test_default_env_renders_rgb_array():
    env = default_env_or_skip(render_mode="rgb_array")
    try:
        env.reset(seed=0)
        env.step(env.action_space.sample())
        scenario = env.unwrapped.scenario
        image = env.render()
        assert image.shape == (math.ceil(scenario.height), math.ceil(scenario.width), 3)
        assert image.dtype == np.uint8
    finally:
        env.close()


def test_vector_env_renders_one_picture_per_env(scenario):
    envs = gymnasium.make_vec(
        "ViVAE-Road-v0", num_envs=2, vectorization_mode="vector_entry_point", scenario=scenario,
        render_mode="rgb_array",
    )  # fmt: skip
    try:
        envs.reset(seed=0)
        envs.step(np.array([[1.0, 0.9], [0.9, 1.0]]))
        images = envs.render()
        assert len(images) == 2 and all(i.shape == (480, 640, 3) for i in images)
    finally:
        envs.close()


def test_render_scenario_draws_every_start_pose():
    two = arena2(robots=[(400, 200), (300, 200, math.pi)])
    image = rendering.render_scenario(two)
    assert pixel(image, 400, 204) == ROBOT_FILL
    assert pixel(image, 300, 196) == rendering.OTHER_ROBOT_FILL  # facing down: behind is up
    assert pixel(image, 300, 204) == HEADING_MARK
    assert pixel(image, 8, 8) == GRASS  # no readout
