"""The compiled step kernels: exact arithmetic, refusal of bad actions, batch independence."""

import math
from fractions import Fraction

import gymnasium as gym
import numpy as np
import pytest
from numba import njit

import vivae_gym  # noqa: F401 - registers the env
from vivae_gym import kernels
from vivae_gym.config import ViVAEConfig
from vivae_gym.scenario import load_scenario
from vivae_gym.simulation import Simulation


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(99)


@njit
def _fma_all(a, b, c, out):
    for i in range(a.shape[0]):
        out[i] = kernels.fma(a[i], b[i], c[i])


@njit
def _mul_all(a, b, out):
    for i in range(a.shape[0]):
        out[i, 0], out[i, 1] = kernels.complex_mul(a[i].real, a[i].imag, b[i].real, b[i].imag)


@njit
def _abs_all(z, out):
    for i in range(z.shape[0]):
        out[i] = kernels.complex_abs(z[i].real, z[i].imag)


@njit
def _rotation_all(angle, out):
    for i in range(angle.shape[0]):
        out[i] = kernels.rotation_of(angle[i])


def exact_fma(a: float, b: float, c: float) -> float:
    """a·b + c in exact rational arithmetic, rounded once (to nearest, ties to even)."""
    return float(Fraction(a) * Fraction(b) + Fraction(c))


def test_fma_rounds_once(rng):
    a, b, c = rng.normal(size=(3, 2000))
    c[:1000] = -(a[:1000] * b[:1000])  # cancellation: the fused result is the rounding error
    out = np.empty(2000)
    _fma_all(a, b, c, out)
    expected = [exact_fma(x, y, z) for x, y, z in zip(a, b, c, strict=True)]
    assert out.tolist() == expected
    assert np.count_nonzero(out[:1000]) > 900  # unfused, a·b - a·b would be 0 every time


def test_complex_mul_is_the_fused_formula(rng):
    a = rng.normal(size=500) + 1j * rng.normal(size=500)
    b = rng.normal(size=500) + 1j * rng.normal(size=500)
    out = np.empty((500, 2))
    _mul_all(a, b, out)
    for (re, im), x, y in zip(out, a, b, strict=True):
        assert re == exact_fma(x.real, y.real, -(x.imag * y.imag))
        assert im == exact_fma(x.real, y.imag, x.imag * y.real)
    np.testing.assert_allclose(out[:, 0] + 1j * out[:, 1], a * b, rtol=1e-15)


def test_complex_abs_special_values_and_accuracy(rng):
    special = np.array([0j, -0.0 + 0j, 3 + 4j, -3 - 4j, complex(math.inf, math.nan)])
    special = np.concatenate([special, [complex(math.nan, 1.0), complex(1.0, -math.inf)]])
    out = np.empty(len(special))
    _abs_all(special, out)
    assert out[:4].tolist() == [0.0, 0.0, 5.0, 5.0]
    assert math.isinf(out[4]) and math.isnan(out[5]) and math.isinf(out[6])
    z = rng.normal(size=5000) * 1e3 + 1j * rng.normal(size=5000)
    values = np.empty(5000)
    _abs_all(z, values)
    np.testing.assert_allclose(values, np.hypot(z.real, z.imag), rtol=4e-16, atol=0)


def test_rotation_is_numpy_complex_exp(rng):
    angle = np.concatenate([rng.uniform(-50, 50, 5000), [0.0, -0.0, math.pi, -math.pi / 2]])
    out = np.empty(len(angle), dtype=np.complex128)
    _rotation_all(angle, out)
    assert np.array_equal(out, np.exp(angle * 1j))


def _simulation(n: int) -> Simulation:
    sim = Simulation(load_scenario("road"), ViVAEConfig(), n)
    sim.reset([np.random.default_rng(i) for i in range(n)])
    return sim


def test_non_finite_actions_are_refused_before_anything_moves():
    sim = _simulation(3)
    sim.step(np.full((3, 2), 0.5))
    state, odometer = sim.world.state.copy(), sim.odometer.copy()
    actions = np.full((3, 2), 0.5)
    actions[2, 1] = np.nan
    with pytest.raises(ValueError, match="action must be finite"):
        sim.step(actions)
    assert np.array_equal(sim.world.state, state) and np.array_equal(sim.odometer, odometer)


def test_out_of_range_actions_are_clipped():
    wild, clipped = _simulation(2), _simulation(2)
    for t in range(30):
        actions = np.array([[3.0, -7.0], [0.2, 1.0 + t]])
        a = wild.step(actions)[0]
        b = clipped.step(np.clip(actions, -1.0, 1.0))[0]
        assert np.array_equal(a, b)
    assert np.array_equal(wild.world.state, clipped.world.state)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_a_robot_steps_the_same_in_any_batch(rng, dtype):
    """Robot k of a batch of 9 (strided float32 or float64 actions) replays a batch of one."""
    plan = rng.uniform(-1, 1, (200, 9, 4)).astype(dtype)[..., ::2]  # non-contiguous actions
    envs = gym.make_vec("ViVAE-Road-v0", num_envs=9, vectorization_mode="vector_entry_point")
    single = gym.make_vec("ViVAE-Road-v0", num_envs=1, vectorization_mode="vector_entry_point")
    envs.reset(seed=40)
    single.reset(seed=44)
    for t in range(200):
        obs, reward, *_ = envs.step(plan[t])
        obs1, reward1, *_ = single.step(plan[t, 4:5])
        assert np.array_equal(obs[4:5], obs1) and np.array_equal(reward[4:5], reward1)


def test_first_contacts_are_counted_per_robot():
    ids_sorted = np.array([3, 8, 20], dtype=np.uintp)  # robots 2, 0, 1 (by body id)
    order = np.array([2, 0, 1])
    records = np.array(
        [[8, 99, 1], [3, 20, 1], [20, 99, 0], [99, 98, 1], [20, 3, 1]], dtype=np.uintp
    )  # robot-wall, robot-robot, a continuing contact, wall-wall, robot-robot again
    counts = np.zeros(3, dtype=np.int64)
    assert kernels.count_first_contacts(records, ids_sorted, order, counts) == 5
    assert counts.tolist() == [1, 2, 2]
    counts[:] = 0
    assert kernels.count_first_contacts(records[2:4], ids_sorted, order, counts) == 0
    assert counts.tolist() == [0, 0, 0]


def test_the_simulation_refuses_actions_the_kernel_cannot_read():
    sim = _simulation(2)
    for bad in (np.zeros((2, 1)), np.zeros((3, 2)), np.zeros((2, 2), dtype=int)):
        with pytest.raises(ValueError, match=r"float array of shape \(2, 2\)"):
            sim.step(bad)
