"""Control laws: how the two wheel outputs become thrust and a change of angular velocity.

A law maps a robot's (left, right) outputs in [-1, 1] and its speed measured on the previous step
to ``(thrust px/s, delta_omega rad/s)``. Each law is written once, as a scalar function compiled
by numba, which the simulation's step kernel calls robot by robot; the array functions in
:data:`CONTROL_LAWS` (``(N, 2)`` actions in, ``(N,)`` arrays out) run the same compiled code, so
the env's ``control=`` argument, the docs and the tests share one list and one arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numba import njit

ControlLaw = Callable[[np.ndarray, np.ndarray, float], tuple[np.ndarray, np.ndarray]]

#: The original FRNN controller's constants (SEMANTICS.md §3.2), not Robot.java's 15 and 80.
THRUST_GAIN = 5.0
MAX_THRUST = 10.0
TURN_RATE = 10.0

#: Law codes, the step kernel's way of naming a law.
VIVAE, DIFFERENTIAL = 0, 1


@njit(cache=True, nogil=True)
def vivae_law(left: float, right: float, previous_speed: float, max_speed: float):
    """The original ViVAE law: "steering angle proportional to inverse actual speed".

    Thrust is ``5 (l + r)`` clipped to [0, 10] (no reverse, no brake). The turn has a fixed size
    ``10 (1 - v_prev / v_max)`` and only its sign comes from the outputs: clockwise (towards the
    robot's right) when ``r > l``, otherwise anticlockwise, ties included. ``v_prev`` is the speed
    measured one step earlier, as in the original.
    """
    thrust = min(max((left + right) * THRUST_GAIN, 0.0), MAX_THRUST)
    size = max(previous_speed * (-TURN_RATE / max_speed) + TURN_RATE, 0.0)
    return thrust, math.copysign(size, (1.0 if right > left else 0.0) - 0.5)  # ties turn left


@njit(cache=True, nogil=True)
def differential_law(left: float, right: float, previous_speed: float, max_speed: float):
    """A plain differential drive: thrust from the wheels' mean, turn from their difference.

    Thrust ``5 (l + r)`` in [-10, 10] (reverse allowed); the turn ``5 (l - r)`` rad/s is
    proportional to the wheel difference and independent of speed. A faster left wheel turns the
    robot right (clockwise on screen), as a real two-wheeled robot does.
    """
    return THRUST_GAIN * (left + right), (TURN_RATE / 2.0) * (left - right)


@njit(cache=True, nogil=True)
def control(law: int, left: float, right: float, previous_speed: float, max_speed: float):
    """The law with code ``law`` (:data:`VIVAE` or :data:`DIFFERENTIAL`) for one robot."""
    if law == VIVAE:
        return vivae_law(left, right, previous_speed, max_speed)
    return differential_law(left, right, previous_speed, max_speed)


@njit(cache=True, nogil=True)
def _control_all(law, action, previous_speed, max_speed, thrust, turn):
    for i in range(action.shape[0]):
        thrust[i], turn[i] = control(law, action[i, 0], action[i, 1], previous_speed[i], max_speed)


def _array_law(law: int, scalar: Callable, name: str) -> ControlLaw:
    def apply(
        action: np.ndarray, previous_speed: np.ndarray, max_speed: float
    ) -> tuple[np.ndarray, np.ndarray]:
        action = np.ascontiguousarray(action, dtype=np.float64).reshape(-1, 2)
        previous_speed = np.ascontiguousarray(previous_speed, dtype=np.float64)
        if previous_speed.shape != (len(action),):
            raise ValueError(
                f"{name}: previous_speed must have shape ({len(action)},), "
                f"got {previous_speed.shape}"
            )
        thrust, turn = np.empty(len(action)), np.empty(len(action))
        _control_all(law, action, previous_speed, float(max_speed), thrust, turn)
        return thrust, turn

    apply.__name__ = apply.__qualname__ = name
    apply.__doc__ = f"Array form of :func:`{scalar.__name__}`: actions (N, 2) → (thrust, turn).\n\n"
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
