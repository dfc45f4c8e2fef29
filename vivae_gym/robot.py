"""The robot's vehicle model: body constants, thrust with a speed cap, isotropic damping.

Kept apart from the env (as Gymnasium keeps ``car_dynamics.py`` apart from CarRacing) and written
on arrays over robots, so the single env and the vector env run the same arithmetic.
The constants are the original ViVAE's (SEMANTICS.md §2.5, §3): a 12×12 px box of mass 50 that
behaves like a hovercraft, damped per step by a factor ``1 - D/m`` where ``D = 1 + friction``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Physics step in s: phys2d's hard-wired ``World.step()`` (1/60 s), kept for faithfulness.
DT = 1.0 / 60.0


@dataclass(frozen=True)
class RobotSpec:
    """Physical constants of a robot (px, px/s, mass units of the original)."""

    size: float = 12.0
    mass: float = 50.0
    moment: float = 1200.0  # phys2d's I = m (w² + h²) / 12
    base_damping: float = 1.0  # D = base + surface friction
    rotational_damping: float = 1000.0  # per-step angular factor 1 - R/I = 1/6
    max_speed: float = 50.0  # px/s; thrust never pushes |v| beyond it
    friction: float = 0.2  # contact friction coefficient between shapes

    @property
    def angular_factor(self) -> float:
        """Per-step multiplier of the angular velocity (1/6 for the original robot)."""
        return 1.0 - self.rotational_damping / self.moment


def apply_thrust(
    velocity: np.ndarray,
    rotation: np.ndarray,
    thrust: np.ndarray,
    speed: np.ndarray,
    max_speed: float,
    can_reverse: bool = True,
) -> None:
    """Add ``thrust`` px/s along the heading to complex ``velocity`` (in place), capped.

    ``rotation`` is ``exp(i·angle)`` (the heading is ``-i·rotation``), ``speed`` is ``|v|``.
    This is the original ``accelerate``: the forward increment is ``min(thrust, max - |v|)``,
    negative once a push took the robot past the cap. Reverse thrust, which only the
    ``differential`` law produces, is capped symmetrically.
    """
    push = np.minimum(thrust, max_speed - speed)
    if can_reverse:
        reverse = thrust < 0.0
        if reverse.any():
            headroom = np.maximum(max_speed - speed[reverse], 0.0)
            push[reverse] = -np.minimum(-thrust[reverse], headroom)
    # Out of place: numpy's in-place complex multiply can round a one-element array
    # differently from the same element inside a longer one (a batch-size dependence).
    velocity += (push * -1j) * rotation
