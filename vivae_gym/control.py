"""Control laws: how the two wheel outputs become thrust and a change of angular velocity.

A law maps a robot's (left, right) outputs in [-1, 1] and its speed measured on the previous step
to ``(thrust px/s, delta_omega rad/s)``. Each law is written once, as a scalar function compiled
by numba in :mod:`vivae_gym.kernels` (with every other compiled function, see there why), which
the simulation's step kernel calls robot by robot; the array functions in :data:`CONTROL_LAWS`
(``(N, 2)`` actions in, ``(N,)`` arrays out) run the same compiled code, so the env's
``control=`` argument, the docs and the tests share one list and one arithmetic.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from .kernels import (
    DIFFERENTIAL,
    MAX_THRUST,
    THRUST_GAIN,
    TURN_RATE,
    VIVAE,
    control_all,
    differential_law,
    vivae_law,
)

if TYPE_CHECKING:
    from numba.core.dispatcher import Dispatcher

ControlLaw = Callable[[np.ndarray, np.ndarray, float], tuple[np.ndarray, np.ndarray]]

__all__ = [
    "CONTROL_LAWS",
    "DIFFERENTIAL",
    "MAX_THRUST",
    "THRUST_GAIN",
    "TURN_RATE",
    "VIVAE",
    "differential_control",
    "differential_law",
    "get_control_law",
    "vivae_control",
    "vivae_law",
]


def _array_law(law: int, scalar: Dispatcher, name: str) -> ControlLaw:
    def apply(
        action: np.ndarray, previous_speed: np.ndarray, max_speed: float
    ) -> tuple[np.ndarray, np.ndarray]:
        action = np.ascontiguousarray(action, dtype=np.float64)
        if action.ndim != 2 or action.shape[1] != 2:
            raise ValueError(f"{name}: action must have shape (N, 2), got {action.shape}")
        previous_speed = np.ascontiguousarray(previous_speed, dtype=np.float64)
        if previous_speed.shape != (len(action),):
            raise ValueError(
                f"{name}: previous_speed must have shape ({len(action)},), "
                f"got {previous_speed.shape}"
            )
        thrust, turn = np.empty(len(action)), np.empty(len(action))
        control_all(law, action, previous_speed, float(max_speed), thrust, turn)
        return thrust, turn

    apply.__name__ = apply.__qualname__ = name
    apply.__doc__ = (
        f"Array form of :func:`{scalar.py_func.__name__}`: actions (N, 2) → (thrust, turn).\n\n"
    )
    apply.__doc__ += scalar.py_func.__doc__ or ""
    apply.code = law  # type: ignore[attr-defined]
    return apply


vivae_control = _array_law(VIVAE, vivae_law, "vivae_control")
differential_control = _array_law(DIFFERENTIAL, differential_law, "differential_control")

CONTROL_LAWS: dict[str, ControlLaw] = {
    "vivae": vivae_control,
    "differential": differential_control,
}


def get_control_law(name: str) -> ControlLaw:
    """Look a law up by name, with an error that lists the known ones."""
    try:
        return CONTROL_LAWS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown control law {name!r}; choose one of {sorted(CONTROL_LAWS)}"
        ) from None
