from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from hyper_testing import requires_vivae

from hyper_trainers.core.adapter import SubstrateAdapter
from hyper_trainers.core.rollout import Evaluation, Rollout, RolloutSpec, generation_seed


def cartpole_spec(**kw) -> RolloutSpec:
    adapter = SubstrateAdapter.from_env(gym.make("CartPole-v1"))
    return RolloutSpec("CartPole-v1", adapter, **kw)


def vivae_spec() -> RolloutSpec:
    kwargs = {"sensor_grid": (3, 5)}
    adapter = SubstrateAdapter.from_env(gym.make("ViVAE-Road-v0", **kwargs))
    return RolloutSpec(
        "ViVAE-Road-v0", adapter, kwargs, fitness="average_speed", vectorization="native"
    )


def random_params(spec, rng, pop=6):
    s = spec.adapter.substrate
    return s.assemble(rng.normal(size=(pop, s.n_parameters)))


def test_generation_seed_is_deterministic_and_varies():
    assert generation_seed(0, 3) == generation_seed(0, 3)
    seeds = {generation_seed(s, g) for s in range(3) for g in range(50)}
    assert len(seeds) == 150 and all(0 <= x < 2**31 for x in seeds)


def test_returns_match_a_manual_single_env_loop(rng):
    spec = cartpole_spec(episodes=2)
    params = random_params(spec, rng, pop=3)
    result = Rollout().run(spec, params, seed=100)
    s = spec.adapter.substrate
    for p in range(3):
        for k in range(2):
            env = gym.make("CartPole-v1")
            obs, _ = env.reset(seed=100 + p * 2 + k)  # the seeding contract
            h = np.zeros(s.n_neurons)
            total, done = 0.0, False
            while not done:
                z = params.w_in[p] @ obs + params.w_rec[p] @ h + params.bias[p]
                h = 2 / (1 + np.exp(-z)) - 1
                obs, r, term, trunc, _ = env.step(int(np.argmax(h[s.output_indices])))
                total += r
                done = term or trunc
            assert result.episode_returns[p, k] == pytest.approx(total)
    np.testing.assert_allclose(result.fitness, result.episode_returns.mean(axis=1))
    assert result.env_steps == result.episode_lengths.sum()


def test_chunks_see_the_same_episodes(rng):
    spec = cartpole_spec(episodes=3)
    params = random_params(spec, rng, pop=7)
    rollout = Rollout()
    whole = rollout.run(spec, params, seed=5)
    parts = Evaluation.concatenate(
        [rollout.run(spec, params[a:b], 5, a) for a, b in [(0, 3), (3, 4), (4, 7)]]
    )
    np.testing.assert_array_equal(whole.episode_returns, parts.episode_returns)
    assert whole.env_steps == parts.env_steps


def test_mean_reward_and_info_key_fitness(rng):
    params = random_params(cartpole_spec(), rng, pop=4)
    ret = Rollout().run(cartpole_spec(episodes=2), params, 1)
    mean = Rollout().run(cartpole_spec(episodes=2, fitness="mean_reward"), params, 1)
    np.testing.assert_allclose(mean.episode_fitness, ret.episode_returns / ret.episode_lengths)
    adapter = SubstrateAdapter.from_env(gym.make("slow_env:SlowSine-v0"))
    spec = RolloutSpec("slow_env:SlowSine-v0", adapter, {"delay": 0.0}, fitness="t")
    s = adapter.substrate
    info = Rollout().run(spec, s.assemble(rng.normal(size=(2, s.n_parameters))), 3)
    np.testing.assert_array_equal(info.fitness, [50, 50])  # "t" at the last step
    with pytest.raises(KeyError, match="not reported"):
        Rollout().run(cartpole_spec(fitness="nope"), params, 1)


def test_native_vector_path_runs_the_population_in_one_batch(rng):
    spec = cartpole_spec(episodes=2, vectorization="native")
    params = random_params(spec, rng, pop=5)
    rollout = Rollout()
    a = rollout.run(spec, params, 9)
    (env,) = rollout._envs.values()
    assert type(env.unwrapped).__name__ == "CartPoleVectorEnv" and env.num_envs == 10
    b = rollout.run(spec, params, 9)  # the cached env is reseeded: same result
    np.testing.assert_array_equal(a.episode_returns, b.episode_returns)
    assert np.all(a.episode_lengths >= 8) and np.all(a.episode_lengths <= 500)


def test_max_steps_caps_episodes(rng):
    spec = cartpole_spec(max_steps=5)
    result = Rollout().run(spec, random_params(spec, rng), 0)
    assert result.episode_lengths.max() <= 5


@requires_vivae
def test_vivae_native_rollout_reports_average_speed(rng):
    spec = vivae_spec()
    s = spec.adapter.substrate
    params = s.assemble(rng.normal(size=(4, s.n_parameters)))
    result = Rollout().run(spec, params, 0)
    assert np.all((result.fitness >= 0) & (result.fitness <= 1))
    np.testing.assert_allclose(result.fitness, result.episode_returns[:, 0] / 1000, atol=1e-6)


@requires_vivae
def test_vivae_reused_env_replays_an_episode():
    # Evaluators keep their envs between generations, so a reset must replay exactly.
    spec = vivae_spec()
    s = spec.adapter.substrate
    weights = np.random.default_rng(0).uniform(-3, 3, size=(2, 16, s.n_parameters))
    first_population, other_population = s.assemble(weights[0]), s.assemble(weights[1])
    rollout = Rollout()
    first = rollout.run(spec, first_population, 5)
    rollout.run(spec, other_population, 5)  # other controllers in the same env
    again = rollout.run(spec, first_population, 5)
    np.testing.assert_array_equal(first.fitness, again.fitness)


@requires_vivae
@pytest.mark.parametrize("max_steps", [None, 37])
def test_vivae_lean_rollout_equals_a_loop_over_the_full_info(rng, max_steps):
    # The rollout asks the env for its fitness key only and reads it once every episode is
    # over; a plain loop over the env's full info must give the same numbers, bit for bit.
    from hyper_trainers.core.envs import make_vector_env
    from hyper_trainers.core.network import BatchedNetwork

    spec = replace(vivae_spec(), max_steps=max_steps)
    params = random_params(spec, rng, pop=5)
    result = Rollout().run(spec, params, 9)
    envs = make_vector_env(spec.env_id, spec.env_kwargs, 5, "native")
    net = BatchedNetwork(params)
    obs, info = envs.reset(seed=9)
    returns = np.zeros(5)
    for _ in range(max_steps or 1000):
        state = net.step(spec.adapter.observation(obs).reshape(5, 1, -1))
        actions = spec.adapter.action(state[..., spec.adapter.substrate.output_indices][:, 0])
        obs, reward, _, _, info = envs.step(actions)
        returns += reward
    np.testing.assert_array_equal(result.fitness, info["average_speed"])
    np.testing.assert_array_equal(result.episode_returns[:, 0], returns)
    assert result.env_steps == 5 * (max_steps or 1000)
