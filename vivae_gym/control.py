"""Control laws: how the two wheel outputs become thrust and a change of angular velocity.

A law maps actions ``(N, 2)`` in [-1, 1] (left, right) and each robot's speed measured on the
previous step to ``(thrust px/s, delta_omega rad/s)``. Laws live in :data:`CONTROL_LAWS` so the
env's ``control=`` argument, the docs and the tests share one list.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

ControlLaw = Callable[[np.ndarray, np.ndarray, float], tuple[np.ndarray, np.ndarray]]

#: The original FRNN controller's constants (SEMANTICS.md §3.2), not Robot.java's 15 and 80.
THRUST_GAIN = 5.0
MAX_THRUST = 10.0
TURN_RATE = 10.0


def vivae_control(
    action: np.ndarray, previous_speed: np.ndarray, max_speed: float
) -> tuple[np.ndarray, np.ndarray]:
    """The original ViVAE law: "steering angle proportional to inverse actual speed".

    Thrust is ``5 (l + r)`` clipped to [0, 10] (no reverse, no brake). The turn has a fixed size
    ``10 (1 - v_prev / v_max)`` and only its sign comes from the outputs: clockwise (towards the
    robot's right) when ``r > l``, otherwise anticlockwise, ties included. ``v_prev`` is the speed
    measured one step earlier, as in the original.
    """
    left, right = action[:, 0], action[:, 1]
    thrust = np.minimum(np.maximum((left + right) * THRUST_GAIN, 0.0), MAX_THRUST)
    size = np.maximum(previous_speed * (-TURN_RATE / max_speed) + TURN_RATE, 0.0)
    return thrust, np.copysign(size, (right > left) - 0.5)  # ties turn left


def differential_control(
    action: np.ndarray, previous_speed: np.ndarray, max_speed: float
) -> tuple[np.ndarray, np.ndarray]:
    """A plain differential drive: thrust from the wheels' mean, turn from their difference.

    Thrust ``5 (l + r)`` in [-10, 10] (reverse allowed); the turn ``5 (l - r)`` rad/s is
    proportional to the wheel difference and independent of speed. A faster left wheel turns the
    robot right (clockwise on screen), as a real two-wheeled robot does.
    """
    left, right = action[:, 0], action[:, 1]
    thrust = THRUST_GAIN * (left + right)
    turn = (TURN_RATE / 2.0) * (left - right)
    return thrust, turn


# Laws whose thrust is never negative let the actuator skip the reverse-thrust cap.
vivae_control.can_reverse = False  # type: ignore[attr-defined]
differential_control.can_reverse = True  # type: ignore[attr-defined]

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
