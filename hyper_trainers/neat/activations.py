"""CPPN node functions, looked up by name: the paper's set (Buk et al. 2009, eq. 3).

2/(1+e^(−4.9x))−1 (Stanley's steepened sigmoid made bipolar), x, e^(−2.5x²), |x|, sin x, cos x.
The CPPN's outputs are restricted to the first (§3.4: "in order to constrain the output"); a
link-expression output (LEO) is a step, as in Verbancsics & Stanley (2011) and MultiNEAT, and is
no hidden node's choice. Unrelated to :mod:`hyper_trainers.core.activations`, the controller
neurons' functions.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def bipolar_steep_sigmoid(x: np.ndarray) -> np.ndarray:
    """2/(1+e^(−4.9x)) − 1, computed as tanh(2.45x) (the same function, without overflow)."""
    return np.tanh(2.45 * x)


def gauss(x: np.ndarray) -> np.ndarray:
    return np.exp(-2.5 * x * x)


def linear(x: np.ndarray) -> np.ndarray:
    return x


CPPN_FUNCTIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "bipolar_steep_sigmoid": bipolar_steep_sigmoid,
    "linear": linear,
    "gauss": gauss,
    "abs": np.abs,
    "sin": np.sin,
    "cos": np.cos,
}


def step(x: np.ndarray) -> np.ndarray:
    """1 where x > 0, else 0 (NaN included): the LEO's activation (MultiNEAT's unsigned step,
    which fires above 0.5 plus the neuron's shift, at shift −0.5)."""
    return np.where(x > 0, 1.0, 0.0)


#: The CPPN outputs' function.
OUTPUT_FUNCTION = "bipolar_steep_sigmoid"
#: A link-expression output's function.
LEO_FUNCTION = "step"
#: Every function a CPPN node may have: the hidden nodes' choices and the LEO's step.
NODE_FUNCTIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    **CPPN_FUNCTIONS,
    LEO_FUNCTION: step,
}


def check_functions(names: tuple[str, ...]) -> None:
    """ValueError naming the first unknown function."""
    for name in names:
        if name not in CPPN_FUNCTIONS:
            raise ValueError(
                f"unknown CPPN function '{name}'; choose from {', '.join(CPPN_FUNCTIONS)}"
            )
