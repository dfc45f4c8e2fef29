"""Damping from friction: the one rule by which every dynamic body slows down.

The original (phys2d under ViVAE; docs/fidelity.md#damping-from-friction) damps each robot,
crate and puck by hand every step, the same way in every direction:

* its velocity by ``1 - D/m`` with ``D = base + friction``: ``base`` is the body's own (robot 1,
  crate 4.5, puck 0.3), ``friction`` the surface's under it
  (:data:`vivae_gym.scenario.SURFACE_FRICTION`: road 1, grass 10, ...) read from the friction
  raster at ``floor(x), floor(y)``: 0 off the page, as the original's raster held,
  :data:`~vivae_gym.scenario.NO_SURFACE` (-1) where nothing is drawn;
* "under it" at the position it had at the *start of the previous step* (phys2d damps from a
  stale position): the simulation keeps each body's last two positions and factors for that;
* its angular velocity by ``1 - R/I``.

The velocity factor of every raster cell is computed here once per scenario and body type
(:func:`factor_layers`), so that a step only reads it: the robots' inside the step kernel
(:func:`vivae_gym.kernels.drive`), the movables' in :meth:`vivae_gym.simulation.Simulation.step`.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol

import numpy as np

#: Friction read off the page (the original's raster held 0 there).
OFF_PAGE_FRICTION = 0.0
#: Movable obstacle (crate) constants of the original
#: (docs/fidelity.md#movable-obstacles-and-pucks).
OBSTACLE_MASS, OBSTACLE_BASE_DAMPING, OBSTACLE_ROTATIONAL_DAMPING = 300.0, 4.5, 4500.0
#: Puck constants of the original (docs/fidelity.md#movable-obstacles-and-pucks).
PUCK_MASS, PUCK_BASE_DAMPING, PUCK_ROTATIONAL_DAMPING = 100.0, 0.3, 300.0


class Damped(Protocol):
    """A body type damped by friction: a :class:`vivae_gym.RobotSpec` or a movable part."""

    @property
    def mass(self) -> float: ...
    @property
    def base_damping(self) -> float: ...


def velocity_factor(friction, base_damping: float, mass: float):
    """The per-step velocity multiplier ``1 - (base + friction) / m`` (friction: a number or an
    array of them)."""
    return 1.0 - (base_damping + friction) / mass


def angular_factor(rotational_damping: float, moment: float) -> float:
    """The per-step angular velocity multiplier ``1 - R/I``."""
    return 1.0 - rotational_damping / moment


def factor_layers(raster: np.ndarray, pad: int, bodies: Iterable[Damped]) -> list[np.ndarray]:
    """The velocity factor of every cell of ``raster`` surrounded by ``pad`` cells of page
    edge, one float64 layer per body type."""
    friction = np.pad(raster.astype(np.float64), pad, constant_values=OFF_PAGE_FRICTION)
    return [velocity_factor(friction, body.base_damping, body.mass) for body in bodies]
