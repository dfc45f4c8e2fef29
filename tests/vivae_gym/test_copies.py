"""Copies of a running env (``pickle``, ``copy.deepcopy``) continue exactly where it is."""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest

from tests.vivae_gym.builders import scenario, surface
from vivae_gym import ViVAEEnv, ViVAEVectorEnv
from vivae_gym.chipmunk import bias_velocities

COPIERS = {
    "deepcopy": copy.deepcopy,
    "pickle": lambda env: pickle.loads(pickle.dumps(env)),
}

#: A robot on road with a 20 px crate 24 px ahead of it.
CRATE = scenario(
    200,
    300,
    [(100.0, 250.0, 0.0)],
    [surface("road", (0, 0, 200, 300))],
    movable=[(90, 200, 20, 20)],
)


def steps(env, actions):
    """Everything ``env`` returns for ``actions``, as comparable bytes and reprs."""
    out = []
    for action in actions:
        observation, reward, terminated, truncated, info = env.step(action)
        out.append((np.asarray(observation).tobytes(), repr((reward, terminated, truncated, info))))
    return out


def actions(rng, count, shape=(2,)):
    return list(rng.uniform(-1, 1, (count, *shape)).astype(np.float32))


@pytest.mark.parametrize("copier", list(COPIERS.values()), ids=list(COPIERS))
def test_a_copy_of_the_made_env_continues_its_episode_and_the_next(copier):
    env = gym.make(
        "ViVAE-Road-v0",
        max_episode_steps=80,
        start="random",
        start_position_noise=5.0,
        start_heading_noise=0.3,
    )
    rng = np.random.default_rng(0)
    env.reset(seed=4)
    steps(env, actions(rng, 50))
    clone = copier(env)  # TimeLimit, OrderEnforcing, PassiveEnvChecker and the env
    assert clone.unwrapped is not env.unwrapped
    rest = actions(rng, 30)
    original, copied = steps(env, rest), steps(clone, rest)
    assert copied == original
    assert "True, {" in original[-1][1] and "True, {" not in original[-2][1]  # truncated at 80
    # Unseeded resets draw the same start from the copied np_random.
    (o1, i1), (o2, i2) = env.reset(), clone.reset()
    np.testing.assert_array_equal(o1, o2)
    assert i1 == i2
    more = actions(rng, 40)
    assert steps(clone, more) == steps(env, more)


def test_a_copy_does_not_share_state_with_its_original():
    env = ViVAEEnv()
    rng = np.random.default_rng(1)
    env.reset(seed=0)
    steps(env, actions(rng, 20))
    before = env.simulation.info_of(0), env.simulation.world.state.copy()
    clone = copy.deepcopy(env)
    steps(clone, actions(rng, 40))
    assert (env.simulation.info_of(0), env.simulation.world.state.tolist()) == (
        before[0],
        before[1].tolist(),
    )
    assert clone.simulation.info_of(0) != before[0]
    clone.reset(seed=9)
    assert env.np_random.bit_generator.state != clone.np_random.bit_generator.state


@pytest.mark.parametrize("copier", list(COPIERS.values()), ids=list(COPIERS))
def test_a_copy_taken_while_pushing_a_crate_moves_it_as_the_original(copier):
    env = ViVAEEnv(scenario=CRATE)
    env.reset(seed=0)
    ahead = np.ones(2, np.float32)
    steps(env, [ahead] * 60)
    world = env.simulation.world
    crate = world.num_robots
    # The robot is pushing the crate: in contact, with correction velocities.
    assert np.abs(bias_velocities(world.bodies)).max() > 0
    assert env.simulation.position[crate, 1] < 210 - 5  # moved from its home at y = 210
    clone = copier(env)
    drive = [np.array([1.0, 0.6 + 0.4 * np.sin(k / 7)], np.float32) for k in range(150)]
    assert steps(clone, drive) == steps(env, drive)
    np.testing.assert_array_equal(clone.simulation.world.state, world.state)


@pytest.mark.parametrize("copier", list(COPIERS.values()), ids=list(COPIERS))
def test_a_vector_env_copy_continues_through_autoresets(copier):
    envs = ViVAEVectorEnv(
        3, scenario=CRATE, max_episode_steps=40, start_position_noise=3.0, shared_arena=True
    )
    rng = np.random.default_rng(2)
    envs.reset(seed=5)
    steps(envs, actions(rng, 40, (3, 2)))  # the last step truncates: the next one autoresets
    pending = copier(envs)
    assert pending._restarting
    later = actions(rng, 70, (3, 2))
    assert steps(pending, later) == steps(envs, later)  # autoreset at 41, mid-episode at 110
    mid_episode = copier(envs)
    more = actions(rng, 60, (3, 2))
    assert steps(mid_episode, more) == steps(envs, more)
    (o1, i1), (o2, i2) = envs.reset(), mid_episode.reset()  # unseeded: the copied generators
    np.testing.assert_array_equal(o1, o2)
    assert repr(i1) == repr(i2)
    assert not mid_episode._nothing.flags.writeable


def test_a_rendering_env_copy_opens_its_own_renderer():
    pytest.importorskip("pygame")
    env = ViVAEEnv(render_mode="rgb_array")
    env.reset(seed=0)
    steps(env, [np.ones(2, np.float32)] * 5)
    picture = env.render()
    clone = copy.deepcopy(env)
    assert clone._renderer is None and env._renderer is not None
    np.testing.assert_array_equal(clone.render(), picture)
    assert clone._renderer is not env._renderer
    envs = ViVAEVectorEnv(2, render_mode="rgb_array")
    envs.reset(seed=0)
    pictures = envs.render()
    clones = pickle.loads(pickle.dumps(envs))
    assert clones._renderers == []
    np.testing.assert_array_equal(np.stack(clones.render()), np.stack(pictures))
    for e in (env, clone, envs, clones):
        e.close()


def test_copying_keeps_what_the_contact_carries_into_the_next_step():
    """The crate's contact impulses, the bodies' correction velocities and the polygons' vertex
    numbering survive a copy: its next step is the step of an env never copied. (Later steps
    may differ from that env in the last bits: chipmunk's spatial index remembers each touching
    pair's closest features, which pymunk cannot copy, so the original moves onto the rebuilt
    space with its copy.)"""
    copied, twin = ViVAEEnv(scenario=CRATE), ViVAEEnv(scenario=CRATE)
    ahead = [np.ones(2, np.float32)] * 60
    for env in (copied, twin):
        env.reset(seed=0)
        steps(env, ahead)
    clone = copy.deepcopy(copied)
    assert steps(clone, ahead[:1]) == steps(copied, ahead[:1]) == steps(twin, ahead[:1])
