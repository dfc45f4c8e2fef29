"""Node layouts for substrates: lines, Cartesian grids and polar grids.

All helpers return float64 arrays of shape (n, 2), ordered row-major (first axis slowest), which is
also the order of a flattened observation of the same shape.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def _span(n: int, low: float, high: float) -> np.ndarray:
    if n < 1:
        raise ValueError(f"a layout needs at least one node, got {n}")
    if n == 1:
        return np.array([(low + high) / 2.0])
    return np.linspace(low, high, n)


def line(n: int, y: float = 0.0, x_range: tuple[float, float] = (-1.0, 1.0)) -> np.ndarray:
    """``n`` nodes evenly spaced along x at height ``y`` (one node sits at the centre)."""
    xs = _span(n, *x_range)
    return np.column_stack([xs, np.full(n, float(y))])


def cartesian_grid(
    rows: int,
    cols: int,
    x_range: tuple[float, float] = (-1.0, 1.0),
    y_range: tuple[float, float] = (-1.0, 1.0),
) -> np.ndarray:
    """A rows × cols grid: row r at y = y_range interpolated, column c at x; row-major."""
    ys = _span(rows, *y_range)
    xs = _span(cols, *x_range)
    yy, xx = np.meshgrid(ys, xs, indexing="ij")
    return np.column_stack([xx.ravel(), yy.ravel()])


def polar_grid(
    radii: Sequence[float] | np.ndarray, angles: Sequence[float] | np.ndarray
) -> np.ndarray:
    """(radius, angle) pairs for every ring × angle, ring-major: shape (rings·angles, 2)."""
    rr, aa = np.meshgrid(np.asarray(radii, float), np.asarray(angles, float), indexing="ij")
    return np.column_stack([rr.ravel(), aa.ravel()])


def polar_to_cartesian(polar: np.ndarray) -> np.ndarray:
    """(r, θ) with θ = 0 straight ahead and positive to the right → (x right, y ahead)."""
    polar = np.asarray(polar, float)
    r, theta = polar[:, 0], polar[:, 1]
    return np.column_stack([r * np.sin(theta), r * np.cos(theta)])
