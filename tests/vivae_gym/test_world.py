"""The pymunk world: tiles, bodies, convex pieces, and the control laws it is driven by."""

from __future__ import annotations

import numpy as np
import pytest

from tests.vivae_gym.builders import scenario, strip, surface
from vivae_gym.config import ViVAEConfig
from vivae_gym.control import CONTROL_LAWS, differential_control, get_control_law, vivae_control
from vivae_gym.robot import RobotSpec
from vivae_gym.simulation import Simulation
from vivae_gym.world import World, convex_pieces


def test_free_motion_is_bit_identical_in_every_tile():
    sim = Simulation(strip("grass"), ViVAEConfig(), num_envs=64)
    sim.reset([np.random.default_rng(0)] * 64)
    rng = np.random.default_rng(3)
    for _ in range(300):
        action = rng.uniform(-1, 1, (1, 2))
        sim.step(np.repeat(action, 64, axis=0))
        assert (sim.position[:64] == sim.position[0]).all()
    assert len(np.unique(sim.world.origins[:, 0])) > 1


def test_concave_obstacle_is_split_into_convex_pieces():
    u_shape = np.array(
        [(0, 0), (60, 0), (60, 100), (40, 100), (40, 20), (20, 20), (20, 100), (0, 100)], float
    )
    pieces = convex_pieces(u_shape)
    assert len(pieces) >= 3
    area = sum(
        0.5 * abs(np.dot(p[:, 0], np.roll(p[:, 1], -1)) - np.dot(np.roll(p[:, 0], -1), p[:, 1]))
        for p in pieces
    )
    assert area == pytest.approx(60 * 100 - 20 * 80, rel=0.01)
    square = u_shape[[0, 1, 2, 7]]
    assert len(convex_pieces(square)) == 1


def test_robot_cannot_drive_into_a_concave_obstacle():
    scn = scenario(200, 300, [(100, 280, 0.0)], [surface("road", (0, 0, 200, 300))])
    ring = np.array(
        [
            (60, 100),
            (140, 100),
            (140, 200),
            (120, 200),
            (120, 120),
            (80, 120),
            (80, 200),
            (60, 200),
        ],
        float,
    )
    from vivae_gym.scenario import Obstacle, Scenario

    scn = Scenario(
        scn.name, scn.width, scn.height, scn.robots, scn.surfaces, (Obstacle(False, (ring,)),)
    )
    sim = Simulation(scn, ViVAEConfig(control="differential"), 1)
    sim.reset([np.random.default_rng(0)])
    for _ in range(600):
        sim.step(np.ones((1, 2)))
    # It drives up into the U and stops at its inner wall (y = 120) + half a robot.
    assert sim.position[0, 1] == pytest.approx(126, abs=1.0)


def test_too_many_tiles_is_a_clear_error():
    with pytest.raises(ValueError, match="independent arenas .* do not fit"):
        World(scenario(16000, 16000, [(5, 5, 0)]), 5000, 1, RobotSpec())


def test_body_constants():
    scn = scenario(300, 300, [(50, 50, 0)], movable=[(100, 100, 40, 20)], pucks=[(200, 200, 22.5)])
    world = World(scn, 2, 1, RobotSpec())
    assert world.num_bodies == 2 + 2 * 2
    np.testing.assert_allclose(world.mass, [50, 50, 300, 100, 300, 100])
    np.testing.assert_allclose(world.angular_factor[:2], 1 / 6)
    assert world.angular_factor[2] == pytest.approx(1 - 4500 / (300 * 800 / 12))  # 0.775
    assert next(iter(world.bodies[3].shapes)).radius == 22  # phys2d's integer d/2


def test_vivae_control_law():
    action = np.array([[0.5, 0.9], [0.3, 0.3], [-1.0, -1.0], [1.0, 1.0]])
    thrust, turn = vivae_control(action, np.array([0.0, 25.0, 0.0, 60.0]), 50.0)
    np.testing.assert_allclose(thrust, [7.0, 3.0, 0.0, 10.0])
    np.testing.assert_allclose(turn, [10.0, -5.0, -10.0, 0.0])  # ties turn left; no turn at v_max


def test_differential_control_law():
    thrust, turn = differential_control(np.array([[1.0, -1.0], [-1.0, -1.0]]), np.zeros(2), 50.0)
    np.testing.assert_allclose(thrust, [0.0, -10.0])
    np.testing.assert_allclose(turn, [10.0, 0.0])  # a faster left wheel turns right (clockwise)


def test_control_law_registry():
    assert set(CONTROL_LAWS) == {"vivae", "differential"}
    with pytest.raises(ValueError, match=r"vivae_control: action must have shape \(N, 2\)"):
        vivae_control(np.zeros((4, 3)), np.zeros(4), 50.0)
    with pytest.raises(ValueError, match=r"previous_speed must have shape \(2,\)"):
        differential_control(np.zeros((2, 2)), np.zeros(3), 50.0)
    with pytest.raises(ValueError, match="unknown control law 'tank'"):
        get_control_law("tank")


def test_reverse_is_capped_at_top_speed():
    sim = Simulation(strip("none"), ViVAEConfig(control="differential"), 1)
    sim.reset([np.random.default_rng(0)])
    for _ in range(20):
        sim.step(np.array([[-1.0, -1.0]]))
    assert sim.info_of(0)["speed"] == pytest.approx(50.0)
    assert sim.position[0, 1] > 1150  # it went backwards (down the screen)


def test_thrust_adds_along_the_heading_capped_at_the_top_speed():
    from vivae_gym.robot import thrust_velocity

    rotation = complex(np.exp(0.3j))
    heading = -1j * rotation  # unit vector the robot faces

    def push(v: complex, thrust: float) -> complex:
        return complex(*thrust_velocity(v.real, v.imag, rotation, thrust, abs(v), 50.0))

    assert push(0j, 10.0) == pytest.approx(10 * heading)
    assert push(45 * heading, 10.0) == pytest.approx(50 * heading)  # only 5 px/s of headroom
    assert push(60 * heading, 10.0) == pytest.approx(50 * heading)  # past the cap: pulled back
    side = 30 * 1j * heading  # sliding sideways at 30 px/s: the push still follows the heading
    assert push(side, 10.0) == pytest.approx(side + 10 * heading)
    assert push(0j, -10.0) == pytest.approx(-10 * heading)  # reverse (differential law)
    # reverse thrust is capped by the same headroom |push| <= 50 - |v|, whatever the direction
    assert push(48 * heading, -10.0) == pytest.approx(46 * heading)
    assert push(-49 * heading, -10.0) == pytest.approx(-50 * heading)  # reverse cap
