"""Geometry of outlines: SVG matrices on point arrays, curve flattening counts, ring cleanup."""

from __future__ import annotations

import math

import numpy as np
import svgelements as se

from .limits import MAX_CURVE_PIECES


def matrix_stretch(m: se.Matrix) -> float:
    """The largest factor by which the matrix stretches a length (its spectral norm)."""
    # Largest singular value of [[a, c], [b, d]], in closed form.
    p, q = m.a * m.a + m.b * m.b, m.c * m.c + m.d * m.d
    r = m.a * m.c + m.b * m.d
    return math.sqrt((p + q) / 2.0 + math.hypot((p - q) / 2.0, r))


def apply_matrix(m: se.Matrix, points: np.ndarray) -> np.ndarray:
    """The (n, 2) points mapped by the SVG matrix."""
    linear = np.array([[m.a, m.b], [m.c, m.d]], dtype=np.float64)
    return points @ linear + np.array([m.e, m.f], dtype=np.float64)


def curve_pieces(segment, tolerance: float) -> int:
    """Line segments needed to stay within ``tolerance`` of a curve segment."""
    if isinstance(segment, se.CubicBezier):
        p0, p1, p2, p3 = (
            np.array(p, dtype=np.float64)
            for p in (segment.start, segment.control1, segment.control2, segment.end)
        )
        # Uniform subdivision error <= max|B''| / (8 n^2), max|B''| <= 6 max|second differences|
        bend = max(np.hypot(*(p0 - 2 * p1 + p2)), np.hypot(*(p1 - 2 * p2 + p3)))
        pieces = math.sqrt(0.75 * bend / tolerance)
    elif isinstance(segment, se.QuadraticBezier):
        p0, p1, p2 = (
            np.array(p, dtype=np.float64) for p in (segment.start, segment.control, segment.end)
        )
        pieces = math.sqrt(0.25 * np.hypot(*(p0 - 2 * p1 + p2)) / tolerance)
    elif isinstance(segment, se.Arc):
        # a parsed path's Arc has its sweep (svgelements types it Optional)
        radius, sweep = max(abs(segment.rx), abs(segment.ry)), segment.sweep
        return arc_pieces(radius, sweep, tolerance)  # pyright: ignore[reportArgumentType]
    else:  # an unknown curve type: a fixed fine subdivision
        pieces = 64
    return _whole_pieces(pieces)


def arc_pieces(radius: float, sweep: float, tolerance: float) -> int:
    """Chords needed for an arc of ``radius`` turning ``sweep`` rad to stay within tolerance."""
    if radius <= 0:
        return 1
    step = 2.0 * math.acos(max(-1.0, 1.0 - tolerance / radius))  # angle of the longest chord
    return _whole_pieces(abs(sweep) / step if step > 0 else math.inf)


def _whole_pieces(pieces: float) -> int:
    if not math.isfinite(pieces):
        return MAX_CURVE_PIECES
    return int(min(MAX_CURVE_PIECES, max(1, math.ceil(pieces))))


def without_repeats(points: np.ndarray) -> np.ndarray:
    """A closed ring's vertices without the repeated ones (nor the closing repeat)."""
    following = np.concatenate((points[1:], points[:1]))  # so the closing repeat goes first
    repeated = (points[:, 0] == following[:, 0]) & (points[:, 1] == following[:, 1])
    return points[~repeated] if repeated.any() else points


def clean_ring(points: np.ndarray) -> np.ndarray | None:
    """The ring without repeated vertices (nor the closing one), or None if it has no area."""
    if len(points) < 3:
        return None
    points = without_repeats(points)
    if len(points) < 3:
        return None
    offsets = points - points[0]
    far = offsets[np.argmax(np.einsum("ij,ij->i", offsets, offsets))]
    length = math.hypot(far[0], far[1])
    if length == 0:
        return None
    # Every vertex within 1e-9 px of one line: no area under any fill rule.
    if np.max(np.abs(offsets[:, 0] * far[1] - offsets[:, 1] * far[0])) <= 1e-9 * length:
        return None
    return points


def bbox(rings: list[np.ndarray]) -> tuple[float, float, float, float] | None:
    """(min x, min y, max x, max y) of all the rings' vertices, or None if there are none."""
    if not rings:
        return None
    points = np.concatenate(rings)
    if len(points) == 0:
        return None
    lo, hi = points.min(axis=0), points.max(axis=0)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])
