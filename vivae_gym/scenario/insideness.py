"""Exact insideness on rings of float vertices: the point test and the grid test.

Insideness follows Java's ``Shape.contains`` (the original simulator's): a point is inside when
the crossing-number (evenodd) or winding-number (nonzero) test says so, where an edge counts for a
point at height ``py`` when ``min(y0, y1) <= py < max(y0, y1)`` and a crossing counts when it lies
strictly right of the point. A ``<rect x y w h>`` therefore contains exactly
``x <= px < x + w, y <= py < y + h`` (half-open), which the original's damping relies on.

The point test (:func:`winding_at`) and the scanline fill of a grid (:func:`coverage`, which
:mod:`vivae_gym.raster` paints the friction raster with) compute the crossing abscissa with the
same float64 expression, so a raster cell equals the point test at its integer corner bit for
bit. :func:`fill_cost` is what a fill costs, for the loader to bound before anything is painted.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

#: Fill rules understood by :func:`covers` and :func:`coverage` (SVG ``fill-rule`` values).
FILL_RULES = ("nonzero", "evenodd")

# Work in blocks of about this many (point, edge) pairs or (edge, row) crossings, to bound memory.
_BLOCK = 1 << 21
# The fixed cost of one coverage() call, in cells: numpy's per-call overhead.
_OVERHEAD = 1 << 14


@dataclass(frozen=True, eq=False)
class EdgeTable:
    """The non-horizontal edges of closed rings, prepared for the half-open crossing test.

    Horizontal edges never count under the half-open rule, so they are dropped. ``x0, y0`` is
    the start of each edge as drawn, ``slope`` is dx/dy, ``sign`` is +1 for edges going down
    (increasing y) and -1 for edges going up, ``ylo``/``yhi`` bound the edge's half-open row span.
    """

    x0: np.ndarray
    y0: np.ndarray
    ylo: np.ndarray
    yhi: np.ndarray
    slope: np.ndarray
    sign: np.ndarray
    bbox: tuple[float, float, float, float]  # xmin, ymin, xmax, ymax; all zero when empty

    @classmethod
    def from_rings(cls, rings: Iterable[np.ndarray]) -> EdgeTable:
        """Build the table; each ring is an (n, 2) vertex array, implicitly closed."""
        starts = [
            r for r in (np.asarray(r, np.float64).reshape(-1, 2) for r in rings) if len(r) > 1
        ]
        if not starts:
            empty = np.zeros(0)
            return cls(empty, empty, empty, empty, empty, empty.astype(np.int32), (0, 0, 0, 0))
        # Each vertex's successor, wrapping round to the ring's first vertex.
        ends = [np.concatenate((r[1:], r[:1])) for r in starts]
        p0 = starts[0] if len(starts) == 1 else np.concatenate(starts)
        p1 = ends[0] if len(ends) == 1 else np.concatenate(ends)
        lo, hi = p0.min(axis=0), p0.max(axis=0)  # every vertex starts an edge
        bbox = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
        keep = p0[:, 1] != p1[:, 1]
        p0, p1 = p0[keep], p1[keep]
        dy = p1[:, 1] - p0[:, 1]
        return cls(
            x0=p0[:, 0].copy(),
            y0=p0[:, 1].copy(),
            ylo=np.minimum(p0[:, 1], p1[:, 1]),
            yhi=np.maximum(p0[:, 1], p1[:, 1]),
            slope=(p1[:, 0] - p0[:, 0]) / dy,
            sign=np.where(dy > 0, 1, -1).astype(np.int32),
            bbox=bbox,
        )

    def __len__(self) -> int:
        return len(self.x0)


def _crossing_x(x0: np.ndarray, y0: np.ndarray, slope: np.ndarray, py: np.ndarray) -> np.ndarray:
    """Abscissa where an edge meets the horizontal line at ``py``.

    The single expression both the point test and the raster use, so their results agree exactly.
    """
    return x0 + (py - y0) * slope


def winding_at(table: EdgeTable, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """Winding number of each point (1-D float arrays) under the half-open rule."""
    px = np.asarray(px, dtype=np.float64).ravel()
    py = np.asarray(py, dtype=np.float64).ravel()
    out = np.zeros(len(px), dtype=np.int64)
    m = len(table)
    if m == 0 or len(px) == 0:
        return out
    step = max(1, _BLOCK // m)
    for a in range(0, len(px), step):
        qx, qy = px[a : a + step, None], py[a : a + step, None]
        in_row = (table.ylo <= qy) & (qy < table.yhi)
        right = _crossing_x(table.x0, table.y0, table.slope, qy) > qx
        out[a : a + step] = np.where(in_row & right, table.sign, 0).sum(axis=1)
    return out


def _inside(winding: np.ndarray, fill_rule: str) -> np.ndarray:
    if fill_rule == "nonzero":
        return winding != 0
    if fill_rule == "evenodd":
        return (winding & 1).astype(bool)
    raise ValueError(f"unknown fill rule {fill_rule!r} (allowed: {', '.join(FILL_RULES)})")


def covers(table: EdgeTable, fill_rule: str, px, py) -> np.ndarray:
    """Whether each point is inside the rings (boolean array of the broadcast shape)."""
    px, py = np.broadcast_arrays(np.asarray(px, np.float64), np.asarray(py, np.float64))
    shape = px.shape
    px, py = px.ravel(), py.ravel()
    result = np.zeros(len(px), dtype=bool)
    x_min, y_min, x_max, y_max = table.bbox
    # Exact prefilter: left of every crossing the winding is the row's net sign, which is 0 for
    # closed rings; the margin of 1 px absorbs rounding in the crossing abscissa.
    near = (py >= y_min) & (py < y_max) & (px >= x_min - 1.0) & (px < x_max + 1.0)
    if near.any():
        idx = np.flatnonzero(near)
        result[idx] = _inside(winding_at(table, px[idx], py[idx]), fill_rule)
    return result.reshape(shape)


def lookup(layers: Sequence[tuple[EdgeTable, str, float]], px, py, background: float):
    """The value of the last layer (painter's order) covering each point, else ``background``.

    Args:
        layers: ``(edges, fill_rule, value)`` in painting order.
        px, py: point coordinates (scalars or arrays, broadcast together).
        background: value where no layer covers the point.

    Returns:
        A float for scalar input, else a float64 array of the broadcast shape.
    """
    x_arr, y_arr = np.broadcast_arrays(np.asarray(px, np.float64), np.asarray(py, np.float64))
    shape = x_arr.shape
    qx, qy = x_arr.ravel(), y_arr.ravel()
    out = np.full(len(qx), background, dtype=np.float64)
    todo = np.ones(len(qx), dtype=bool)
    for table, fill_rule, value in reversed(layers):  # topmost first; stop once all are decided
        x_min, y_min, x_max, y_max = table.bbox
        near = todo & (qy >= y_min) & (qy < y_max) & (qx >= x_min - 1.0) & (qx < x_max + 1.0)
        if not near.any():
            continue
        idx = np.flatnonzero(near)
        hit = idx[_inside(winding_at(table, qx[idx], qy[idx]), fill_rule)]
        out[hit] = value
        todo[hit] = False
        if not todo.any():
            break
    if shape == ():
        return float(out[0])
    return out.reshape(shape)


def _window(table: EdgeTable, height: int, width: int) -> tuple[int, int, int, int] | None:
    """Rows ``r0:r1`` and columns ``c0:c1`` of the grid that the rings can cover, or None."""
    if len(table) == 0:
        return None
    x_min, y_min, x_max, y_max = table.bbox
    r0 = min(max(math.ceil(y_min), 0), height)
    r1 = min(max(math.ceil(y_max), 0), height)
    # One cell of margin either side absorbs rounding of the crossing abscissa (see covers()).
    c0 = min(max(math.floor(x_min) - 1, 0), width)
    c1 = min(max(math.ceil(x_max) + 2, 0), width)
    if r1 <= r0 or c1 <= c0:
        return None
    return r0, r1, c0, c1


def coverage(table: EdgeTable, fill_rule: str, height: int, width: int):
    """Cells ``(j, i)`` of an ``height x width`` grid whose integer point ``(i, j)`` is inside.

    A vectorised scanline fill: every edge yields one crossing per row it spans, the crossings
    are scattered into a difference array over a window around the rings' bounding box, and a
    cumulative sum along each row gives the winding number of every cell.

    Returns:
        ``(mask, row0, col0)``: a boolean window and its top-left cell, or ``None`` when the rings
        touch no cell.
    """
    window = _window(table, height, width)
    if window is None:
        return None
    r0, r1, c0, c1 = window
    row_lo = np.ceil(table.ylo).clip(r0, r1).astype(np.int64)
    counts = np.ceil(table.yhi).clip(r0, r1).astype(np.int64) - row_lo
    ends = np.cumsum(counts)
    total = int(ends[-1])
    n_cols = c1 - c0 + 1
    diff = np.zeros((r1 - r0) * n_cols, dtype=np.int32)
    # Edges in blocks of about _BLOCK crossings, to bound memory.
    bounds = [0, *np.searchsorted(ends, np.arange(_BLOCK, total, _BLOCK)).tolist(), len(table)]
    for lo, hi in itertools.pairwise(bounds):
        cnt = counts[lo:hi]
        n = int(cnt.sum())
        if n == 0:
            continue
        edge = np.repeat(np.arange(lo, hi), cnt)
        rows = row_lo[edge] + (np.arange(n) - np.repeat(np.cumsum(cnt) - cnt, cnt))
        xc = _crossing_x(table.x0[edge], table.y0[edge], table.slope[edge], rows.astype(np.float64))
        # The crossing counts for the cells i < xc, i.e. i < ceil(xc).
        cols = np.ceil(xc).clip(c0, c1).astype(np.int64) - c0
        np.add.at(diff, (rows - r0) * n_cols + cols, table.sign[edge])
    # Each closed ring's crossings on a row sum to zero, so the winding of cell i (the signed
    # count of crossings right of it) is minus the running sum of the crossings at or left of it.
    winding = np.cumsum(diff.reshape(r1 - r0, n_cols)[:, :-1], axis=1, dtype=np.int32)
    return _inside(winding, fill_rule), r0, c0


def fill_cost(table: EdgeTable, height: int, width: int) -> int:
    """About how many elementary steps :func:`coverage` spends on these rings.

    Crossings plus window cells plus a fixed per-call overhead: what a loader bounds so that a
    hostile scenario cannot make the raster take minutes.
    """
    window = _window(table, height, width)
    if window is None:
        return _OVERHEAD
    r0, r1, c0, c1 = window
    crossings = np.ceil(table.yhi).clip(r0, r1) - np.ceil(table.ylo).clip(r0, r1)
    return _OVERHEAD + int(crossings.sum()) + (r1 - r0) * (c1 - c0 + 1)
