"""The robot's physical constants, and the physics step.

A 12×12 px box of mass 50 that behaves like a hovercraft: the original ViVAE's constants
(docs/fidelity.md#robot-body). What moves it is elsewhere, each written once for the single env and
the vector env alike: the thrust with its speed cap, :func:`thrust_velocity`, is compiled with
the step kernels in :mod:`vivae_gym.kernels` (and re-exported here), the control laws in
:mod:`vivae_gym.control`, and the damping from friction that slows it, ``1 - D/m`` with
``D = 1 + friction``, is :mod:`vivae_gym.damping`'s rule for every body.
"""

from __future__ import annotations

from dataclasses import dataclass

from .damping import angular_factor, velocity_factor
from .kernels import thrust_velocity

__all__ = ["DT", "RobotSpec", "thrust_velocity"]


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

    def cruising_speed(self, friction: float) -> float:
        """The steady speed (px/s) of full thrust straight ahead on a surface of ``friction``:
        thrust tops the speed up to ``max_speed``, then the step's damping ``1 - D/m`` takes its
        share (48 px/s on road, 0.96 of the top speed, which nothing on road can beat)."""
        return self.max_speed * velocity_factor(friction, self.base_damping, self.mass)

    @property
    def angular_factor(self) -> float:
        """Per-step multiplier of the angular velocity (1/6 for the original robot)."""
        return angular_factor(self.rotational_damping, self.moment)
