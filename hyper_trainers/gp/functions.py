"""The GP function registry: the elementary functions CPPFs are built from.

Each entry knows how to evaluate itself on whole arrays (one numpy call per tree node, over every
coordinate tuple of a connection group at once). The default set is the paper's (§3.3, eq. 1).
Formulas are printed by :mod:`hyper_trainers.gp.symbolic`, which holds each function's sympy form.

Numeric safety: every node's output is passed through :func:`sanitize`, which maps NaN to 0 and
clips to ±:data:`LIMIT`. With inputs bounded by ``LIMIT`` every registered function stays finite
(the largest intermediate is a product, ≤ 1e12), so no inf or NaN can appear anywhere in a tree,
however deep — and a user-added function that misbehaves is contained at its own node.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: Every node's output is clipped to [-LIMIT, LIMIT]. Weight mappings clip to [-1, 1] anyway, so
#: values this large are saturated long before the bound matters.
LIMIT = 1e6


def sanitize(values: np.ndarray) -> np.ndarray:
    """NaN → 0, ±inf and anything beyond ±LIMIT → ±LIMIT (in place on a fresh array)."""
    values = np.nan_to_num(values, copy=False, nan=0.0, posinf=LIMIT, neginf=-LIMIT)
    return np.clip(values, -LIMIT, LIMIT, out=values)


@dataclass(frozen=True)
class Function:
    """One elementary function of the GP function set.

    Attributes:
        name: registry key, also the name used in JSON.
        arity: number of arguments.
        apply: vectorised implementation, arrays (n,) → array (n,).
    """

    name: str
    arity: int
    apply: Callable[..., np.ndarray]

    def __post_init__(self) -> None:
        if self.arity < 1:
            raise ValueError(f"function '{self.name}': arity must be >= 1, got {self.arity}")

    def __call__(self, *args: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            return sanitize(np.asarray(self.apply(*args), dtype=np.float64))


def _gauss(x: np.ndarray) -> np.ndarray:
    return np.exp(-np.square(x))


def _gauss2(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.exp(-np.square(x - y))


def _sqrt_abs(x: np.ndarray) -> np.ndarray:
    return np.sqrt(np.abs(x))


#: The paper's function set, eq. (1): x+y, x·y, sin, cos, atan, √|x|, |x|, e^(−x²), e^(−(x−y)²).
FUNCTIONS: dict[str, Function] = {
    f.name: f
    for f in (
        Function("add", 2, np.add),
        Function("mul", 2, np.multiply),
        Function("sin", 1, np.sin),
        Function("cos", 1, np.cos),
        Function("atan", 1, np.arctan),
        Function("sqrt_abs", 1, _sqrt_abs),
        Function("abs", 1, np.abs),
        Function("gauss", 1, _gauss),
        Function("gauss2", 2, _gauss2),
    )
}


def get_function(name: str) -> Function:
    try:
        return FUNCTIONS[name]
    except KeyError:
        raise ValueError(
            f"unknown GP function '{name}'; choose from {', '.join(FUNCTIONS)}"
        ) from None
