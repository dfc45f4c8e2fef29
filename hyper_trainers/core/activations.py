"""Neuron activation functions, looked up by name.

Each entry carries its output range so the env adapter can rescale network outputs to an action
space's bounds without knowing which function produced them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Activation:
    """An elementwise activation and the range its outputs are rescaled from.

    Attributes:
        fn: the function, applied in place-friendly form to float64 arrays.
        low: the lower end of the range mapped onto an action's lower bound.
        high: the upper end; unbounded functions use (-1, 1) and their outputs are clipped.
        fused: optionally (scale, ufunc) with fn(x) == ufunc(scale · x) exactly; the network
            then folds ``scale`` into its weights once and applies ``ufunc`` in place.
        bounded: whether outputs never leave [low, high] (so no clipping is needed).
    """

    fn: Callable[[np.ndarray], np.ndarray]
    low: float = -1.0
    high: float = 1.0
    fused: tuple[float, np.ufunc] | None = None
    bounded: bool = True


def bipolar_sigmoid(x: np.ndarray) -> np.ndarray:
    """2 / (1 + e^(-x)) - 1, the paper's neuron; computed as tanh(x / 2), which is the same
    function without overflow for large |x|."""
    return np.tanh(0.5 * x)


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (np.tanh(0.5 * x) + 1.0)


ACTIVATIONS: dict[str, Activation] = {
    # Scaling by 0.5 (a power of two) is exact, so folding it into the weights changes nothing.
    "bipolar_sigmoid": Activation(bipolar_sigmoid, fused=(0.5, np.tanh)),
    "tanh": Activation(np.tanh, fused=(1.0, np.tanh)),
    "sigmoid": Activation(_sigmoid, 0.0, 1.0),
    "identity": Activation(lambda x: x, bounded=False),
    "relu": Activation(lambda x: np.maximum(x, 0.0), 0.0, 1.0, bounded=False),
    "sin": Activation(np.sin),
    "gauss": Activation(lambda x: np.exp(-(x * x)), 0.0, 1.0),
}


def get_activation(name: str) -> Activation:
    """The activation called ``name``; a clear error lists the known ones."""
    try:
        return ACTIVATIONS[name]
    except KeyError:
        raise ValueError(
            f"unknown activation '{name}'; choose one of {', '.join(ACTIVATIONS)}"
        ) from None
