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
    """``out[j, b, p] = Σ_k x[k, b, p]·w[k, j, p] + Σ_k y[k, b, p]·v[k, j, p] + c[j, b, p]``,
    summed term by term in order (inputs, then neurons, then the bias).

    Shapes: x (I, B, P), w (I, N, P), y (M, B, P), v (M, N, P), c and out (N, B, P): the
    individuals are the innermost axis, so the compiler vectorises the loop over them (one
    weight of every individual at a time) without reordering any sum; with the neurons
    innermost (tens of them, not a multiple of the vector width) it was 2.5 times slower.
    """
    n_i, n_b, n_p = x.shape
    n_m, n = y.shape[0], out.shape[0]
    for j in range(n):
        for b in range(n_b):
            for p in range(n_p):
                out[j, b, p] = 0.0
            for k in range(n_i):
                for p in range(n_p):
                    out[j, b, p] += x[k, b, p] * w[k, j, p]
            for k in range(n_m):
                for p in range(n_p):
                    out[j, b, p] += y[k, b, p] * v[k, j, p]
            for p in range(n_p):
                out[j, b, p] += c[j, b, p]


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
        # In the kernel's layout (the individuals innermost, see affine) once. A fused
        # activation's input scale is folded into the weights here, so the step applies its
        # ufunc in place.
        scale = self.activation.fused[0] if self.activation.fused else 1.0
        p, n = len(params), params.n_neurons
        self._w_in_t = np.ascontiguousarray(params.w_in.transpose(2, 1, 0) * scale)
        self._w_rec_t = np.ascontiguousarray(params.w_rec.transpose(2, 1, 0) * scale)
        self._bias = np.broadcast_to((params.bias * scale).T[:, None, :], (n, batch, p))
        self._none = np.zeros((0, batch, p))  # an empty second term
        self._none_w = np.zeros((0, n, p))
        self._shape = (n, batch, p)
        self._input_shape = (p, batch, params.n_inputs)
        self._inputs = np.empty((params.n_inputs, batch, p))  # the step's inputs, transposed
        self._state = np.zeros(self._shape)

    @property
    def state(self) -> np.ndarray:
        """The neurons' states (P, B, N): a view of the kernel's layout."""
        return self._state.transpose(2, 1, 0)

    def _activate(self, total: np.ndarray) -> np.ndarray:
        if self.activation.fused is not None:
            return self.activation.fused[1](total, out=total)
        return self.activation.fn(total)

    def _take(self, inputs: np.ndarray) -> np.ndarray:
        """Inputs (P, B, I), broadcast and cast to float64, copied into the kernel's layout, or
        a clear error (the kernel reads exactly that many values, unchecked)."""
        array = np.asarray(inputs)
        if array.shape != self._input_shape:
            try:
                array = np.broadcast_to(array, self._input_shape)
            except ValueError:
                raise ValueError(
                    f"network inputs of shape {array.shape} do not fit (P, B, I) = "
                    f"{self._input_shape}"
                ) from None
        # float32 → float64 is exact, so the sums are those of the float32 inputs
        np.copyto(self._inputs, array.transpose(2, 1, 0), casting="unsafe")
        return self._inputs

    def reset(self) -> None:
        """Zero every neuron's state (a fresh controller, as in the original)."""
        self._state[...] = 0.0

    def step(self, inputs: np.ndarray) -> np.ndarray:
        """Feed inputs (P, B, I) and return the new state (P, B, N), a new array (a view of the
        kernel's layout)."""
        x = self._take(inputs)
        total = np.empty(self._shape)
        if self.activation_steps == 1:
            affine(x, self._w_in_t, self._state, self._w_rec_t, self._bias, total)
            self._state = self._activate(total)
            return self.state
        drive = total
        affine(x, self._w_in_t, self._none, self._none_w, self._bias, drive)
        state = self._state
        for _ in range(self.activation_steps):
            total = np.empty(self._shape)
            affine(state, self._w_rec_t, self._none, self._none_w, drive, total)
            state = self._activate(total)
        self._state = state
        return self.state
