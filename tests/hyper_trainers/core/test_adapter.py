import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from hyper_testing import requires_vivae

from hyper_trainers.core.adapter import SubstrateAdapter, UnsupportedSpaceError
from hyper_trainers.core.evaluators.serial import SerialEvaluator
from hyper_trainers.core.rollout import RolloutSpec

CASES = {
    # env id: (inputs, outputs, action kind)
    "CartPole-v1": (4, 2, "discrete"),
    "Acrobot-v1": (6, 3, "discrete"),
    "Pendulum-v1": (3, 1, "box"),
    "MountainCarContinuous-v0": (2, 1, "box"),
    "FrozenLake-v1": (16, 4, "discrete"),
}


@pytest.mark.parametrize("env_id", list(CASES))
def test_default_substrate_and_a_rollout(env_id, rng):
    env = gym.make(env_id)
    adapter = SubstrateAdapter.from_env(env, hidden=3)
    n_in, n_out, kind = CASES[env_id]
    s = adapter.substrate
    assert (s.n_inputs, s.n_outputs, s.n_neurons) == (n_in, n_out, n_out + 3)
    assert s.n_parameters == n_in * 3 + 3 * n_out + 3 + n_out
    assert adapter.action.kind == kind
    # decode → a valid action for every env copy
    obs, _ = env.reset(seed=0)
    x = adapter.observation(np.asarray([obs]))
    assert x.shape == (1, n_in)
    actions = adapter.action(rng.uniform(-1, 1, (5, n_out)))
    for a in actions:
        assert env.action_space.contains(a.item() if kind == "discrete" else a)
    # and a real evaluation runs end to end
    params = s.assemble(rng.normal(size=(3, s.n_parameters)))
    spec = RolloutSpec(env_id, adapter, episodes=2, max_steps=300)
    result = SerialEvaluator(spec).evaluate(params, seed=7)
    assert result.fitness.shape == (3,) and np.all(np.isfinite(result.fitness))
    assert np.all(result.episode_lengths >= 1)


def test_discrete_observation_is_one_hot():
    adapter = SubstrateAdapter.from_spaces(spaces.Discrete(4, start=2), spaces.Discrete(2))
    np.testing.assert_array_equal(
        adapter.observation(np.array([2, 5])), [[1, 0, 0, 0], [0, 0, 0, 1]]
    )


def test_box_action_scaled_to_bounds():
    adapter = SubstrateAdapter.from_spaces(
        spaces.Box(-1, 1, (2,)),
        spaces.Box(np.array([-2.0, 0.0]), np.array([2.0, 10.0]), dtype=np.float64),
    )
    a = adapter.action(np.array([[-1.0, 1.0], [0.0, 0.0], [5.0, -5.0]]))
    np.testing.assert_allclose(a, [[-2, 10], [0, 5], [2, 0]])
    assert a.dtype == np.float64  # the action space's dtype
    sig = adapter.action(np.array([[0.0, 1.0]]), activation="sigmoid")  # range (0, 1)
    np.testing.assert_allclose(sig, [[-2, 10]])


def test_discrete_action_argmax_with_start():
    adapter = SubstrateAdapter.from_spaces(spaces.Box(-1, 1, (2,)), spaces.Discrete(3, start=-1))
    np.testing.assert_array_equal(adapter.action(np.array([[0.1, 0.9, -1], [1, 0, 0]])), [0, -1])


def test_normalised_observations_keep_infinite_dims():
    space = spaces.Box(np.array([0.0, -np.inf]), np.array([10.0, np.inf]), dtype=np.float64)
    adapter = SubstrateAdapter.from_spaces(space, spaces.Discrete(2), normalize_observations=True)
    np.testing.assert_allclose(adapter.observation(np.array([[5.0, 42.0]])), [[0.0, 42.0]])


def test_two_dimensional_observation_on_a_grid():
    adapter = SubstrateAdapter.from_spaces(spaces.Box(0, 1, (3, 4)), spaces.Discrete(2))
    s = adapter.substrate
    assert s.input_shape == (3, 4) and s.n_inputs == 12
    assert len(np.unique(s.input_coords[:, 1])) == 3  # one y per row


class GridEnv(gym.Env):
    """A flat 12-value observation that is a 3×4 grid, as its ``observation_grid`` says."""

    observation_space = spaces.Box(0, 1, (12,))
    action_space = spaces.Discrete(2)

    def __init__(self, grid=(3, 4)):
        self.observation_grid = grid


def test_a_flat_observation_lies_on_the_grid_its_env_names():
    flat = SubstrateAdapter.from_env(gym.wrappers.TimeLimit(GridEnv(), 10)).substrate
    grid = SubstrateAdapter.from_spaces(spaces.Box(0, 1, (3, 4)), spaces.Discrete(2)).substrate
    assert flat.input_shape == (3, 4)
    np.testing.assert_array_equal(flat.input_coords, grid.input_coords)
    line = SubstrateAdapter.from_spaces(GridEnv.observation_space, spaces.Discrete(2)).substrate
    assert line.input_shape == (12,)
    with pytest.raises(UnsupportedSpaceError, match=r"observation_grid \(5, 5\) does not hold"):
        SubstrateAdapter.from_env(GridEnv((5, 5)))


def test_recurrent_generic_substrate():
    adapter = SubstrateAdapter.from_spaces(
        spaces.Box(-1, 1, (2,)), spaces.Discrete(2), hidden=2, recurrent=True
    )
    assert {g.name: len(g) for g in adapter.substrate.groups} == {
        "input": 4,
        "recurrent": 16,
        "bias": 4,
    }
    assert adapter.substrate.activation_steps == 1


@pytest.mark.parametrize(
    "space, name",
    [
        (spaces.Dict({"a": spaces.Discrete(2)}), "Dict"),
        (spaces.Text(5), "Text"),
        (spaces.MultiBinary(3), "MultiBinary"),
        (spaces.Tuple((spaces.Discrete(2),)), "Tuple"),
    ],
)
def test_unsupported_observation_space_is_named(space, name):
    with pytest.raises(UnsupportedSpaceError, match=rf"observation space {name}.*Box and Discrete"):
        SubstrateAdapter.from_spaces(space, spaces.Discrete(2))


def test_unsupported_action_space_is_named():
    with pytest.raises(UnsupportedSpaceError, match="action space MultiDiscrete"):
        SubstrateAdapter.from_spaces(spaces.Box(-1, 1, (2,)), spaces.MultiDiscrete([2, 2]))


@requires_vivae
def test_vivae_gets_the_paper_substrate():
    env = gym.make("ViVAE-Road-v0", sensor_grid=(3, 5))
    adapter = SubstrateAdapter.from_env(env)
    s = adapter.substrate
    assert (s.n_inputs, s.n_neurons, s.n_parameters) == (15, 9, 225)
    assert (s.output_indices + 16).tolist() == [19, 21]
    assert s.coordinates == "polar"
    # The flat observation's inputs sit on the sensors' (3, 5) polar grid, ring-major.
    assert env.observation_space.shape == (15,) and s.input_shape == (3, 5)
    polar = env.unwrapped.sensor_polar.reshape(-1, 2)
    order = np.lexsort((polar[:, 1], polar[:, 0]))  # by ring, then angle left to right
    np.testing.assert_array_equal(order, np.arange(15))
    assert np.all(np.diff(s.input_coords[:5, 1]) > 0) and np.all(
        np.diff(s.input_coords[::5, 0]) > 0
    )


@requires_vivae
def test_the_vivae_layout_gets_every_input(rng):
    """Its sensor_polar places the 5 friction probes only; the substrate must still read all 10
    values (it had 5 inputs, and every rollout failed on the shape)."""
    env = gym.make("ViVAE-Road-v0", sensor_layout="vivae")
    adapter = SubstrateAdapter.from_env(env)
    s = adapter.substrate
    assert env.observation_space.shape == (10,) and s.n_inputs == 10
    assert s.input_shape == env.unwrapped.observation_grid == (2, 5)
    params = s.assemble(rng.normal(size=(2, s.n_parameters)))
    spec = RolloutSpec(
        "ViVAE-Road-v0",
        adapter,
        {"sensor_layout": "vivae", "max_episode_steps": 20},
        vectorization="native",
    )
    result = SerialEvaluator(spec).evaluate(params, seed=3)
    assert result.episode_lengths.tolist() == [[20], [20]]


def test_action_decoder_passes_bounded_outputs_through_and_clips_unbounded_ones():
    from hyper_trainers.core.adapter import ActionDecoder

    box = ActionDecoder("box", (2,), low=np.array([-1.0, -1.0]), high=np.array([1.0, 1.0]))
    outputs = np.array([[0.3, -0.999], [1.0, -1.0]])
    np.testing.assert_array_equal(box(outputs, "bipolar_sigmoid"), outputs.astype(np.float32))
    # identity is unbounded: out-of-range outputs are clipped to the action box.
    np.testing.assert_array_equal(box(np.array([[3.0, -7.0]]), "identity"), [[1.0, -1.0]])
    # a box that is not the activation's range is rescaled: sigmoid's (0, 1) onto [-2, 2].
    wide = ActionDecoder("box", (1,), low=np.array([-2.0]), high=np.array([2.0]))
    np.testing.assert_allclose(wide(np.array([[0.75]]), "sigmoid"), [[1.0]])


@pytest.mark.parametrize("activation", ["bipolar_sigmoid", "tanh", "sigmoid", "identity"])
def test_decoder_for_an_activation_equals_the_call(activation):
    box = SubstrateAdapter.from_spaces(spaces.Box(-1, 1, (3,)), spaces.Box(-1, 1, (2,)))
    shifted = SubstrateAdapter.from_spaces(
        spaces.Box(-1, 1, (3,)),
        spaces.Box(np.array([-2.0, 0.0]), np.array([2.0, 10.0]), dtype=np.float64),
    )
    discrete = SubstrateAdapter.from_spaces(spaces.Box(-1, 1, (3,)), spaces.Discrete(3, start=1))
    outputs = np.random.default_rng(0).uniform(-1.5, 1.5, (7, 2))
    for adapter, out in (
        (box, outputs),
        (shifted, outputs),
        (discrete, outputs[:, :1] * [1, 2, 3]),
    ):
        expected = adapter.action(out, activation)
        got = adapter.action.for_activation(activation)(out)
        np.testing.assert_array_equal(got, expected)
        assert got.dtype == expected.dtype


@pytest.mark.parametrize("env_id", list(CASES))
@pytest.mark.parametrize(("hidden", "recurrent"), [(0, False), (3, False), (0, True), (4, True)])
def test_planned_sizes_are_the_built_substrates(env_id, hidden, recurrent):
    """The plan a run's memory check reads is exact: the substrate built later has its sizes."""
    from hyper_trainers.core.adapter import planned_sizes
    from hyper_trainers.core.traits import env_traits

    env = gym.make(env_id)
    built = SubstrateAdapter.from_env(env, hidden=hidden, recurrent=recurrent).substrate
    assert planned_sizes(env, env_traits(env), hidden, recurrent) == built.sizes


@requires_vivae
@pytest.mark.parametrize("grid", [(3, 5), (1, 2), (7, 15)])
def test_planned_sizes_of_the_vivae_substrate(grid):
    from hyper_trainers.core.adapter import planned_sizes
    from hyper_trainers.core.traits import env_traits

    env = gym.make("ViVAE-Road-v0", sensor_grid=grid)
    built = SubstrateAdapter.from_env(env).substrate
    assert planned_sizes(env, env_traits(env), hidden=5) == built.sizes
    assert built.sizes.n_parameters == built.n_parameters > 0


def test_planned_sizes_refuse_what_the_adapter_refuses():
    from hyper_trainers.core.adapter import planned_sizes
    from hyper_trainers.core.traits import env_traits

    env = gym.make("CartPole-v1")
    env.observation_space = spaces.Dict({"a": spaces.Box(-1, 1, (2,))})
    with pytest.raises(UnsupportedSpaceError):
        SubstrateAdapter.from_env(env)
    with pytest.raises(UnsupportedSpaceError):
        planned_sizes(env, env_traits(env))
