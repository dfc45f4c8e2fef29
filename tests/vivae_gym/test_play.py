"""Tests for vivae_gym/play.py: the key mapping, the keyboard, the loop fed scripted and posted
key events headless, and the CLI."""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
import warnings

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium
import numpy as np
import pygame
import pytest

from vivae_gym import CONTROL_LAWS, ENV_ID, RobotSpec, ViVAEEnv, load_scenario, play
from vivae_gym import keys as driving_keys
from vivae_gym.play import BACK, FORWARD, LEFT, RIGHT, Keyboard, action_for, steering

UP, DOWN, TURN_LEFT, TURN_RIGHT = pygame.K_UP, pygame.K_DOWN, pygame.K_LEFT, pygame.K_RIGHT
LETTER = {pygame.K_UP: pygame.K_w, pygame.K_DOWN: pygame.K_s}
LETTER |= {pygame.K_LEFT: pygame.K_a, pygame.K_RIGHT: pygame.K_d}


def law(control: str, action: np.ndarray, speed: float = 0.0) -> tuple[float, float]:
    """(thrust px/s, turn rad/s; + is clockwise, to the robot's right) of one action."""
    thrust, turn = CONTROL_LAWS[control](
        np.asarray(action, dtype=np.float64)[None], np.array([speed]), RobotSpec().max_speed
    )
    return float(thrust[0]), float(turn[0])


# ---------------------------------------------------------------------------- the mapping


def test_the_law_is_asked_which_way_it_turns():
    assert steering("vivae") == (1.0, True)  # a faster right wheel turns right; ties turn
    assert steering("differential") == (-1.0, False)
    with pytest.raises(ValueError, match="unknown control law 'tank'"):
        action_for({UP}, "tank")


@pytest.mark.parametrize("control", sorted(CONTROL_LAWS))
@pytest.mark.parametrize("speed", [0.0, 30.0])
def test_each_key_does_what_it_says_under_each_law(control, speed):
    def thrust(keys, step=0):
        return law(control, action_for(keys, control, step), speed)[0]

    def turn(keys, step=0):
        return law(control, action_for(keys, control, step), speed)[1]

    assert thrust({UP}) == pytest.approx(2 * 5.0, rel=0.02)  # full thrust, whatever the law
    assert turn({TURN_RIGHT}) > 0 and turn({UP, TURN_RIGHT}) > 0 and turn({DOWN, TURN_RIGHT}) > 0
    assert turn({TURN_LEFT}) < 0 and turn({UP, TURN_LEFT}) < 0 and turn({DOWN, TURN_LEFT}) < 0
    assert thrust({UP, TURN_RIGHT}) > 0 and thrust({TURN_RIGHT}) == 0 and thrust(set()) == 0
    # with no turn key the robot holds its heading: no turn, or turns that cancel step by step
    assert turn({UP}, 0) == -turn({UP}, 1) and turn(set(), 0) == -turn(set(), 1)
    if control == "differential":
        assert thrust({DOWN}) == -10.0 and turn({UP}) == 0
    else:
        assert thrust({DOWN}) == 0  # the vivae law has no reverse: it coasts


def test_the_wheels_of_each_key_as_documented():
    def wheels(keys, control):
        return action_for(keys, control).tolist()

    assert wheels({UP}, "differential") == [1, 1]
    assert wheels({UP, TURN_RIGHT}, "differential") == [1, 0]  # the right wheel stops
    assert wheels({TURN_RIGHT}, "differential") == [1, -1]  # on the spot
    assert wheels({DOWN, TURN_RIGHT}, "differential") == [0, -1]
    assert wheels({DOWN}, "differential") == [-1, -1]
    assert wheels(set(), "differential") == [0, 0]
    assert wheels({UP, TURN_RIGHT}, "vivae") == [0, 1]  # this law turns right when r > l
    assert wheels({TURN_LEFT}, "vivae") == [1, -1]
    assert wheels({DOWN, TURN_RIGHT}, "vivae") == [-1, 0]
    np.testing.assert_allclose(action_for(set(), "vivae", 0), [-0.01, 0.01], rtol=1e-6)
    alternate = [action_for({UP}, "vivae", step) for step in (0, 1)]  # ties would turn left
    np.testing.assert_allclose(alternate, [[0.99, 1], [1, 0.99]], rtol=1e-6)


@pytest.mark.parametrize("control", sorted(CONTROL_LAWS))
def test_opposite_keys_cancel_and_other_keys_are_ignored(control):
    for step in (0, 1):
        nothing = action_for(set(), control, step)
        np.testing.assert_array_equal(action_for({UP, DOWN}, control, step), nothing)
        np.testing.assert_array_equal(action_for({TURN_LEFT, TURN_RIGHT}, control, step), nothing)
        others = {pygame.K_LSHIFT, pygame.K_x}
        np.testing.assert_array_equal(action_for(others, control, step), nothing)
    action = action_for({UP, TURN_LEFT}, control)
    assert action.dtype == np.float32 and action.shape == (2,)
    assert np.all(np.abs(action) <= 1)


@pytest.mark.parametrize("control", sorted(CONTROL_LAWS))
def test_wasd_are_the_arrows(control):
    assert {FORWARD, BACK, LEFT, RIGHT} == {(k, LETTER[k]) for k in LETTER}
    arrows = list(LETTER)
    for count in range(len(arrows) + 1):
        for keys in itertools.combinations(arrows, count):
            letters = {LETTER[k] for k in keys}
            both = set(keys) | letters
            for step in (0, 1):
                expected = action_for(set(keys), control, step)
                np.testing.assert_array_equal(action_for(letters, control, step), expected)
                np.testing.assert_array_equal(action_for(both, control, step), expected)


# ------------------------------------------------------------------------- the keyboard


def key(kind: int, code: int) -> pygame.event.Event:
    return pygame.event.Event(kind, key=code)


def test_the_keyboard_follows_keys_down_and_up():
    keyboard = Keyboard()
    keyboard.read([key(pygame.KEYDOWN, UP), key(pygame.KEYDOWN, pygame.K_a)])
    assert keyboard.held == {UP, pygame.K_a}
    keyboard.read([key(pygame.KEYUP, UP), key(pygame.KEYUP, pygame.K_q)])
    assert keyboard.held == {pygame.K_a} and not keyboard.reset and not keyboard.quit
    keyboard.read([pygame.event.Event(pygame.WINDOWFOCUSLOST)])  # its key-ups go elsewhere
    assert keyboard.held == set()
    keyboard.read([key(pygame.KEYDOWN, pygame.K_r)])
    assert keyboard.reset and not keyboard.quit and keyboard.held == set()
    for quit_event in (key(pygame.KEYDOWN, pygame.K_ESCAPE), pygame.event.Event(pygame.QUIT)):
        keyboard = Keyboard()
        keyboard.read([quit_event])
        assert keyboard.quit


# --------------------------------------------------------------------------- the loop


class Script:
    """An event source that hands out scripted events frame by frame (frame = loop turn), and
    can look at the env before a frame's events are read."""

    def __init__(self, timeline: dict[int, list], look=None) -> None:
        self.timeline, self.look, self.frame = timeline, look, 0

    def __call__(self) -> list:
        if self.look is not None:
            self.look(self.frame)
        events = self.timeline.get(self.frame, [])
        self.frame += 1
        return events


def hold_up(frames: int, then: pygame.event.Event | None = None) -> dict[int, list]:
    """Up pressed on frame 0 and held for ``frames`` steps, then ``then`` (Esc by default)."""
    return {0: [key(pygame.KEYDOWN, UP)], frames: [then or key(pygame.KEYDOWN, pygame.K_ESCAPE)]}


def driven(control: str, steps: int, **kwargs) -> dict:
    """The info of an env driven ``steps`` steps with up held, without the loop."""
    env = gymnasium.make(ENV_ID, control=control, **kwargs)
    _, info = env.reset(seed=0)
    for step in range(steps):
        _, _, _, _, info = env.step(action_for({UP}, control, step))
    env.close()
    return info


@pytest.mark.parametrize("control", sorted(CONTROL_LAWS))
def test_holding_up_drives_forward_and_esc_prints_the_fitness(capsys, control):
    env = gymnasium.make(ENV_ID, render_mode="human", control=control)
    try:
        start = env.reset(seed=0)[1]
        fitnesses = play.play(env, Script(hold_up(45)), seed=0)
        size = pygame.display.get_surface().get_size()  # the window is open, the arena's size
        end = env.unwrapped.simulation.info_of(0)
    finally:
        env.close()
    expected = driven(control, 45)
    assert fitnesses == [expected["average_speed"]] and fitnesses[0] > 0.5
    assert capsys.readouterr().out == (
        f"episode 1: average speed {expected['average_speed']:.3f} over 45 steps (quit)\n"
    )
    assert (end["x"], end["y"]) == (expected["x"], expected["y"])
    heading = np.array([np.sin(start["heading"]), -np.cos(start["heading"])])  # 0 faces up
    moved = np.array([end["x"] - start["x"], end["y"] - start["y"]])
    assert moved @ heading > 0.95 * np.hypot(*moved) and np.hypot(*moved) > 20
    road = load_scenario("road")
    assert size[0] == int(road.width) and size[1] > int(road.height)  # and the readout's band


def test_r_resets_the_robot_to_its_start():
    env = gymnasium.make(ENV_ID)
    start = env.reset(seed=0)[1]
    seen = {}
    timeline = hold_up(30, key(pygame.KEYDOWN, pygame.K_r))
    timeline[40] = [key(pygame.KEYDOWN, pygame.K_ESCAPE)]

    def look(frame):
        if frame in (30, 31):  # before the R, just after it (up is still held)
            seen[frame] = env.unwrapped.simulation.info_of(0)

    try:
        fitnesses = play.play(env, Script(timeline, look), seed=0)
    finally:
        env.close()
    assert (seen[31]["x"], seen[31]["y"]) == (start["x"], start["y"])
    assert seen[31]["odometer"] == 0 and seen[30]["x"] != start["x"]
    assert fitnesses == [driven("vivae", 30)["average_speed"], driven("vivae", 9)["average_speed"]]


def test_an_episode_that_ends_prints_and_starts_again(capsys):
    env = gymnasium.make(ENV_ID, max_episode_steps=20)
    try:
        fitnesses = play.play(env, Script(hold_up(25)), seed=0)
    finally:
        env.close()
    assert fitnesses == [driven("vivae", 20)["average_speed"], driven("vivae", 5)["average_speed"]]
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].endswith("over 20 steps (time up)")
    assert printed[1].endswith("over 5 steps (quit)")


def test_a_collision_ends_an_episode_with_terminate_on_collision(capsys):
    env = gymnasium.make(ENV_ID, scenario="oval", terminate_on_collision=True)
    try:
        fitnesses = play.play(env, Script(hold_up(400)), seed=0)
    finally:
        env.close()
    assert len(fitnesses) == 2  # straight ahead into the wall, then again from the start
    first, second = capsys.readouterr().out.splitlines()
    assert first.endswith("(collision)") and second.endswith("(quit)")


def test_quitting_before_a_step_counts_no_episode(capsys):
    env = gymnasium.make(ENV_ID)
    try:
        assert play.play(env, Script({0: [pygame.event.Event(pygame.QUIT)]})) == []
    finally:
        env.close()
    assert capsys.readouterr().out == ""


def test_the_window_close_button_and_pygames_own_queue():
    # events posted to pygame's queue, read by pygame.event.get as in a real session
    env = gymnasium.make(ENV_ID, render_mode="human")
    frame = 0

    def posted():
        nonlocal frame
        if frame == 0:
            pygame.event.post(key(pygame.KEYDOWN, pygame.K_d))
        if frame == 20:
            pygame.event.post(pygame.event.Event(pygame.QUIT))
        frame += 1
        return pygame.event.get()

    try:
        env.reset(seed=0)
        pygame.event.clear()
        fitnesses = play.play(env, posted, seed=0)
        caption = pygame.display.get_caption()[0]
        heading = env.unwrapped.simulation.info_of(0)["heading"]
        start = load_scenario("road").robots[0].heading
    finally:
        env.close()
    assert len(fitnesses) == 1 and frame == 21
    assert "Esc" in caption and "WASD" in caption
    assert heading > start + 0.3  # D alone turned it right (clockwise) on the spot


# ---------------------------------------------------------------------------- the CLI


def test_main_drives_a_session_and_prints_the_keys_and_the_fitness(capsys):
    assert play.main(["--control", "differential", "--max-steps", "50"], Script(hold_up(30))) == 0
    printed = capsys.readouterr().out
    assert "up, W" in printed and "Esc" in printed
    expected = driven("differential", 30, max_episode_steps=50)["average_speed"]
    assert printed.endswith(f"episode 1: average speed {expected:.3f} over 30 steps (quit)\n")


def test_main_passes_the_grid_and_scenario_to_the_env(capsys):
    seen = {}
    script = Script({1: [key(pygame.KEYDOWN, pygame.K_ESCAPE)]})
    script.look = lambda frame: seen.setdefault("size", pygame.display.get_surface().get_size())
    argv = ["--scenario", "arena", "--sensor-grid", "2", "7", "--seed", "3"]
    assert play.main(argv, script) == 0
    arena = load_scenario("arena")
    width, height = seen["size"]  # the arena, and the readout's band below it
    assert width == int(arena.width) and int(arena.height) + 15 < height < int(arena.height) + 40
    assert capsys.readouterr().out.endswith("over 1 steps (quit)\n")


def test_the_readout_hides_nothing_of_the_arena_and_fps_and_zoom_reach_the_window(monkeypatch):
    """The window's readout sits in a band below the arena (it covered its top 25 px and the
    start pose's upper probes); --zoom scales the window, --fps paces it."""
    from vivae_gym.rendering import Renderer

    seen: dict = {}

    def look(frame):
        if frame == 3:
            seen["window"] = pygame.surfarray.array3d(pygame.display.get_surface()).swapaxes(0, 1)
            seen["frame"] = seen["env"].simulation.frame(0)

    real_play = play.play

    def spy(env, events, seed=None):
        seen["env"] = env.unwrapped
        seen["fps"] = env.unwrapped.metadata["render_fps"]
        return real_play(env, events, seed)

    monkeypatch.setattr(play, "play", spy)
    script = Script({4: [key(pygame.KEYDOWN, pygame.K_ESCAPE)]}, look)
    assert play.main(["--zoom", "2", "--fps", "500"], script) == 0
    road = load_scenario("road")
    plain = Renderer(road, "rgb_array", scale=2, readout=False)
    arena = plain.render(seen["frame"])
    window = seen["window"]
    assert seen["fps"] == 500 and arena.shape == (2 * road.height, 2 * road.width, 3)
    assert window.shape[1] == arena.shape[1] and window.shape[0] > arena.shape[0] + 20
    assert np.array_equal(window[: arena.shape[0]], arena)  # every arena pixel as drawn
    assert ViVAEEnv.metadata["render_fps"] == 60  # the class's, for other envs, unchanged


# ----------------------------------------------------------------- Gymnasium's own play


def test_the_key_codes_are_pygames():
    assert (driving_keys.K_UP, driving_keys.K_DOWN, driving_keys.K_LEFT, driving_keys.K_RIGHT) == (
        UP,
        DOWN,
        TURN_LEFT,
        TURN_RIGHT,
    )
    assert driving_keys.FORWARD == (UP, pygame.K_w) and driving_keys.BACK == (DOWN, pygame.K_s)
    assert driving_keys.LEFT == (TURN_LEFT, pygame.K_a)
    assert driving_keys.RIGHT == (TURN_RIGHT, pygame.K_d)


@pytest.mark.parametrize("control", sorted(CONTROL_LAWS))
def test_the_env_maps_every_key_combination_as_play_does(control):
    mapping = gymnasium.make(ENV_ID, control=control).unwrapped.get_keys_to_action()
    assert len(mapping) == 3**4  # each direction: not held, its arrow or its letter
    for combination, action in mapping.items():
        held = set(combination) if combination else set()
        first, second = np.asarray(action), np.asarray(action)  # one step, then the next
        assert first.dtype == np.float32 and first.shape == (2,)
        step = 0 if np.array_equal(first, action_for(held, control, 0)) else 1
        assert np.array_equal(first, action_for(held, control, step))
        assert np.array_equal(second, action_for(held, control, step + 1))


def test_gymnasiums_play_drives_the_env_with_the_keys():
    """``gymnasium.utils.play.play`` reads the env's ``get_keys_to_action`` (it raised
    MissingKeysToAction), no key held included; with up held the robot holds its heading under
    the vivae law, whose equal wheels turn, as python -m vivae_gym.play drives it."""
    from gymnasium.utils.play import play as gymnasium_play

    env = gymnasium.make(ENV_ID, render_mode="rgb_array")
    steps: list = []

    def callback(obs, next_obs, action, reward, terminated, truncated, info):
        steps.append(info)
        if len(steps) == 2:
            pygame.event.post(key(pygame.KEYDOWN, UP))
        if len(steps) == 90:
            pygame.event.post(pygame.event.Event(pygame.QUIT))

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Box.contains casting the actions to arrays
        gymnasium_play(env, fps=10_000, callback=callback)
    start = load_scenario("road").robots[0]
    assert len(steps) == 90 and steps[-1]["odometer"] > 60
    assert abs(steps[-1]["heading"] - start.heading) < 0.1


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--scenario", "no-such-arena"], "no-such-arena: not a bundled scenario"),
        (["--sensor-grid", "0", "5"], "sensor_grid must be two positive integers"),
        (["--control", "tank"], "unknown control law 'tank'"),
        (["--max-steps", "0"], "max_episode_steps"),
        (["--seed", "-1"], "Seed must be greater or equal to zero"),
        (["--fps", "0"], "--fps must be a positive number, got 0"),
        (["--fps", "nan"], "--fps must be a positive number"),
        (["--zoom", "0.5"], "--zoom must be a number >= 1 (window px per arena px), got 0.5"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(capsys, argv, message):
    with pytest.raises(SystemExit) as exit_info:
        play.main(argv, Script({}))
    assert exit_info.value.code == 2
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and message in captured.err
    assert captured.err.startswith("python -m vivae_gym.play: error: ")
    assert captured.out == ""


def test_a_malformed_grid_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit) as exit_info:
        play.main(["--sensor-grid", "3", "x"], Script({}))
    assert exit_info.value.code == 2
    assert "--sensor-grid: invalid int value: 'x'" in capsys.readouterr().err


def test_help_shows_the_keys():
    result = subprocess.run(
        [sys.executable, "-m", "vivae_gym.play", "--help"],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    for text in ("--scenario", "--sensor-grid D A", "--control vivae|differential", "--seed"):
        assert text in result.stdout
    for text in ("up, W", "down, S", "left, A", "right, D", "R ", "Esc"):
        assert text in result.stdout
    assert "pygame-ce" not in result.stdout  # the support prompt stays hidden
    # the way to list the bundled scenarios (there is no vivae_gym.SCENARIOS)
    assert "vivae_gym.list_scenarios()" in " ".join(result.stdout.split())
