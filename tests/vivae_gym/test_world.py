"""The pymunk world: tiles, bodies, convex pieces, and the control laws it is driven by."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from tests.vivae_gym.builders import scenario, strip, surface
from vivae_gym.chipmunk import LAYOUT, check_layout
from vivae_gym.config import ViVAEConfig
from vivae_gym.control import CONTROL_LAWS, differential_control, get_control_law, vivae_control
from vivae_gym.robot import RobotSpec
from vivae_gym.scenario import load_scenario
from vivae_gym.simulation import Simulation
from vivae_gym.vector_env import ViVAEVectorEnv
from vivae_gym.world import World, convex_pieces


def test_free_motion_is_bit_identical_in_every_arena():
    sim = Simulation(strip("grass"), ViVAEConfig(), num_envs=64)
    sim.reset([np.random.default_rng(0)] * 64)
    rng = np.random.default_rng(3)
    for _ in range(300):
        action = rng.uniform(-1, 1, (1, 2))
        sim.step(np.repeat(action, 64, axis=0))
        assert (sim.position[:64] == sim.position[0]).all()
    assert len(sim.world.spaces) == 64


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


def _arena_env(scn, team: int, count: int, steps: int) -> ViVAEVectorEnv:
    return ViVAEVectorEnv(
        num_envs=count * team,
        scenario=scn,
        max_episode_steps=steps,
        team_size=team,
        control="differential",
        start="random",
        start_heading_noise=3.14,
    )


def _arena_trajectories(scn, team, first, count, steps, env=None, wheels_seed=0) -> np.ndarray:
    """(count, steps, …) every body's local pose per arena, for arenas ``first…`` of a batch:
    robots driving curves from random start poses and headings into crates, pucks and walls."""
    env = env or _arena_env(scn, team, count, steps)
    env.reset(seed=[100 + first + i for i in range(count)])
    wheels = [
        0.6 + 0.4 * np.abs(np.random.default_rng(first + i + 1000 * wheels_seed).uniform(-1, 1, 2))
        for i in range(count)
    ]
    actions = np.repeat(np.array(wheels, dtype=np.float32), team, axis=0)
    sim, n = env.simulation, env.num_envs
    out = []
    for _ in range(steps):
        env.step(actions)
        poses = np.column_stack((sim.position, sim.angle))
        out.append(np.concatenate((poses[:n].reshape(count, -1), poses[n:].reshape(count, -1)), 1))
    return np.stack(out, axis=1)


@pytest.mark.parametrize(
    ("team", "arenas", "steps", "chunks"), [(1, 50, 600, (25, 5, 1)), (4, 16, 400, (8, 5, 1))]
)
def test_an_arena_replays_bit_for_bit_however_the_batch_is_split(team, arenas, steps, chunks):
    """In one shared physics space these drifted apart (single robots: arena 2 from step 508
    in a batch of 50 against one of 25; teams of 4: from step 367) as chipmunk handed
    robot–crate contacts to its solver in an order that depended on the other arenas."""
    scn = load_scenario("arena")
    whole = _arena_trajectories(scn, team, 0, arenas, steps)
    assert np.ptp(whole[:, :, 3 * team :], axis=1).max() > 1  # crates and pucks were pushed
    for chunk in chunks:
        part = _arena_trajectories(scn, team, 0, chunk, steps)
        np.testing.assert_array_equal(part, whole[:chunk], err_msg=f"a chunk of {chunk}")
    alone = _arena_trajectories(scn, team, 2, 1, steps)
    np.testing.assert_array_equal(alone[0], whole[2])


@pytest.mark.parametrize(("team", "count", "steps"), [(1, 50, 1000), (4, 16, 800)])
def test_an_episode_replays_bit_for_bit_after_other_episodes_in_the_same_env(team, count, steps):
    """Evaluators keep their envs between generations: a reset must leave nothing of the
    episodes before it (chipmunk's tree, its pairs, its cached contacts). Before resets
    renewed an arena's index, one arena of the single-robot case drove differently."""
    scn = load_scenario("arena")
    fresh = _arena_trajectories(scn, team, 0, count, steps)
    env = _arena_env(scn, team, count, steps)
    for drivers in (1, 2):  # other drivers, then these again, in one env
        _arena_trajectories(scn, team, 0, count, steps, env, wheels_seed=drivers)
        again = _arena_trajectories(scn, team, 0, count, steps, env)
        np.testing.assert_array_equal(again, fresh, err_msg=f"after drivers {drivers}")


def test_every_arena_has_a_physics_space_of_its_own():
    scn = scenario(300, 300, [(50, 50, 0)], movable=[(100, 100, 40, 20)], pucks=[(200, 200, 22.5)])
    world = World(scn, 5000, 1, RobotSpec())  # more than the 4096 a shared space had room for
    assert len(world.spaces) == 5000
    assert all(len(space.bodies) == 3 for space in world.spaces)
    world.advance(1 / 60)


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


def test_a_chipmunk_laid_out_otherwise_is_refused_loudly():
    check_layout()  # this pymunk's cpBody is where LAYOUT says
    for field in LAYOUT:
        for shift in (-1, 1):
            wrong = {**LAYOUT, field: LAYOUT[field] + shift}
            with pytest.raises(RuntimeError, match="cpBody is not laid out as vivae_gym expects"):
                check_layout(wrong)


def test_more_arenas_than_memory_allows_is_a_clear_error_before_building(monkeypatch):
    from vivae_gym import memory

    monkeypatch.setattr(memory, "memory_budget", lambda: (2**30, "a test's budget"))
    with pytest.raises(ValueError) as error:
        World(scenario(300, 300, [(50, 50, 0)]), 100_000, 1, RobotSpec())
    assert str(error.value) == (
        "100000 independent arenas of scenario 'test' (a pymunk space each, ~334 KiB) would "
        "need about 31.9 GiB, more than this process may allocate (a test's budget); build "
        "fewer envs at once"
    )


def test_each_arena_counts_its_shapes_and_bodies():
    """A scenario's obstacles and pucks cost memory in every copy (measured 1.3 KiB a fixed
    shape, 3.5 KiB a puck): the copy's bytes grow with them."""
    empty = ViVAEVectorEnv(1, scenario(1000, 1000, [(500, 100, 0)])).copy_nbytes
    crowded = scenario(
        1000,
        1000,
        [(500, 100, 0)],
        fixed=[(20 + 30 * i, 400, 10, 10) for i in range(30)],
        pucks=[(25 + 30 * i, 600, 5) for i in range(30)],
    )
    assert ViVAEVectorEnv(1, crowded).copy_nbytes >= empty + 30 * 1300 + 30 * 3500
    assert ViVAEVectorEnv(1, "arena").copy_nbytes > ViVAEVectorEnv(1, "oval").copy_nbytes


ADDRESS_SPACE_CHILD = """
import resource, sys
import numpy as np
from vivae_gym import ViVAEVectorEnv
ViVAEVectorEnv(2, "arena").reset(seed=0)
used = next(int(l.split()[1]) * 1024 for l in open("/proc/self/status") if l.startswith("VmSize"))
hard = resource.getrlimit(resource.RLIMIT_AS)[1]
resource.setrlimit(resource.RLIMIT_AS, (used + 300 * 2**20, hard))
try:
    ViVAEVectorEnv(2000, "arena")
except ValueError as error:
    print(error)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_AS and /proc: Linux")
def test_arenas_beyond_the_address_space_limit_are_refused_not_a_segfault():
    """Under ``prlimit --as`` chipmunk's unchecked mallocs fail half-way through building the
    arenas (a segfault): the check counts what the process may still allocate, not a fixed
    cap. 2000 arena copies (~750 MiB) against 300 MiB of address space."""
    out = subprocess.run(
        [sys.executable, "-c", ADDRESS_SPACE_CHILD], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, (out.returncode, out.stderr[-500:])
    line = out.stdout.strip()
    assert line.startswith("2000 independent arenas of scenario 'arena' (a pymunk space each, ")
    assert "more than this process may allocate (" in line and "RLIMIT_AS of " in line
