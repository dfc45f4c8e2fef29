"""The robot's vehicle model: body constants, thrust with a speed cap, isotropic damping.

Kept apart from the env (as Gymnasium keeps ``car_dynamics.py`` apart from CarRacing) and written
as scalar functions compiled by numba, which the step kernel (:mod:`vivae_gym.kernels`) applies
robot by robot, so the single env and the vector env run the same arithmetic.
The constants are the original ViVAE's (SEMANTICS.md §2.5, §3): a 12×12 px box of mass 50 that
behaves like a hovercraft, damped per step by a factor ``1 - D/m`` where ``D = 1 + friction``.
"""

from __future__ import annotations

from dataclasses import dataclass

from numba import njit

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


@njit(cache=True, nogil=True)
def thrust_velocity(
    vx: float, vy: float, rotation: complex, thrust: float, speed: float, max_speed: float
):
    """The velocity ``(vx, vy)`` plus ``thrust`` px/s along the heading, capped at the top speed.

    ``rotation`` is ``exp(i·angle)`` (the heading is ``-i·rotation``), ``speed`` is ``|v|``.
    This is the original ``accelerate``: the forward increment is ``min(thrust, max - |v|)``,
    negative once a push took the robot past the cap. Reverse thrust, which only the
    ``differential`` law produces, is capped symmetrically. The complex products are spelled
    out as numpy evaluates ``v + (push · -i) · rotation``, zeros included, so that the result
    does not depend on how the product is compiled.
    """
    headroom = max_speed - speed
    push = thrust if thrust < headroom else headroom
    if thrust < 0.0:
        push = -min(-thrust, max(headroom, 0.0))
    re, im = push * 0.0 - 0.0 * -1.0, push * -1.0 + 0.0 * 0.0  # push · -i
    c, s = rotation.real, rotation.imag
    return vx + (re * c - im * s), vy + (re * s + im * c)
