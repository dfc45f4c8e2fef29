"""Batched recurrent networks: P individuals × B envs advanced in one set of matrix products.

Every neuron updates synchronously from the previous state (``SEMANTICS.md`` §5):
h ← σ(W_in·x + W_rec·h + b), with h starting at 0 and σ the bipolar sigmoid by default. A layered
feed-forward net is the special case whose W_rec only links one layer to the next, run for as many
updates per input as it has neuron layers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hyper_trainers.activations import get_activation


@dataclass(frozen=True, eq=False)
class NetworkParams:
    """Dense parameters of P networks with N neurons and I inputs.

    Attributes:
        w_in: (P, N, I) input weights; ``w_in[p, i, j]`` multiplies input j into neuron i.
        w_rec: (P, N, N) neuron weights; ``w_rec[p, i, j]`` multiplies neuron j's state.
        bias: (P, N) biases.
    """

    w_in: np.ndarray
    w_rec: np.ndarray
    bias: np.ndarray

    def __post_init__(self) -> None:
        w_in = np.asarray(self.w_in, dtype=np.float64)
        w_rec = np.asarray(self.w_rec, dtype=np.float64)
        bias = np.asarray(self.bias, dtype=np.float64)
        if w_in.ndim == 2:
            w_in, w_rec, bias = w_in[None], w_rec[None], bias[None]
        p, n, _ = w_in.shape
        if w_rec.shape != (p, n, n) or bias.shape != (p, n):
            raise ValueError(
                f"inconsistent network shapes: w_in {w_in.shape}, w_rec {w_rec.shape}, "
                f"bias {bias.shape}"
            )
        object.__setattr__(self, "w_in", w_in)
        object.__setattr__(self, "w_rec", w_rec)
        object.__setattr__(self, "bias", bias)

    def __len__(self) -> int:
        return self.w_in.shape[0]

    @property
    def n_neurons(self) -> int:
        return self.w_in.shape[1]

    @property
    def n_inputs(self) -> int:
        return self.w_in.shape[2]

    def __getitem__(self, index: slice | int | np.ndarray) -> NetworkParams:
        if isinstance(index, int):
            index = slice(index, index + 1)
        return NetworkParams(self.w_in[index], self.w_rec[index], self.bias[index])

    @staticmethod
    def concatenate(parts: Sequence[NetworkParams]) -> NetworkParams:
        return NetworkParams(
            np.concatenate([p.w_in for p in parts]),
            np.concatenate([p.w_rec for p in parts]),
            np.concatenate([p.bias for p in parts]),
        )

    def to_json(self, index: int = 0) -> dict[str, list]:
        """One individual's weights as nested lists (human-readable ``best.json``)."""
        return {
            "w_in": self.w_in[index].tolist(),
            "w_rec": self.w_rec[index].tolist(),
            "bias": self.bias[index].tolist(),
        }


class BatchedNetwork:
    """P networks, each driving B environments, stepped together.

    Args:
        params: the P networks.
        batch: environments (episodes) per individual; each has its own state.
        activation: a name from :data:`hyper_trainers.activations.ACTIVATIONS`.
        activation_steps: synchronous updates per :meth:`step` (see ``Substrate``).
    """

    def __init__(
        self,
        params: NetworkParams,
        batch: int = 1,
        activation: str = "bipolar_sigmoid",
        activation_steps: int = 1,
    ) -> None:
        self.params = params
        self.batch = batch
        self.activation = get_activation(activation)
        self.activation_steps = activation_steps
        # Transposed once so that a step is (P, B, I) @ (P, I, N): one batched matmul per term.
        self._w_in_t = np.ascontiguousarray(params.w_in.transpose(0, 2, 1))
        self._w_rec_t = np.ascontiguousarray(params.w_rec.transpose(0, 2, 1))
        self._has_rec = bool(np.any(params.w_rec))
        self._bias = params.bias[:, None, :]
        self.state = np.zeros((len(params), batch, params.n_neurons))

    def reset(self) -> None:
        """Zero every neuron's state (a fresh controller, as in the original)."""
        self.state[...] = 0.0

    def step(self, inputs: np.ndarray) -> np.ndarray:
        """Feed inputs (P, B, I) and return the new state (P, B, N)."""
        drive = np.matmul(inputs, self._w_in_t)
        drive += self._bias
        state = self.state
        for _ in range(self.activation_steps):
            total = drive + np.matmul(state, self._w_rec_t) if self._has_rec else drive
            state = self.activation.fn(total)
        self.state = state
        return state
