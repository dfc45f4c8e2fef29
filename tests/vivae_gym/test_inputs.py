"""What the three faces accept and refuse: constructor keywords, seeds, reset options, actions,
and the bounds on robots per arena (one shared set of checks, ``vivae_gym/checks.py``)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from tests.vivae_gym.builders import scenario, surface  # noqa: E402
from vivae_gym import ViVAEEnv, ViVAEVectorEnv, parallel_env  # noqa: E402
from vivae_gym.checks import MAX_ROBOTS_PER_ARENA, overlapping_start_poses  # noqa: E402
from vivae_gym.scenario import Pose, parse_scenario  # noqa: E402

#: Two robots side by side on a road, well apart.
PAIR = scenario(
    200, 100, [(50, 50, math.pi / 2), (50, 80, math.pi / 2)], [surface("road", (0, 0, 200, 100))]
)


def faces():
    """(name, env, number of robots, step(actions array (n, 2)), reset(**kwargs))."""
    single = ViVAEEnv(scenario=PAIR)
    vector = ViVAEVectorEnv(num_envs=2, scenario=PAIR)
    parallel = parallel_env(scenario=PAIR)

    def step_parallel(actions):
        return parallel.step(dict(zip(parallel.agents, actions, strict=False)))

    return {
        "single": (single, 1, lambda a: single.step(a[0] if isinstance(a, np.ndarray) else a)),
        "vector": (vector, 2, vector.step),
        "parallel": (parallel, 2, step_parallel),
    }


def one_line(excinfo) -> str:
    message = str(excinfo.value)
    assert "\n" not in message and len(message) < 500
    return message


# ------------------------------------------------------------------------- constructor keywords
@pytest.mark.parametrize(
    ("make", "kwargs", "error", "message"),
    [
        (ViVAEVectorEnv, {"shared_arena": "no"}, TypeError, "shared_arena must be True or False"),
        (ViVAEVectorEnv, {"shared_arena": 1}, TypeError, "shared_arena must be True or False"),
        (ViVAEVectorEnv, {"num_envs": 2.0}, TypeError, "num_envs must be a positive integer"),
        (ViVAEVectorEnv, {"num_envs": "4"}, TypeError, "num_envs must be a positive integer"),
        (ViVAEVectorEnv, {"num_envs": True}, TypeError, "num_envs must be a positive integer"),
        (ViVAEVectorEnv, {"num_envs": 0}, ValueError, "num_envs must be a positive integer"),
        (ViVAEVectorEnv, {"max_episode_steps": "10"}, TypeError, "max_episode_steps must be a"),
        (ViVAEVectorEnv, {"max_episode_steps": True}, TypeError, "max_episode_steps must be a"),
        (ViVAEVectorEnv, {"max_episode_steps": 1.5}, TypeError, "max_episode_steps must be a"),
        (ViVAEVectorEnv, {"team_size": True}, TypeError, "team_size must be a positive integer"),
        (ViVAEVectorEnv, {"team_size": 2.0}, TypeError, "team_size must be a positive integer"),
        (ViVAEVectorEnv, {"team_size": None}, TypeError, "team_size must be a positive integer"),
        (ViVAEVectorEnv, {"render_mode": 1}, ValueError, "render_mode must be one of"),
        (ViVAEVectorEnv, {"scenario": 123}, TypeError, "scenario must be a name, a path or a"),
        (ViVAEVectorEnv, {"start": 1.0}, TypeError, "start must be a start-pose index"),
        (parallel_env, {"max_episode_steps": "10"}, TypeError, "max_episode_steps must be a"),
        (parallel_env, {"max_episode_steps": True}, TypeError, "max_episode_steps must be a"),
        (parallel_env, {"render_mode": 1}, ValueError, "render_mode must be one of"),
        (parallel_env, {"render_mode": ["human"]}, ValueError, "render_mode must be one of"),
        (parallel_env, {"scenario": 123}, TypeError, "scenario must be a name, a path or a"),
        (parallel_env, {"terminate_on_collision": "yes"}, TypeError, "terminate_on_collision"),
        (ViVAEEnv, {"render_mode": 1}, ValueError, "render_mode must be one of"),
        (ViVAEEnv, {"scenario": 123}, TypeError, "scenario must be a name, a path or a"),
        (ViVAEEnv, {"max_episode_steps": 10}, TypeError, "unknown ViVAE option"),
    ],
)
def test_constructor_keywords_of_the_wrong_type_are_named(make, kwargs, error, message):
    with pytest.raises(error, match=message) as excinfo:
        make(**kwargs)
    value = next(iter(kwargs.values()))
    text = one_line(excinfo)  # names the value or its type
    assert repr(value) in text or type(value).__name__ in text or "unknown" in message


def test_numpy_integers_count_and_real_booleans_pass():
    envs = ViVAEVectorEnv(
        num_envs=np.int64(2), max_episode_steps=np.int32(5), shared_arena=np.bool_(False)
    )
    assert envs.num_envs == 2 and type(envs.num_envs) is int and envs.max_episode_steps == 5


# ----------------------------------------------------------------------------------- seeds
@pytest.mark.parametrize("face", ["single", "vector", "parallel"])
@pytest.mark.parametrize(
    ("seed", "error", "message"),
    [
        (1.5, TypeError, "Seed must be a python integer.*actual type: <class 'float'>"),
        ("3", TypeError, "Seed must be a python integer.*actual type: <class 'str'>"),
        ([1, 2], TypeError, "Seed must be a python integer"),  # a list is the vector env's only
        (-1, ValueError, "Seed must be greater or equal to zero, actual value: -1"),
    ],
)
def test_bad_seeds_are_refused_in_gymnasiums_words(face, seed, error, message):
    env = faces()[face][0]
    if face == "vector" and isinstance(seed, list):
        seed = [1, 2.5]
    with pytest.raises(error, match=message) as excinfo:
        env.reset(seed=seed)
    assert isinstance(excinfo.value, gym.error.Error)  # what Gymnasium's np_random raises
    one_line(excinfo)


@pytest.mark.parametrize("face", ["single", "vector", "parallel"])
def test_true_seeds_as_one_as_in_gymnasium(face):
    env = faces()[face][0]
    _, info_true = env.reset(seed=True)
    _, info_one = env.reset(seed=1)
    assert str(info_true) == str(info_one)


def test_vector_seeds_as_a_list_tuple_or_integer_array():
    envs = ViVAEVectorEnv(num_envs=3, start_position_noise=5.0)
    by_list = envs.reset(seed=[4, 5, 6])[1]["x"]
    np.testing.assert_array_equal(envs.reset(seed=(4, 5, 6))[1]["x"], by_list)
    np.testing.assert_array_equal(envs.reset(seed=np.arange(4, 7))[1]["x"], by_list)
    np.testing.assert_array_equal(envs.reset(seed=4)[1]["x"], by_list)
    with pytest.raises(ValueError, match="Seed must be greater or equal to zero"):
        envs.reset(seed=[4, -5, 6])
    with pytest.raises(
        TypeError, match="Seed must be a python integer, actual type: <class 'float'>"
    ):
        envs.reset(seed=np.array([4.0, 5.0, 6.0]))


# --------------------------------------------------------------------------- reset options
@pytest.mark.parametrize(
    ("options", "error", "message"),
    [
        ("reset_mask", TypeError, "reset options must be a dict or None, got 'reset_mask'"),
        ({"reset_maks": np.ones(8, bool)}, ValueError, "unknown reset option.*'reset_maks'"),
        ({"reset_mask": ["no"] * 8}, TypeError, r"reset_mask must be a boolean array of shape"),
        ({"reset_mask": [1] * 8}, TypeError, r"reset_mask must be a boolean array of shape"),
        ({"reset_mask": np.ones(8, int)}, TypeError, "reset_mask .* got dtype int64"),
        ({"reset_mask": np.ones(7, bool)}, ValueError, r"shape \(8,\), got shape \(7,\)"),
        ({"reset_mask": np.zeros(8, bool)}, ValueError, "at least one True value"),
        ({"reset_mask": None}, TypeError, "reset_mask must be a boolean array"),
    ],
)
def test_vector_reset_options_are_checked(options, error, message):
    envs = ViVAEVectorEnv(num_envs=8)
    envs.reset(seed=0)
    with pytest.raises(error, match=message) as excinfo:
        envs.reset(seed=3, options=options)
    one_line(excinfo)


def test_a_refused_reset_changes_nothing_and_a_list_of_booleans_is_a_mask():
    envs = ViVAEVectorEnv(num_envs=2, start_position_noise=5.0)
    _, first = envs.reset(seed=0)
    with pytest.raises(TypeError):
        envs.reset(seed=7, options={"reset_mask": ["no", "no"]})
    _, again = envs.reset(options={"reset_mask": [True, False]})  # generators still seeded 0, 1
    assert again["x"][1] == first["x"][1] and again["x"][0] != first["x"][0]


def test_single_and_parallel_reset_options():
    env = ViVAEEnv()
    env.reset(options={})
    with pytest.raises(ValueError, match="unknown reset option.*'reset_mask'; it takes none"):
        env.reset(options={"reset_mask": np.ones(1, bool)})
    with pytest.raises(TypeError, match="reset options must be a dict or None"):
        env.reset(options=[("a", 1)])
    parallel = parallel_env(scenario=PAIR)
    parallel.reset(options={"options": 1})  # PettingZoo's parallel_api_test does this
    with pytest.raises(TypeError, match="reset options must be a dict or None"):
        parallel.reset(options="x")


# -------------------------------------------------------------------------------- actions
RAGGED = [[0.5], [0.5, 0.2]]
#: (what, one robot's action, the vector env's actions, error, message)
BAD_ACTIONS = [
    ("None", None, None, TypeError, "must be numbers of shape"),
    ("complex", np.ones(2, complex), np.ones((2, 2), complex), TypeError, "real numbers.*complex"),
    ("str", np.full(2, "a"), np.full((2, 2), "a"), TypeError, "must be real numbers.*<U1"),
    ("strings", "ab", "ab", TypeError, "must be real numbers.*<U2"),
    ("object", np.full(2, None), np.full((2, 2), None), TypeError, "must be real numbers.*object"),
    ("shape", np.zeros(3), np.zeros((2, 3)), ValueError, "must have shape.*got float64 array"),
    ("column", np.zeros((2, 1)), np.zeros((2, 2, 1)), ValueError, "must have shape.*array of"),
    ("nested", np.zeros((1, 1, 2)), np.zeros((1, 2, 2)), ValueError, "must have shape.*array of"),
    ("ragged", RAGGED, RAGGED, ValueError, "must be numbers of shape"),
]


@pytest.mark.parametrize("face", ["single", "vector", "parallel"])
@pytest.mark.parametrize(
    ("what", "one", "batch", "error", "message"), BAD_ACTIONS, ids=[b[0] for b in BAD_ACTIONS]
)
def test_bad_actions_are_refused_alike_by_the_three_faces(face, what, one, batch, error, message):
    env = faces()[face][0]
    env.reset(seed=0)
    with pytest.raises(error, match=message) as excinfo:
        if face == "single":
            env.step(one)
        elif face == "vector":
            env.step(batch)
        else:
            env.step({agent: one for agent in env.agents})
    text = one_line(excinfo)
    assert "(left, right wheel in [-1, 1], float32)" in text
    assert ("(2, 2)" if face == "vector" else "(2,)") in text
    if face == "parallel":
        assert text.startswith("action of robot_0 must")


@pytest.mark.parametrize("face", ["single", "vector", "parallel"])
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_actions_are_refused_and_nothing_moves(face, value):
    env, n, step = faces()[face]
    env.reset(seed=0)
    actions = np.ones((n, 2), np.float32)
    step(actions)
    actions[n - 1, 1] = value
    before = env.simulation.position.copy(), env.simulation.steps.copy()
    with pytest.raises(ValueError, match="action must be finite") as excinfo:
        step(actions)
    text = one_line(excinfo)
    if face == "vector":
        assert "the action of env 1 is [1.0, " in text
    if face == "parallel":
        assert "the action of robot_1 is [1.0, " in text
    np.testing.assert_array_equal(env.simulation.position, before[0])
    np.testing.assert_array_equal(env.simulation.steps, before[1])


def test_a_list_of_actions_is_taken_as_gymnasium_takes_it():
    by_list, by_array = ViVAEVectorEnv(num_envs=2), ViVAEVectorEnv(num_envs=2)
    by_list.reset(seed=0)
    by_array.reset(seed=0)
    listed = by_list.step([[1, 0.5], [True, False]])
    arrayed = by_array.step(np.array([[1.0, 0.5], [1.0, 0.0]], np.float32))
    np.testing.assert_array_equal(listed[0], arrayed[0])
    np.testing.assert_array_equal(listed[1], arrayed[1])


def test_parallel_actions_must_be_a_dict_of_its_agents():
    env = parallel_env(scenario=PAIR)
    env.reset(seed=0)
    with pytest.raises(TypeError, match="actions must be a dict of agent name -> action"):
        env.step([[0, 0], [0, 0]])
    with pytest.raises(ValueError, match=r"unknown agent\(s\) \['robot_7'\]"):
        env.step({"robot_0": [0, 0], "robot_1": [0, 0], "robot_7": [0, 0]})


# --------------------------------------------------------------------- robots per arena
def test_the_reporters_shared_arena_is_refused_before_anything_is_built():
    with pytest.raises(ValueError, match="100000 robots in one arena; at most 500") as excinfo:
        ViVAEVectorEnv(num_envs=100_000, shared_arena=True)
    one_line(excinfo)
    with pytest.raises(ValueError, match=f"{MAX_ROBOTS_PER_ARENA + 1} robots in one arena"):
        ViVAEVectorEnv(num_envs=MAX_ROBOTS_PER_ARENA + 1, shared_arena=True)
    ViVAEVectorEnv(num_envs=4, shared_arena=True)


def grid_of_poses(count: int, pitch: float = 20.0):
    side = math.ceil(math.sqrt(count))
    poses = [(20 + pitch * (i % side), 20 + pitch * (i // side), 0.0) for i in range(count)]
    return scenario(side * pitch + 40, side * pitch + 40, poses, [surface("road", (0, 0, 1, 1))])


def test_teams_and_the_parallel_env_have_the_same_bound():
    crowd = grid_of_poses(MAX_ROBOTS_PER_ARENA + 1)  # 501 robots apart from each other
    with pytest.raises(ValueError, match="team_size=501 puts 501 robots in one arena; at most"):
        ViVAEVectorEnv(num_envs=MAX_ROBOTS_PER_ARENA + 1, team_size="all", scenario=crowd)
    with pytest.raises(ValueError, match="scenario 'test' puts 501 robots in one arena; at most"):
        parallel_env(scenario=crowd)
    ViVAEEnv(scenario=crowd, start=500).reset(seed=0)  # the single env drives one of them


def stacked_svg(count: int) -> str:
    """``count`` robots drawn on one point of a road."""
    robots = '<rect inkscape:label="Robot" x="44" y="44" width="12" height="12"/>' * count
    return (
        '<svg xmlns="http://www.w3.org/2000/svg" '
        'xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape" width="200" height="200">'
        f'<rect inkscape:label="Road" x="0" y="0" width="200" height="200"/>{robots}</svg>'
    )


def test_robots_stacked_on_one_point_are_refused_where_they_share_an_arena():
    few = parse_scenario(stacked_svg(40), "stack.svg")
    message = r"start poses 0 \(50, 50\) and 1 \(50, 50\) put two robots of 12x12 px of one arena"
    with pytest.raises(ValueError, match=f"scenario 'stack': {message}") as excinfo:
        parallel_env(scenario=few)
    one_line(excinfo)
    with pytest.raises(ValueError, match=f"team_size=2 on scenario 'stack': {message}"):
        ViVAEVectorEnv(num_envs=4, team_size=2, scenario=few)
    many = parse_scenario(stacked_svg(600), "stack.svg")  # the reporter's pile, over the bound
    with pytest.raises(ValueError, match="scenario 'stack' puts 600 robots in one arena"):
        parallel_env(scenario=many)
    for scn in (few, many):  # alternatives of one robot: harmless
        env = ViVAEEnv(scenario=scn, start="random")
        env.reset(seed=0)
        env.step(np.ones(2, np.float32))
        ViVAEVectorEnv(num_envs=3, scenario=scn).reset(seed=0)


def test_overlap_is_the_robots_squares_touching_is_not():
    def overlap(b, team=2, start=0, a=(0.0, 0.0, 0.0)):
        return overlapping_start_poses([Pose(*a), Pose(*b)], 12.0, team, start)

    assert overlap((12.0, 0.0, 0.0)) is None  # edge to edge
    assert overlap((12.0, 0.0, math.pi / 2)) is None
    assert overlap((11.9, 0.0, 0.0)) == (0, 1)
    assert overlap((14.0, 0.0, math.pi / 4)) == (0, 1)  # a corner 8.49 px out reaches in
    assert overlap((14.6, 0.0, math.pi / 4)) is None
    assert overlap((11.9, 11.9, 0.0)) == (0, 1)
    assert overlap((12.0, 11.9, 0.0)) is None  # side by side, shifted
    # Poses that never share an arena may overlap: a run of 2 out of 4 takes 0-1, 1-2, 2-3, 3-0.
    apart = [Pose(0, 0, 0), Pose(100, 0, 0), Pose(0, 0, 0), Pose(100, 0, 0)]
    assert overlapping_start_poses(apart, 12.0, 2, "random") is None
    assert overlapping_start_poses(apart, 12.0, 2, 0) is None
    assert overlapping_start_poses(apart, 12.0, 3, 0) == (0, 2)
    assert overlapping_start_poses(apart, 12.0, 3, "random") == (0, 2)
    assert overlapping_start_poses(apart, 12.0, 1, 0) is None
