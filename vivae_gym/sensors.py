"""Sensors, vectorised over robots: surface-friction probes on a polar grid, and distance rays.

Two layouts, looked up by name in :data:`SENSOR_LAYOUTS`:

* ``"grid"``: the paper's polar grid of surface sensors (distances × angles over the front
  half-plane), each reading the friction under its point, mapped to [0, 1] (road 0, grass 1).
* ``"vivae"``: the original FRNN robot's sensors (docs/fidelity.md#sensor-layout): k distance
  rays of 50 px, then k friction probes 27.5 px out, observation ``[d0..dk-1, f0..fk-1]``.

Friction probes read the scenario's friction raster at ``floor(x), floor(y)`` (exact for
integer-aligned shapes, within 1 px of any edge otherwise). A probe over no surface, or off the
page, keeps its last reading, starting from friction 3.0, as the original's sensor does.
Probe positions are complex numbers ``x + iy``: one multiplication rotates them all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, overload

import numpy as np
from gymnasium import spaces

from .scenario import NO_SURFACE, SURFACE_FRICTION

#: The original's initial friction reading (normalises to 0.222).
INITIAL_FRICTION = 3.0
_ROAD, _GRASS = SURFACE_FRICTION["road"], SURFACE_FRICTION["grass"]


@overload
def normalise_friction(friction: float) -> float: ...
@overload
def normalise_friction(friction: np.ndarray) -> np.ndarray: ...
def normalise_friction(friction: float | np.ndarray) -> float | np.ndarray:
    """Map friction to the network's scale: road 0, grass 1 (target slightly below 0)."""
    return (friction - _ROAD) / (_GRASS - _ROAD)


def half_plane_angles(count: int) -> np.ndarray:
    """``count`` mounting angles from -90° (left) to +90° (right); one sensor looks ahead."""
    if count == 1:
        return np.zeros(1)
    return -math.pi / 2 + np.arange(count) * (math.pi / (count - 1))


def probe_offsets(ahead: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Probe mountings as complex offsets whose product with ``exp(i·heading)`` is the
    world offset (x + iy): ``ahead`` px along the heading, ``right`` px to its right."""
    return np.asarray(right) - 1j * np.asarray(ahead)


def probe_points(
    position: np.ndarray, angle: np.ndarray, offsets: np.ndarray, rotation: np.ndarray | None = None
) -> np.ndarray:
    """Complex world points (N, P) of probes at complex ``offsets`` from each robot.

    ``rotation`` may pass ``exp(i·angle)`` when the caller already has it.
    """
    if rotation is None:
        rotation = np.exp(1j * angle)
    points = offsets * rotation[:, None]
    points += position.view(np.complex128)  # (N, 1): x + iy
    return points


def reading_values(raster: np.ndarray, clip: bool) -> np.ndarray:
    """What a friction probe reads at each raster cell: normalised friction, NaN where no surface
    is drawn (the probe then keeps its last reading)."""
    values = normalise_friction(raster.astype(np.float64))
    if clip:
        values = np.clip(values, 0.0, 1.0)
    values[raster == NO_SURFACE] = np.nan
    return values


@dataclass
class Obstructions:
    """What distance rays can hit, as seen by each robot (local px).

    ``segments`` (S, 4) are shared by every robot (walls, fixed obstacles); ``own_segments``
    (N, M, 4) and ``circles`` (N, C, 3: x, y, radius) differ per robot (the movables and other
    robots of its own tile). Missing entries are NaN.
    """

    segments: np.ndarray
    own_segments: np.ndarray
    circles: np.ndarray


def _segment_hits(
    start: np.ndarray, ray: np.ndarray, center: np.ndarray, segments: np.ndarray
) -> np.ndarray:
    """Distances from ``center`` to the nearest crossing of each ray with ``segments``."""
    a, b = segments[..., None, :, 0:2], segments[..., None, :, 2:4]  # (..., 1, S, 2)
    if segments.ndim == 2:
        a, b = a[None], b[None]
    p, r = start[:, :, None, :], ray[:, :, None, :]  # (N, k, 1, 2)
    s = b - a
    qp = a - p
    denom = r[..., 0] * s[..., 1] - r[..., 1] * s[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (qp[..., 0] * s[..., 1] - qp[..., 1] * s[..., 0]) / denom
        u = (qp[..., 0] * r[..., 1] - qp[..., 1] * r[..., 0]) / denom
        hit = (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
        point = p + t[..., None] * r
        distance = np.hypot(
            point[..., 0] - center[:, None, None, 0], point[..., 1] - center[:, None, None, 1]
        )
    return np.where(hit, distance, np.inf).min(axis=-1, initial=np.inf)


def _circle_hits(
    start: np.ndarray, ray: np.ndarray, center: np.ndarray, circles: np.ndarray
) -> np.ndarray:
    """Distances from ``center`` to the nearest crossing of each ray with the circles' outlines."""
    p, r = start[:, :, None, :], ray[:, :, None, :]
    c, radius = circles[:, None, :, 0:2], circles[:, None, :, 2]
    d = p - c
    qa = np.einsum("...i,...i->...", r, r)
    qb = 2.0 * np.einsum("...i,...i->...", r, d)
    qc = np.einsum("...i,...i->...", d, d) - radius**2
    disc = qb * qb - 4 * qa * qc
    best = np.full(start.shape[:2], np.inf)
    with np.errstate(invalid="ignore"):
        root = np.sqrt(disc)
        for sign in (-1.0, 1.0):
            t = (-qb + sign * root) / (2 * qa)
            hit = (disc >= 0) & (t >= 0) & (t <= 1)
            point = p + t[..., None] * r
            distance = np.hypot(
                point[..., 0] - center[:, None, None, 0], point[..., 1] - center[:, None, None, 1]
            )
            best = np.minimum(best, np.where(hit, distance, np.inf).min(axis=-1, initial=np.inf))
    return best


class SensorOptions(Protocol):
    """The sensor options of a :class:`vivae_gym.ViVAEConfig`, which a layout is built from
    (read-only, as the frozen config's fields)."""

    @property
    def sensor_grid(self) -> tuple[int, int]: ...
    @property
    def sensor_radii(self) -> tuple[float, float]: ...
    @property
    def rays(self) -> int: ...
    @property
    def ray_length(self) -> float: ...
    @property
    def friction_distance(self) -> float: ...


class FrictionProbes:
    """What both layouts share: friction probes at complex ``offsets`` from each robot."""

    offsets: np.ndarray
    num_probes: int
    #: The flat observation's shape, and the same cells as a (rows, columns) grid.
    shape: tuple[int]
    grid: tuple[int, int]
    #: (rows, columns, 2): each cell's polar position (radius px, angle rad), for substrates.
    polar: np.ndarray
    #: How far from the robot's centre a probe or ray reaches (px).
    reach: float
    #: What a probe holds before its first reading (:data:`INITIAL_FRICTION`, normalised).
    initial_reading: float
    observation_space: spaces.Box
    #: Whether readings are clipped to [0, 1] (the grid's observation space) or kept as is.
    clip_readings: bool = True
    #: Whether the layout has distance rays, whose observation needs :class:`Obstructions`.
    has_rays: bool = False

    @classmethod
    def from_options(cls, options: SensorOptions) -> FrictionProbes:
        """The layout built from a config's sensor options (the ones it reads)."""
        raise NotImplementedError

    @classmethod
    def planned(cls, options: SensorOptions) -> tuple[int, tuple[int, int], tuple[int, int]]:
        """What :meth:`from_options` would build, without building it: the observation's size,
        its ``grid`` and the shape of ``polar`` without its last axis (the probes' grid)."""
        raise NotImplementedError

    @classmethod
    def planned_reach(cls, options: SensorOptions) -> float:
        """The :attr:`reach` of what :meth:`from_options` would build, without building it."""
        raise NotImplementedError

    def observation(
        self,
        memory: np.ndarray,
        position: np.ndarray,
        angle: np.ndarray,
        obstructions: Obstructions | None = None,
    ) -> np.ndarray:
        """Observations (N, ...) of robots at ``position``/``angle`` whose probes last read
        ``memory``; ``obstructions`` is what rays can hit (None for a layout without rays)."""
        raise NotImplementedError

    def readings(self, raster: np.ndarray) -> np.ndarray:
        """Per-cell readings of a friction raster."""
        return reading_values(raster, clip=self.clip_readings)

    def probes(
        self, position: np.ndarray, angle: np.ndarray, rotation: np.ndarray | None = None
    ) -> np.ndarray:
        """Complex world points (N, P) of the friction probes."""
        return probe_points(position, angle, self.offsets, rotation)


class SurfaceGrid(FrictionProbes):
    """The paper's polar grid of surface sensors: ``grid = (distances, angles)``.

    Rings sit at evenly spaced radii from ``radii[0]`` to ``radii[1]`` px (one ring: their mean),
    angles span the front half-plane from the robot's left (-90°) to its right (+90°).
    Readings are clipped to [0, 1], the observation space.
    """

    @classmethod
    def from_options(cls, options: SensorOptions) -> SurfaceGrid:
        return cls(options.sensor_grid, options.sensor_radii)

    @classmethod
    def planned(cls, options: SensorOptions) -> tuple[int, tuple[int, int], tuple[int, int]]:
        distances, angles = options.sensor_grid
        return distances * angles, (distances, angles), (distances, angles)

    @classmethod
    def planned_reach(cls, options: SensorOptions) -> float:
        return float(options.sensor_radii[1])

    def __init__(self, grid: tuple[int, int] = (3, 5), radii: tuple[float, float] = (15.0, 45.0)):
        distances, angles = grid
        near, far = radii
        rings = np.linspace(near, far, distances) if distances > 1 else np.array([(near + far) / 2])
        alpha = half_plane_angles(angles)
        radius, angle = np.meshgrid(rings, alpha, indexing="ij")
        #: (distances, angles, 2): each cell's (radius px, angle rad; + = robot's right).
        self.polar = np.stack((radius, angle), axis=-1)
        self.offsets = probe_offsets(radius * np.cos(angle), radius * np.sin(angle)).ravel()
        #: The observation's cells as a (distances, angles) grid, row-major: the observation
        #: itself is flat, the vector that tools built for Box observations expect.
        self.grid = (distances, angles)
        self.num_probes = distances * angles
        self.shape = (self.num_probes,)
        self.reach = float(far)
        self.initial_reading = float(np.clip(normalise_friction(INITIAL_FRICTION), 0.0, 1.0))
        self.observation_space = spaces.Box(0.0, 1.0, self.shape, dtype=np.float32)

    def observation(
        self,
        memory: np.ndarray,
        position: np.ndarray,
        angle: np.ndarray,
        obstructions: Obstructions | None = None,
    ) -> np.ndarray:
        """Observations (N, distances · angles) from the probes' current readings ``memory``."""
        return memory.astype(np.float32)


class VivaeSensors(FrictionProbes):
    """The original FRNN robot's k distance rays and k friction probes
    (docs/fidelity.md#distance-rays, docs/fidelity.md#friction-probes).

    Friction readings are not clipped: target (0.5) reads -0.056, as in the original.
    """

    clip_readings = False
    has_rays = True

    #: Rays start this far to the robot's left of its centre, as the original's 1-px-wide ray.
    RAY_OFFSET = 0.5

    @classmethod
    def from_options(cls, options: SensorOptions) -> VivaeSensors:
        return cls(options.rays, options.ray_length, options.friction_distance)

    @classmethod
    def planned(cls, options: SensorOptions) -> tuple[int, tuple[int, int], tuple[int, int]]:
        return 2 * options.rays, (2, options.rays), (1, options.rays)

    @classmethod
    def planned_reach(cls, options: SensorOptions) -> float:
        return max(options.friction_distance + 2.5, options.ray_length)

    def __init__(self, rays: int = 5, ray_length: float = 50.0, friction_distance: float = 25.0):
        self.alpha = half_plane_angles(rays)
        self.ray_length = float(ray_length)
        probe = friction_distance + 2.5  # centre of the original's 5×5 px probe square
        self.offsets = probe_offsets(probe * np.cos(self.alpha), probe * np.sin(self.alpha))
        self.num_probes = rays
        self.shape = (2 * rays,)
        #: The observation as a grid: the rays' distances, then the probes' frictions, by angle.
        self.grid = (2, rays)
        self.reach = max(probe, self.ray_length)
        self.initial_reading = float(normalise_friction(INITIAL_FRICTION))
        frictions = np.array(list(SURFACE_FRICTION.values()))
        low = np.concatenate([np.zeros(rays), np.full(rays, normalise_friction(frictions.min()))])
        high = np.concatenate([np.ones(rays), np.full(rays, normalise_friction(frictions.max()))])
        self.observation_space = spaces.Box(
            low.astype(np.float32), high.astype(np.float32), dtype=np.float32
        )
        #: Polar positions of the friction probes, (1, rays, 2), for substrate layouts.
        self.polar = np.stack((np.full(rays, probe), self.alpha), axis=-1)[None]

    def ray_segments(
        self, position: np.ndarray, angle: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Start points (N, k, 2) and ray vectors (N, k, 2) of length ``ray_length``."""
        direction = angle[:, None] - math.pi / 2 + self.alpha  # screen angle of each ray
        unit = np.stack((np.cos(direction), np.sin(direction)), axis=-1)
        left = np.stack((np.sin(direction), -np.cos(direction)), axis=-1)
        start = position[:, None, :] + self.RAY_OFFSET * left
        return start, unit * self.ray_length

    def ranges(
        self, position: np.ndarray, angle: np.ndarray, obstructions: Obstructions
    ) -> np.ndarray:
        """Distance readings (N, k): 0 when nothing is within reach, towards 1 when touching."""
        start, ray = self.ray_segments(position, angle)
        nearest = _segment_hits(start, ray, position, obstructions.segments)
        if obstructions.own_segments.shape[1]:
            nearest = np.minimum(
                nearest, _segment_hits(start, ray, position, obstructions.own_segments)
            )
        if obstructions.circles.shape[1]:
            nearest = np.minimum(nearest, _circle_hits(start, ray, position, obstructions.circles))
        return np.where(
            np.isfinite(nearest), 1.0 - np.minimum(nearest, self.ray_length) / self.ray_length, 0.0
        )

    def observation(
        self,
        memory: np.ndarray,
        position: np.ndarray,
        angle: np.ndarray,
        obstructions: Obstructions | None = None,
    ) -> np.ndarray:
        """Observations (N, 2k): the rays' distance readings, then the probes' ``memory``."""
        assert obstructions is not None, "a layout with rays needs the obstructions they hit"
        distance = self.ranges(position, angle, obstructions)
        return np.concatenate((distance, memory), axis=1).astype(np.float32)


#: The layouts by name: ``ViVAEConfig.sensor_layout`` is one of its keys.
SENSOR_LAYOUTS: dict[str, type[FrictionProbes]] = {"grid": SurfaceGrid, "vivae": VivaeSensors}
