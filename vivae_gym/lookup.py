"""Cell lookups into padded rasters: the hot path of damping and surface sensing.

A raster is surrounded by ``pad`` cells of a fill value, so a point up to ``pad`` px off the page
needs no bounds test: ``floor`` becomes a truncation of a positive number and the cell an index
into a flat array. Points farther out are clamped to the array (``mode="clip"``), which walls
make unreachable for robots and their sensors. Several same-sized layers (one per kind of body)
share one flat array; a per-point layer offset picks the layer. :func:`cell_lookup` stacks every
layer a step of the simulation reads.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .damping import Damped, factor_layers
from .sensors import FrictionProbes


class PaddedRaster:
    """``layers[k, floor(y), floor(x)]`` for arrays of points, with a border of ``pad`` cells.

    Args:
        layers: (H, W) or (L, H, W) values of the page, already surrounded by ``pad`` cells.
        pad: width of that border in cells.
    """

    def __init__(self, layers: np.ndarray, pad: int) -> None:
        layers = np.asarray(layers, dtype=np.float64)
        if layers.ndim == 2:
            layers = layers[None]
        self.pad = int(pad)
        self.width = layers.shape[2]
        self.layer_size = layers.shape[1] * layers.shape[2]
        self.flat = np.ascontiguousarray(layers).ravel()

    def at(
        self, x: np.ndarray, y: np.ndarray, layer_offset: np.ndarray | None = None
    ) -> np.ndarray:
        """Values at points ``(x, y)`` px; ``layer_offset`` is layer index · layer_size."""
        index = (y + self.pad).astype(np.intp)
        index *= self.width
        index += (x + self.pad).astype(np.intp)
        if layer_offset is not None:
            index += layer_offset
        return self.flat.take(index, mode="clip")  # the method: np.take's dispatch costs 1 µs

    def layer_shift(self, layer: int) -> complex:
        """What to add to a point (x + iy, already padded) to read layer ``layer``."""
        return 1j * layer * (self.layer_size // self.width)


@dataclass(frozen=True)
class CellLookup:
    """Every per-cell value a step reads, in one padded stack (see :func:`cell_lookup`)."""

    cells: PaddedRaster
    #: What the probe kernels read: the probes' complex mountings (the robot's own cell first),
    #: their padding and layer shifts, the flat stack and its row width.
    probes: tuple[np.ndarray, np.ndarray, np.ndarray, int]
    #: Each movable body's layer offset (tile-major, as the world orders them).
    movable_layers: np.ndarray


def cell_lookup(
    raster: np.ndarray,
    sensors: FrictionProbes,
    robot: Damped,
    parts: Sequence[Damped],
    num_tiles: int,
) -> CellLookup:
    """One padded raster stack for every per-cell lookup of a step.

    Layers: a robot's velocity factor (:mod:`vivae_gym.damping`), the sensors' readings (NaN
    where there is nothing to read), then the factor of each movable part. A robot's own cell
    rides along with its probes as probe 0, so one ``take`` per step serves both its damping
    and its sensing.
    """
    pad = 64 + math.ceil(sensors.reach)
    robot_factor, *part_factors = factor_layers(raster, pad, [robot, *parts])
    readings = np.pad(sensors.readings(raster), pad, constant_values=np.nan)
    cells = PaddedRaster(np.stack([robot_factor, readings, *part_factors]), pad)
    offsets = np.concatenate(([0j], sensors.offsets))
    # Per probe: the padding shift plus its layer (0 for the robot's own cell, 1 for probes).
    shifts = pad * (1 + 1j) + np.array([0j] + [cells.layer_shift(1)] * sensors.num_probes)
    layers = np.tile(np.arange(len(parts)), num_tiles)
    return CellLookup(
        cells, (offsets, shifts, cells.flat, cells.width), (2 + layers) * cells.layer_size
    )
