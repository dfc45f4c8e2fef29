"""Batched recurrent networks: P individuals × B envs advanced together, one kernel call a step.

Every neuron updates synchronously from the previous state, as in the original ViVAE's controller
(``docs/fidelity.md#controller-network``):
h ← σ(W_in·x + W_rec·h + b), with h starting at 0 and σ the bipolar sigmoid by default. A layered
feed-forward net is the special case whose W_rec only links one layer to the next, run for as many
updates per input as it has neuron layers.

The weighted sums are a numba kernel (:func:`affine`) rather than a batched ``np.matmul``: at
evolution's sizes (tens of neurons) a step's cost is per call, not per weight, and the kernel
sums each neuron's terms in one fixed order (inputs, then neurons, then the bias), so a network's
output does not depend on the batch it runs in, the BLAS build or the CPU.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from hyper_trainers.core.activations import get_activation


@njit(cache=True, nogil=True)
def affine(
    x: np.ndarray, w: np.ndarray, y: np.ndarray, v: np.ndarray, c: np.ndarray, out: np.ndarray
) -> None:
    """``out[p, b] = x[p, b] @ w[p] + y[p, b] @ v[p] + c[p, b]``, summed term by term in order.

    Shapes: x (P, B, I), w (P, I, N), y (P, B, M), v (P, M, N), c and out (P, B, N); the loop
    over a neuron's outputs ``j`` is innermost so the compiler can vectorise it without
    reordering any sum.
    """
    n_p, n_b, n_i = x.shape
    n_m, n = y.shape[2], out.shape[2]
    for p in range(n_p):
        for b in range(n_b):
            for j in range(n):
                out[p, b, j] = 0.0
            for k in range(n_i):
                xk = x[p, b, k]
                for j in range(n):
                    out[p, b, j] += xk * w[p, k, j]
            for k in range(n_m):
                yk = y[p, b, k]
                for j in range(n):
                    out[p, b, j] += yk * v[p, k, j]
            for j in range(n):
                out[p, b, j] += c[p, b, j]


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

    @staticmethod
    def nbytes_for(pop: int, n_inputs: int, n_neurons: int) -> float:
        """Bytes of ``pop`` networks' dense parameters (float64 ``w_in``, ``w_rec``, ``bias``),
        as a float: the product of config values can exceed any integer type numpy has."""
        return 8.0 * pop * n_neurons * (n_inputs + n_neurons + 1)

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

    def to_json(self, index: int = 0) -> dict[str, list[Any]]:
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
        activation: a name from :data:`hyper_trainers.core.activations.ACTIVATIONS`.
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
        # Transposed once (the kernel's innermost loop runs over a row of W^T). A fused
        # activation's input scale is folded into the weights here, so the step applies its
        # ufunc in place.
        scale = self.activation.fused[0] if self.activation.fused else 1.0
        p, n = len(params), params.n_neurons
        self._w_in_t = np.ascontiguousarray(params.w_in.transpose(0, 2, 1) * scale)
        self._w_rec_t = np.ascontiguousarray(params.w_rec.transpose(0, 2, 1) * scale)
        self._bias = np.broadcast_to((params.bias * scale)[:, None, :], (p, batch, n))
        self._none = np.zeros((p, batch, 0))  # an empty second term
        self._none_w = np.zeros((p, 0, n))
        self._shape = (p, batch, n)
        self._input_shape = (p, batch, params.n_inputs)
        self.state = np.zeros(self._shape)

    def _activate(self, total: np.ndarray) -> np.ndarray:
        if self.activation.fused is not None:
            return self.activation.fused[1](total, out=total)
        return self.activation.fn(total)

    def _checked(self, inputs: np.ndarray) -> np.ndarray:
        """Inputs broadcast to (P, B, I) as floats, or a clear error (the kernel reads exactly
        that many values, unchecked)."""
        array = np.asarray(inputs)
        if array.dtype.kind != "f":
            array = array.astype(np.float64)
        try:
            return np.broadcast_to(array, self._input_shape)
        except ValueError:
            raise ValueError(
                f"network inputs of shape {array.shape} do not fit (P, B, I) = {self._input_shape}"
            ) from None

    def reset(self) -> None:
        """Zero every neuron's state (a fresh controller, as in the original)."""
        self.state[...] = 0.0

    def step(self, inputs: np.ndarray) -> np.ndarray:
        """Feed inputs (P, B, I) and return the new state (P, B, N), a new array."""
        if inputs.shape != self._input_shape or inputs.dtype.kind != "f":
            inputs = self._checked(inputs)
        total = np.empty(self._shape)
        if self.activation_steps == 1:
            affine(inputs, self._w_in_t, self.state, self._w_rec_t, self._bias, total)
            self.state = self._activate(total)
            return self.state
        drive = total
        affine(inputs, self._w_in_t, self._none, self._none_w, self._bias, drive)
        state = self.state
        for _ in range(self.activation_steps):
            total = np.empty(self._shape)
            affine(state, self._w_rec_t, self._none, self._none_w, drive, total)
            state = self._activate(total)
        self.state = state
        return state
