"""The batched model against the original simulator's measured behaviour
(docs/fidelity.md#reference-runs)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.vivae_gym.builders import scenario, strip, surface
from vivae_gym.config import ViVAEConfig
from vivae_gym.simulation import Simulation


def drive(sim: Simulation, action, steps: int) -> list[dict]:
    infos = []
    actions = np.tile(np.asarray(action, float), (sim.num_envs, 1))
    for _ in range(steps):
        sim.step(actions)
        infos.append(sim.info_of(0))
    return infos


def fresh(scn, **options) -> Simulation:
    sim = Simulation(scn, ViVAEConfig(**options), num_envs=1)
    sim.reset([np.random.default_rng(0)])
    return sim


@pytest.mark.parametrize(
    ("kind", "speeds", "settle"),
    [
        ("road", [9.6, 18.816, 27.663, 36.157, 44.311, 48.0, 48.0], 48.0),
        ("grass", [7.8], 35.4545),
        ("none", [10, 20, 30, 40, 50, 50], 50.0),
    ],
)
def test_straight_run_speeds_match_the_original(kind, speeds, settle):
    # Full thrust, no turn: the differential law with both wheels at 1 is accelerate(10).
    sim = fresh(strip(kind), control="differential")
    infos = drive(sim, (1.0, 1.0), 1000)
    got = [i["speed"] for i in infos[: len(speeds)]]
    np.testing.assert_allclose(got, speeds, atol=2e-3)
    assert infos[-1]["speed"] == pytest.approx(settle, abs=1e-3)
    assert infos[-1]["x"] == pytest.approx(50.0, abs=1e-9)  # no sideways drift


def test_road_straight_run_odometer_and_fitness():
    sim = fresh(strip("road"), control="differential")
    infos = drive(sim, (1.0, 1.0), 1000)
    # The original: odometer 798.273 px, AverageSpeed 0.79747566 px/step over 1001 steps
    # (phys2d computes in float32, hence the tolerance).
    assert infos[-1]["odometer"] == pytest.approx(798.273, abs=5e-3)
    assert infos[-1]["odometer"] / 1001 == pytest.approx(0.79747566, abs=5e-6)
    assert infos[-1]["average_speed"] == pytest.approx(infos[-1]["odometer"] / 1000 / (50 / 60))


def test_rotation_only_matches_the_original():
    # No thrust (l + r < 0) and r > l: the turn is +10 rad/s at standstill.
    sim = fresh(strip("road"))
    infos = drive(sim, (-1.0, -0.5), 1000)
    assert infos[-1]["odometer"] == 0.0
    assert infos[0]["heading"] == pytest.approx(0.027778, abs=1e-6)
    # ω_k = 2 (1 - 6^-k) rad/s, so θ_K = K/30 - (1 - 6^-K)/150; the original logged 33.3265.
    assert sim.angle[0] == pytest.approx(1000 / 30 - 1 / 150, abs=1e-9)
    assert sim.angle[0] == pytest.approx(33.3265, abs=1e-3)


def test_ties_turn_left():
    sim = fresh(strip("road"))
    drive(sim, (-1.0, -1.0), 10)
    assert sim.angle[0] < 0


def test_constant_outputs_on_arena2_match_the_original(reference):
    from vivae_gym import load_scenario

    arena2 = load_scenario(reference / "scenarios" / "arena2.svg")
    squash = math.tanh(3 / 2)  # the bipolar sigmoid of a bias of 3
    for action, x, theta in [((0.0, squash), 591.042, 22.7345), ((squash, 0.0), 548.958, -22.7345)]:
        sim = fresh(arena2)
        drive(sim, action, 1000)
        assert sim.odometer[0] / 1001 == pytest.approx(0.26512812, abs=2e-6)
        assert sim.position[0, 0] == pytest.approx(x, abs=0.01)
        assert sim.position[0, 1] == pytest.approx(447.621, abs=0.01)
        assert sim.angle[0] == pytest.approx(theta, abs=1e-3)


def test_spinning_in_place_goes_nowhere(reference):
    from vivae_gym import load_scenario

    sim = fresh(load_scenario(reference / "scenarios" / "arena2.svg"))
    squash = math.tanh(10)
    drive(sim, (squash, -squash), 1000)
    assert sim.odometer[0] == 0.0


def test_damping_uses_the_pose_from_before_the_previous_step():
    # Road for y >= 1100 only: crossing from road onto grass, the grass damping arrives two
    # steps after the robot's cell turned grass (phys2d's stale stored position).
    scn = scenario(
        100,
        1200,
        [(50, 1101.0, 0.0)],
        [surface("grass", (0, 0, 100, 1100)), surface("road", (0, 1100, 100, 100))],
    )
    sim = fresh(scn, control="differential")
    speeds = [i["speed"] for i in drive(sim, (1.0, 1.0), 4)]
    # 10·0.96 from the road cell; the robot is on grass after step 2, but D stays 2 one step more.
    assert speeds[0] == pytest.approx(9.6)
    assert speeds[1] == pytest.approx(18.816)
    assert speeds[2] == pytest.approx((18.816 + 10) * 0.96)


def test_movable_obstacle_is_pushed_and_comes_back_on_reset():
    scn = scenario(
        200,
        400,
        [(100, 350, 0.0)],
        [surface("road", (0, 0, 200, 400))],
        movable=[(80, 250, 40, 20)],
    )
    sim = Simulation(scn, ViVAEConfig(control="differential"), num_envs=1)
    sim.reset([np.random.default_rng(0)])
    home = sim.position[1].copy()
    drive(sim, (1.0, 1.0), 400)
    assert sim.position[1, 1] < home[1] - 20  # pushed up the screen
    sim.reset([np.random.default_rng(0)])
    np.testing.assert_allclose(sim.position[1], home)


def test_walls_stop_the_robot_and_count_a_collision():
    sim = fresh(strip("road", robots=((50.0, 30.0, 0.0),)), control="differential")
    drive(sim, (1.0, 1.0), 200)
    assert sim.position[0, 1] == pytest.approx(6.0, abs=0.5)  # half a robot from the wall
    assert sim.collisions[0] >= 1
    assert sim.info()["collisions"][0] == sim.collisions[0]


def test_average_speed_is_the_mean_reward():
    sim = fresh(strip("grass"), control="differential")
    rewards = np.array([sim.step(np.array([[0.7, 0.9]]))[0][0] for _ in range(300)])
    assert sim.average_speed()[0] == pytest.approx(rewards.mean())
    assert sim.odometer[0] == pytest.approx(rewards.sum() * sim.fitness_unit)
