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
        # Transposed (and, for one update per step, stacked as [W_in | W_rec]) once, so that a
        # step is a single batched matmul (P, B, I + N) @ (P, I + N, N). A fused activation's
        # input scale is folded into the weights here, so the step applies its ufunc in place.
        scale = self.activation.fused[0] if self.activation.fused else 1.0
        n_in = params.n_inputs
        self._n_in = n_in
        self._w_in_t = np.ascontiguousarray(params.w_in.transpose(0, 2, 1)) * scale
        self._w_rec_t = np.ascontiguousarray(params.w_rec.transpose(0, 2, 1)) * scale
        self._w_t = np.ascontiguousarray(np.concatenate([self._w_in_t, self._w_rec_t], axis=1))
        self._buffer = np.zeros((len(params), batch, n_in + params.n_neurons))
        self._bias = params.bias[:, None, :] * scale
        self.state = np.zeros((len(params), batch, params.n_neurons))

    def _activate(self, total: np.ndarray) -> np.ndarray:
        if self.activation.fused is not None:
            return self.activation.fused[1](total, out=total)
        return self.activation.fn(total)

    def reset(self) -> None:
        """Zero every neuron's state (a fresh controller, as in the original)."""
        self.state[...] = 0.0

    def step(self, inputs: np.ndarray) -> np.ndarray:
        """Feed inputs (P, B, I) and return the new state (P, B, N)."""
        if self.activation_steps == 1:
            buffer = self._buffer
            buffer[..., : self._n_in] = inputs
            buffer[..., self._n_in :] = self.state
            total = np.matmul(buffer, self._w_t)
            total += self._bias
            self.state = self._activate(total)
            return self.state
        drive = np.matmul(inputs, self._w_in_t)
        drive += self._bias
        state = self.state
        for _ in range(self.activation_steps):
            total = np.matmul(state, self._w_rec_t)
            total += drive
            state = self._activate(total)
        self.state = state
        return state
