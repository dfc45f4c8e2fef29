"""The behaviour measures (``hyper_trainers/study/behaviour.py``): progress along a loop, the
share on road, the scripted route driver, the ``behaviour`` study key, and the multi-start
setting's episodes (one per start pose, whatever the split)."""

from __future__ import annotations

import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from hyper_testing import requires_vivae

from hyper_trainers.core.evaluators import EvaluatorOptions, ProcessEvaluator, SerialEvaluator
from hyper_trainers.core.rollout import Rollout
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.evolution.config import TrainConfig
from hyper_trainers.evolution.prepare import prepare
from hyper_trainers.study.behaviour import (
    Drive,
    RouteDriver,
    check_behaviour,
    drive,
    episode_measures,
    on_road,
)
from hyper_trainers.study.config import StudySpec, load_study
from vivae_gym.scenario import CentreLine

pytestmark = requires_vivae

#: the paper loop's centre line (paper.yaml's ``behaviour.centre_line``): 270 + 430 + 270 + 430
PAPER_LOOP = [(570, 340), (570, 70), (140, 70), (140, 340)]
LENGTH = 1400.0


def line(a, b, steps=200):
    """Positions evenly from ``a`` to ``b``."""
    return np.linspace(a, b, steps + 1)


# ----------------------------------------------------------------------------------- the loop


def test_progress_along_part_of_the_loop_is_its_arc_length():
    loop = CentreLine(np.array(PAPER_LOOP))
    assert loop.length == LENGTH
    path = line((570, 300), (570, 100))  # up the right side
    assert loop.progress(path)[-1] == pytest.approx(200.0)
    around = np.concatenate([line((570, 300), (570, 70)), line((570, 70), (400, 70))])
    assert loop.progress(around)[-1] == pytest.approx(230 + 170)  # round the corner
    arc, distance = loop.project(np.array([[580, 200], [400, 60], [150, 200], [300, 355]]))
    assert arc.tolist() == pytest.approx([140, 440, 830, 1130])
    assert distance.tolist() == pytest.approx([10, 10, 10, 15])


def test_back_and_forth_and_backwards():
    loop = CentreLine(np.array(PAPER_LOOP))
    forth = line((570, 300), (570, 150))
    back_and_forth = np.concatenate([forth, forth[::-1], forth, forth[::-1]])
    progress = loop.progress(back_and_forth)
    assert progress[-1] == pytest.approx(0.0, abs=1e-9)
    assert progress.max() == pytest.approx(150.0)
    assert loop.progress(forth[::-1])[-1] == pytest.approx(-150.0)  # against driving direction


def test_laps_count_past_the_start_line():
    loop = CentreLine(np.array(PAPER_LOOP))
    corners = [*PAPER_LOOP, PAPER_LOOP[0]]
    lap = np.concatenate([line(a, b) for a, b in zip(corners, corners[1:], strict=False)])
    two = np.concatenate([lap, lap, line((570, 340), (570, 240))])
    assert loop.progress(two)[-1] / LENGTH == pytest.approx(2 + 100 / LENGTH)
    assert loop.progress(two[::-1])[-1] / LENGTH == pytest.approx(-(2 + 100 / LENGTH))


def test_a_loop_over_the_grass_that_comes_back_adds_nothing():
    """The best controllers' move: a turn of about 450° over the grass at the top-right corner,
    partly inside the loop, where the nearest point of the centre line jumps from the top side
    to the right one and back; progress is where the robot is, so the turn adds nothing."""
    loop = CentreLine(np.array(PAPER_LOOP))
    angles = np.linspace(0, 2.5 * np.pi, 400)
    turn = np.stack([520 + 60 * np.cos(angles), 80 - 70 * np.sin(angles)], axis=1)
    path = np.concatenate([line((570, 300), (580, 80)), turn, line(turn[-1], (200, 70))])
    straight = np.concatenate([line((570, 300), (580, 80)), line((580, 80), (200, 70))])
    arc, _ = loop.project(turn)
    assert np.abs(np.diff(arc)).max() > 60  # the nearest point does jump
    assert loop.progress(path)[-1] == pytest.approx(loop.progress(straight)[-1])
    assert loop.progress(path)[-1] == pytest.approx(230 + 370)  # arc 40 to 270 + 370


def test_loops_are_checked():
    with pytest.raises(ValueError, match="3 or more finite points"):
        CentreLine(np.array([(0, 0), (1, 1)]))
    with pytest.raises(ValueError, match="apart from the next"):
        CentreLine(np.array([(0, 0), (1, 1), (1, 1)]))


# ------------------------------------------------------------------------- scripted drivers


def paper_env(start, steps=2000, scenario="paper-starts"):
    return gym.make(
        "ViVAE-Road-v0",
        scenario=scenario,
        fitness_scale="road_speed",
        max_episode_steps=steps,
        start=start,
    )


def test_a_straight_drive_up_the_right_road():
    """A driver whose route is known: straight up the right road from pose 1 (the ViVAE law's
    alternate turns keep the heading), all of it on road; its progress is its odometer."""
    env = paper_env(1, steps=250)
    turns = iter(np.array([(1.0, 0.99), (0.99, 1.0)] * 125, np.float32))
    run = drive(env, lambda obs, info: next(turns), 0, "average_speed", None, 1)
    odometer = env.unwrapped.simulation.odometer[0]
    scenario = env.unwrapped.scenario
    loop = CentreLine(np.array(PAPER_LOOP))
    assert len(run.positions) == 251 and np.ptp(run.positions[:, 0]) < 5.0
    assert on_road(scenario, run.positions) == 1.0
    progress = loop.progress(run.positions)[-1]
    assert progress == pytest.approx(odometer, rel=1e-3)
    assert progress == pytest.approx(272.5 - run.positions[-1, 1], rel=1e-3)
    measured = episode_measures([run], scenario, loop)
    assert measured["laps"] == progress / LENGTH and measured["fitness"] == run.fitness


def test_the_route_driver_goes_round_the_loop():
    """The reference: from start 0, up the stub and round the loop (round the blocks, across
    the gap) in 2000 steps, mostly on road; its progress is the arc of where it ends (under a
    lap), within the path it drove (its odometer) less the corners it cut, and about as far
    from every one of the 10 start poses."""
    study = load_study("paper")
    spec = study.behaviour
    loop, route = CentreLine(np.array(spec.centre_line)), CentreLine(np.array(spec.route))
    env = paper_env(0)
    run = drive(env, RouteDriver(route), 0, "average_speed", None, 0)
    odometer = env.unwrapped.simulation.odometer[0]
    scenario = env.unwrapped.scenario
    progress = loop.progress(run.positions)[-1]
    arc, _ = loop.project(run.positions[-1:])
    assert progress == pytest.approx(arc[0])  # no lap: where it ends
    assert 0.8 * LENGTH < progress < LENGTH
    assert 0.9 * odometer < progress + 100 < odometer  # it set off 100 px below the loop
    assert 0.7 < on_road(scenario, run.positions) < 0.9  # the blocks and the gap are grass
    assert 0.83 < run.fitness < 0.86
    laps = []
    for start in (1, 7, 10):
        other = drive(paper_env(start), RouteDriver(route), 0, "average_speed", None, start)
        laps.append(loop.progress(other.positions)[-1] / LENGTH)
        assert other.fitness > 0.82
    assert min(laps) > 0.8


def test_the_envs_progress_is_the_measure_here_and_pays_the_route_driver_not_the_wrong_way():
    """``env.fitness=progress`` (``info["progress"]``, the env's own) is this module's progress
    along the loop, to the bit, over steps × the fitness unit; the route driver scores high on
    it, the same driver going round the other way below zero."""
    study = load_study("paper")
    loop = CentreLine(np.array(study.behaviour.centre_line))
    route = CentreLine(np.array(study.behaviour.route))
    scenario = replace(paper_env(0).unwrapped.scenario, centre_lines=(loop,))
    env = paper_env(0, scenario=scenario)
    unit = env.unwrapped.simulation.fitness_unit
    run = drive(env, RouteDriver(route), 0, "progress", None, 0)
    steps = len(run.positions) - 1
    assert run.fitness == loop.progress(run.positions)[-1] / (steps * unit)
    assert 0.7 < run.fitness < 0.9
    assert env.unwrapped.simulation.average_speed()[0] > run.fitness  # the corners it cut
    wrong_way = CentreLine(route.points[::-1])
    back = drive(paper_env(1, scenario=scenario), RouteDriver(wrong_way), 0, "progress", None, 1)
    assert back.fitness < -0.5 and back.fitness == loop.progress(back.positions)[-1] / (
        (len(back.positions) - 1) * unit
    )


def test_on_road_counts_the_steps_not_the_start():
    scenario = paper_env(0).unwrapped.scenario
    path = np.array([(570, 440), (570, 415), (570, 300), (300, 200), (570, 200)], float)
    assert on_road(scenario, path) == 0.75  # the start on grass does not count
    drives = [Drive(0, path, 0.5), Drive(1, path[::-1], 0.7)]
    measured = episode_measures(drives, scenario, CentreLine(np.array(PAPER_LOOP)))
    assert measured["fitness"] == pytest.approx(0.6)
    assert measured["on_road"] == pytest.approx((0.75 + 0.5) / 2)  # back: ends on grass


# --------------------------------------------------------------------------- the study key


def paper_study(**behaviour) -> StudySpec:
    data = load_study("paper").to_dict()
    data["behaviour"] = {**data["behaviour"], **behaviour}
    return StudySpec.from_dict(data)


def test_the_paper_study_measures_behaviour_and_it_is_not_its_identity():
    study = load_study("paper")
    spec = study.behaviour
    assert spec.scenario == "paper-starts" and spec.starts == tuple(range(1, 11))
    assert spec.pictures == (0, 7) and len(spec.route) == 9
    check_behaviour(study)
    without = replace(study, behaviour=None)
    assert without.identity() == study.identity()
    assert paper_study(starts=[1, 2]).identity() == study.identity()
    names = [s.name for s in study.settings]
    assert {"hypergp-mutation-4starts", "hyperneat-4starts"} <= set(names)
    four = study.setting("hypergp-mutation-4starts")
    assert four.env_kwargs["start"] == [11, 12, 13, 14] and four.set == {"env.episodes": 4}
    defaults = paper_study(pictures=[], route=[]).behaviour
    assert defaults.pictures == (0, 6) and defaults.route == defaults.centre_line  # the middle


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"centre_line": [[0, 0], [10, 0]]}, "centre_line has 2 points; a closed line needs 3"),
        ({"centre_line": [[0, 0], [10, 0], [10, 0]]}, r"centre_line\[1\] and the next point"),
        ({"centre_line": [[0, 0], [10, 0], [0, 0]]}, r"centre_line\[2\] and the next point"),
        ({"route": [[0, 0], [2e6, 0], [0, 5]]}, r"route\[1\] = \[2000000.0, 0.0\] is beyond"),
        ({"centre_line": [[0, 0], [1, "a"], [0, 5]]}, "behaviour.centre_line: expected a number"),
        ({"starts": []}, "starts has 0 entries; give 1 to 1000"),
        ({"starts": [1, -2]}, "behaviour.starts: -2 is not a start-pose index"),
        ({"starts": [1.5]}, "behaviour.starts: expected an integer"),
        ({"pictures": [0, 1, 2, 3, 4]}, "pictures has 5 entries; at most 4"),
        ({"scenario": " "}, "behaviour.scenario must name a scenario"),
        ({"colour": "red"}, "unknown key 'behaviour.colour'"),
    ],
)
def test_bad_behaviour_keys_are_named(change, message):
    with pytest.raises(ConfigError, match=message):
        paper_study(**change)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"starts": [1, 15]}, "behaviour.starts: scenario 'paper-starts' has no start pose 15"),
        ({"pictures": [40]}, "behaviour.pictures: scenario 'paper-starts' has no start pose 40"),
        (
            {"scenario": "arena", "starts": [1], "pictures": [0]},
            "behaviour.scenario 'arena' is not the arena of setting 'hypergp-mutation'",
        ),
        ({"scenario": "no-such-file.svg"}, "behaviour.scenario: .*no-such-file"),
    ],
)
def test_a_behaviour_the_runs_cannot_be_measured_with_is_refused_before_the_runs(change, message):
    with pytest.raises(ConfigError, match=message):
        check_behaviour(paper_study(**change))


def test_long_behaviour_lists_are_refused_before_they_are_typed(tmp_path, capsys):
    import yaml

    from hyper_trainers.cli import main

    data = load_study("paper").to_dict()
    data["behaviour"]["centre_line"] = [[i, i % 2] for i in range(1001)]
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["study", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "behaviour.centre_line has 1001 entries; the limit is 1000" in err
    assert err.count("\n") == 1


# ------------------------------------------------------------------ the multi-start setting


def four_starts_spec(steps=300):
    config = TrainConfig.from_dict(
        {
            "env": {
                "episodes": 4,
                "kwargs": {
                    "scenario": "paper-starts",
                    "start": [11, 12, 13, 14],
                    "fitness_scale": "road_speed",
                    "max_episode_steps": steps,
                },
            },
            "algorithm": {"name": "hypergp", "pop_size": 10},
        }
    )
    return prepare(config).spec


def test_every_individual_drives_from_each_of_the_four_starts_whatever_the_split():
    """Episode k of individual p is seeded s + 4p + k, which picks pose start[(s + 4p + k) % 4]:
    every individual drives once from each of the four poses, and each episode scores what
    that individual scores from that pose alone, in any chunk and in worker processes."""
    spec = four_starts_spec()
    substrate = spec.adapter.substrate
    weights = np.random.default_rng(3).uniform(-3, 3, (9, substrate.n_parameters))
    params = substrate.assemble(weights)
    seed = 7
    whole = SerialEvaluator(spec).evaluate(params, seed)
    assert whole.episode_fitness.shape == (9, 4)
    assert np.ptp(whole.episode_fitness) > 0.1
    for chunk in (4, 3, 1):
        got = SerialEvaluator(spec, EvaluatorOptions(chunk_size=chunk)).evaluate(params, seed)
        np.testing.assert_array_equal(got.episode_fitness, whole.episode_fitness, f"chunk {chunk}")
    with ProcessEvaluator(spec, EvaluatorOptions(workers=2, chunk_size=5)) as process:
        got = process.evaluate(params, seed)
    np.testing.assert_array_equal(got.episode_fitness, whole.episode_fitness)
    starts = [11, 12, 13, 14]
    rollout = Rollout()
    try:
        for p in (0, 5, 8):
            poses = [starts[(seed + 4 * p + k) % 4] for k in range(4)]
            assert sorted(poses) == starts
            for k, pose in enumerate(poses):
                alone = replace(spec, episodes=1, env_kwargs={**spec.env_kwargs, "start": pose})
                fitness = rollout.run(alone, params[p], 0).fitness[0]
                assert fitness == whole.episode_fitness[p, k], (p, k, pose)
    finally:
        rollout.close()
    assert math.isfinite(float(whole.fitness.mean()))
