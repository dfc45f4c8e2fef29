"""The friction raster: a scenario's surfaces painted onto its integer cells, once per scenario.

Cell ``[j, i]`` is :meth:`vivae_gym.scenario.Scenario.friction_at` at ``(i, j)`` bit for bit (the
scanline fill of :mod:`vivae_gym.scenario.insideness`), which damping and the friction probes
read at ``floor(x), floor(y)``. The scenario stays plain data: painting it is the world's work.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence

import numpy as np

from .scenario import NO_SURFACE, Scenario, ScenarioError
from .scenario.insideness import EdgeTable, coverage
from .scenario.limits import raster_size_error

# Each scenario's raster, kept while the scenario lives: the envs built from one loaded scenario
# (load_scenario caches it) share one raster, and a copy of a scenario paints its own.
_PAINTED: weakref.WeakKeyDictionary[Scenario, np.ndarray] = weakref.WeakKeyDictionary()


def friction_raster(scenario: Scenario) -> np.ndarray:
    """Friction per cell, float32 of shape ``(ceil(height), ceil(width))``, read-only.

    Cell ``[j, i]`` equals ``scenario.friction_at(i, j)``: painted in painter's order, with
    :data:`~vivae_gym.scenario.NO_SURFACE` where nothing is drawn.

    Raises:
        ScenarioError: the raster would take more than
            :data:`~vivae_gym.scenario.limits.MAX_RASTER_BYTES` to paint (refused before anything
            is allocated).
    """
    cells = _PAINTED.get(scenario)
    if cells is None:
        height, width = math.ceil(scenario.height), math.ceil(scenario.width)
        try:
            cells = paint(scenario.friction_layers, height, width, NO_SURFACE)
        except ValueError as exc:  # too large: refused before allocating
            raise ScenarioError(f"{scenario.name}: {exc}") from None
        cells.setflags(write=False)
        _PAINTED[scenario] = cells
    return cells


def paint(
    layers: Sequence[tuple[EdgeTable, str, float]], height: int, width: int, background: float
) -> np.ndarray:
    """A float32 ``(height, width)`` raster: cell ``[j, i]`` is
    :func:`~vivae_gym.scenario.insideness.lookup` at ``(i, j)``.

    Raises:
        ValueError: the raster would take more than
            :data:`~vivae_gym.scenario.limits.MAX_RASTER_BYTES` to paint.
    """
    too_big = raster_size_error(height, width)
    if too_big:
        raise ValueError(f"{width} x {height} px {too_big}")
    out = np.full((height, width), background, dtype=np.float32)
    for table, fill_rule, value in layers:
        cov = coverage(table, fill_rule, height, width)
        if cov is None:
            continue
        mask, r0, c0 = cov
        window = out[r0 : r0 + mask.shape[0], c0 : c0 + mask.shape[1]]
        np.copyto(window, np.float32(value), where=mask)
    return out
