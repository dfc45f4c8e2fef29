"""The two 1000-step trajectories logged from the original Java ViVAE, reproduced through the env.

After the k-th ``step``, ``info["x"], info["y"]`` must match row k+1 of the CSV (row 1 is the
pose the controller sees before its first action; docs/fidelity.md#reference-runs). The FRNN run
feeds the network our own observations, so the sensors are checked along the whole path too.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import vivae_gym  # noqa: F401


def load_run(path):
    lines = [line for line in path.read_text().splitlines() if line and not line.startswith("#")]
    header = lines[0].split(",")
    rows = [[float(v) for v in line.split(",")] for line in lines[1:] if line[0].isdigit()]
    return header, np.array(rows)


class FRNN:
    """The original's fully recurrent network: s ← σ(W [x, s, 1]), outputs s_0 and s_{n-1}."""

    def __init__(self, weights: np.ndarray) -> None:
        self.weights = weights
        self.state = np.zeros(len(weights))

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        z = self.weights @ np.concatenate([observation, self.state, [1.0]])
        self.state = 2.0 / (1.0 + np.exp(-z)) - 1.0
        return np.array([self.state[0], self.state[-1]])


def sin_weights() -> np.ndarray:
    return np.array([[2 * math.sin(4 + 7 * i + 3 * j) for j in range(13)] for i in range(2)])


def bias_weights() -> np.ndarray:
    weights = np.zeros((2, 13))
    weights[:, 12] = 3.0
    return weights


@pytest.mark.parametrize(
    ("run", "weights", "average_speed"),
    [
        ("arena2_bias_3_3.csv", bias_weights, 0.60989079),
        ("arena2_frnn_sin_weights.csv", sin_weights, 0.56419413),
    ],
)
def test_reference_run_is_reproduced(reference, run, weights, average_speed):
    header, rows = load_run(reference / "reference_runs" / run)
    env = gym.make(
        "ViVAE-Road-v0",
        scenario=str(reference / "scenarios" / "arena2.svg"),
        sensor_layout="vivae",
        control="vivae",
    )
    observation, info = env.reset(seed=0)
    assert (info["x"], info["y"]) == (rows[0, 1], rows[0, 2])
    network = FRNN(weights())
    inputs = header.index("d0") if "d0" in header else None
    errors, input_mismatches = [], 0
    for k in range(1000):
        if inputs is not None:
            logged = rows[k, inputs : inputs + 10]
            np.testing.assert_allclose(observation[:5], logged[:5], atol=2e-4)  # distance rays
            input_mismatches += int(np.sum(np.abs(observation[5:] - logged[5:]) > 1e-6))
        observation, reward, terminated, truncated, info = env.step(network(observation))
        errors.append(math.hypot(info["x"] - rows[k + 1, 1], info["y"] - rows[k + 1, 2]))
        dtheta = (info["heading"] - rows[k + 1, 3] + math.pi) % (2 * math.pi) - math.pi
        assert abs(dtheta) < 1e-2, f"heading differs at step {k + 1}"
        assert not terminated
        assert truncated == (k == 999)
    assert max(errors) < 0.05  # px; the issue asks for 1 px, we get ~0.01
    # A handful of friction probes sit within 1e-3 px of a road edge, where phys2d's float32
    # rounding and ours disagree about the side; nothing else may differ.
    assert input_mismatches <= 5
    assert info["odometer"] / 1001 == pytest.approx(average_speed, abs=1e-5)
