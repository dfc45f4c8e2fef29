"""Sensors: the polar grid's geometry and readings, and the original's rays and probes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.vivae_gym.builders import scenario, surface
from vivae_gym.config import ViVAEConfig
from vivae_gym.sensors import SurfaceGrid, VivaeSensors, half_plane_angles, normalise_friction
from vivae_gym.simulation import Simulation


def place(sim: Simulation, x: float, y: float, angle: float) -> np.ndarray:
    """Teleport robot 0 and return its observation there."""
    sim.teleport(0, x, y, angle)
    return sim.observe()[0]


def test_half_plane_angles():
    np.testing.assert_allclose(np.degrees(half_plane_angles(5)), [-90, -45, 0, 45, 90])
    np.testing.assert_allclose(half_plane_angles(1), [0.0])


def test_grid_geometry():
    grid = SurfaceGrid((3, 5), (15.0, 45.0))
    np.testing.assert_allclose(grid.polar[:, 0, 0], [15, 30, 45])
    np.testing.assert_allclose(np.degrees(grid.polar[0, :, 1]), [-90, -45, 0, 45, 90])
    # Facing up (angle 0) at the origin, the middle probe of the far ring is 45 px up, the
    # rightmost of the near ring 15 px to the right.
    points = grid.probes(np.array([[0.0, 0.0]]), np.array([0.0]))[0].reshape(3, 5)
    assert points[2, 2] == pytest.approx(0 - 45j)
    assert points[0, 4] == pytest.approx(15 + 0j)
    # Turned a quarter clockwise (facing +x), ahead is +x and right is +y.
    points = grid.probes(np.array([[0.0, 0.0]]), np.array([math.pi / 2]))[0].reshape(3, 5)
    assert points[2, 2] == pytest.approx(45 + 0j)
    assert points[0, 4] == pytest.approx(0 + 15j)


def test_grid_reads_road_and_grass_and_keeps_readings_off_the_page():
    # Road on the left half, grass on the right, nothing drawn in a hole.
    scn = scenario(
        200,
        200,
        [(100, 100, 0.0)],
        [surface("road", (0, 0, 100, 200)), surface("grass", (100, 0, 100, 200))],
    )
    sim = Simulation(scn, ViVAEConfig(sensor_grid=(1, 3), sensor_radii=(20, 20)), 1)
    sim.reset([np.random.default_rng(0)])
    # left probe (80, 100) road, ahead (100, 80) grass (half-open: x = 100 is grass), right grass.
    np.testing.assert_array_equal(place(sim, 100, 100, 0.0), [0.0, 1.0, 1.0])
    # Near the top edge facing up: the ahead probe is off the page and keeps its last reading.
    np.testing.assert_array_equal(place(sim, 30, 10, 0.0), [0.0, 1.0, 0.0])
    # A robot starting with a probe off the page reads the original's initial friction 3.0.
    edge = scenario(200, 200, [(30, 10, 0.0)], [surface("road", (0, 0, 200, 200))])
    sim = Simulation(edge, ViVAEConfig(sensor_grid=(1, 3), sensor_radii=(20, 20)), 1)
    sim.reset([np.random.default_rng(0)])
    assert sim.observe()[0, 1] == pytest.approx(normalise_friction(3.0))


def test_original_sensor_readings_on_arena2(reference):
    from vivae_gym import load_scenario

    sim = Simulation(
        load_scenario(reference / "scenarios" / "arena2.svg"), ViVAEConfig(sensor_layout="vivae"), 1
    )
    # The original's readings at given poses, after a fresh reset each
    # (docs/fidelity.md#sensor-layout).
    table = [
        ((570, 440, 0), [0, 0, 0, 0, 0], [1, 1, 0, 1, 1]),
        ((570, 300, 0), [0, 0, 0, 0, 0], [1, 0, 0, 0, 1]),
        ((600, 60, 0), [0, 0, 0, 0, 0.1999], [0, 1, 1, 1, 1]),
        ((310, 320, 0), [0, 0.4242, 0.5999, 0.4442, 0], [1, 1, 1, 1, 1]),
        ((310, 320, math.pi / 2), [0.5999, 0.4442, 0, 0, 0], [1, 1, 1, 1, 1]),
        ((140, 240, 0), [0, 0.7070, 0.7998, 0.7270, 0], [1, 0, 0, 0, 1]),
        ((140, 240, math.pi), [0, 0, 0, 0, 0], [1, 0, 0, 0, 1]),
    ]
    for pose, distances, frictions in table:
        sim.reset([np.random.default_rng(0)])
        obs = place(sim, *pose)
        np.testing.assert_allclose(obs[:5], distances, atol=2e-4, err_msg=str(pose))
        np.testing.assert_allclose(obs[5:], frictions, atol=1e-6, err_msg=str(pose))


def test_rays_see_pucks_and_movable_obstacles():
    scn = scenario(
        300,
        300,
        [(150, 200, 0.0)],
        [surface("grass", (0, 0, 300, 300))],
        movable=[(140, 150, 20, 10)],
        pucks=[(100, 200, 7.5)],
    )
    sim = Simulation(scn, ViVAEConfig(sensor_layout="vivae"), 1)
    sim.reset([np.random.default_rng(0)])
    obs = sim.observe()[0]
    # Ahead: the obstacle's bottom face at y = 160 is 40 px away; left: the puck's edge 42.5 px.
    assert obs[2] == pytest.approx(1 - 40 / 50, abs=1e-3)
    assert obs[0] == pytest.approx(1 - 42.5 / 50, abs=0.02)  # the ray is offset 0.5 px
    assert obs[4] == 0.0  # nothing on the right within 50 px


def test_vivae_layout_spaces():
    sensors = VivaeSensors(rays=3)
    assert sensors.observation_space.shape == (6,)
    assert sensors.observation_space.low[3] == pytest.approx(normalise_friction(0.5))
    np.testing.assert_allclose(np.degrees(sensors.alpha), [-90, 0, 90])
