"""Cell lookups into padded rasters: the hot path of damping and surface sensing.

A raster is surrounded by ``pad`` cells of a fill value, so a point up to ``pad`` px off the page
needs no bounds test: ``floor`` becomes a truncation of a positive number and the cell an index
into a flat array. Points farther out are clamped to the array (``mode="clip"``), which walls
make unreachable for robots and their sensors. Several same-sized layers (one per kind of body)
share one flat array; a per-point layer offset picks the layer.
"""

from __future__ import annotations

import numpy as np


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
