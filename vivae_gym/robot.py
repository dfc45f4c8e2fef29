"""The robot's vehicle model: body constants, thrust with a speed cap, isotropic damping.

Kept apart from the env (as Gymnasium keeps ``car_dynamics.py`` apart from CarRacing) and written
so that the single env and the vector env run the same arithmetic: the thrust,
:func:`thrust_velocity`, is compiled with the step kernels in :mod:`vivae_gym.kernels` and
applied robot by robot.
The constants are the original ViVAE's (SEMANTICS.md §2.5, §3): a 12×12 px box of mass 50 that
behaves like a hovercraft, damped per step by a factor ``1 - D/m`` where ``D = 1 + friction``.
"""

from __future__ import annotations

from dataclasses import dataclass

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
        return self.max_speed * (1.0 - (self.base_damping + friction) / self.mass)

    @property
    def angular_factor(self) -> float:
        """Per-step multiplier of the angular velocity (1/6 for the original robot)."""
        return 1.0 - self.rotational_damping / self.moment
