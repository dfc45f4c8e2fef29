"""A shape's outline: its geometry read from its attributes, curves flattened within a tolerance,
transforms applied, and the path data and vertices counted against the limits before the work.

Geometry (path data, arcs and curves) goes through svgelements.
"""

from __future__ import annotations

import math
import re
from xml.etree.ElementTree import Element

import numpy as np
import svgelements as se

from .geometry import apply_matrix, arc_pieces, curve_pieces, matrix_stretch
from .limits import MAX_COORDINATE, MAX_PATH_DATA, MAX_VERTICES
from .svg_attributes import Attributes, number_list

#: Largest distance (px) between a curve and the line segments that replace it.
FLATTEN_TOLERANCE = 0.1
#: Tolerance for robots and pucks, whose only use is their bounding box.
BBOX_TOLERANCE = 1e-3

_PATH_CHARS_RE = re.compile(r"[\sMmZzLlHhVvCcSsQqTtAa0-9eE.,+-]*")


class Outlines:
    """The outlines of one document's shapes, in a user space of ``size`` (for percentages)."""

    def __init__(self, attributes: Attributes, size: tuple[float, float]) -> None:
        self.attributes = attributes
        self.size = size
        self.vertices = 0
        self.path_data = 0
        self.path_cache: dict[Element, se.Path] = {}

    def shape_rings(self, element, tag, matrix, fine, name) -> list[np.ndarray]:
        """The element's outline as transformed, flattened rings (raw: may be degenerate)."""
        tolerance = BBOX_TOLERANCE if fine else FLATTEN_TOLERANCE
        stretch = matrix_stretch(matrix)
        local_tolerance = tolerance / stretch if stretch > 0 else math.inf
        return self.placed(self.local_rings(element, tag, local_tolerance, name), matrix, name)

    def placed(self, rings, matrix, name) -> list[np.ndarray]:
        """Rings mapped by ``matrix``, refused if a coordinate is not finite or out of range."""
        rings = [apply_matrix(matrix, r) for r in rings]
        for ring in rings:
            if not np.all(np.isfinite(ring)) or (
                len(ring) and np.max(np.abs(ring)) > MAX_COORDINATE
            ):
                raise self.attributes.fail(
                    f"{name}: coordinates are not finite or out of range (|v| > "
                    f"{MAX_COORDINATE:g} px) once transforms are applied"
                )
        return rings

    def local_rings(self, element, tag, tolerance, name) -> list[np.ndarray]:
        """The element's outline in its own coordinates, curves flattened to ``tolerance``."""
        number, (size_x, size_y) = self.attributes.number, self.size
        if tag == "rect":
            x, y = self.position(element, "x", "y", name)
            w = number(element, "width", name, default=0.0, relative=size_x)
            h = number(element, "height", name, default=0.0, relative=size_y)
            rx, ry = self.radii(element, name)
            rx, ry = min(max(rx, 0.0), w / 2), min(max(ry, 0.0), h / 2)
            if w == 0 or h == 0:
                return []
            if rx == 0 or ry == 0:
                corners = [[x, y], [x + w, y], [x + w, y + h], [x, y + h]]
                return [np.array(corners, dtype=np.float64)]
            return self.flatten(se.Rect(x, y, w, h, rx, ry).segments(), tolerance)
        if tag == "circle":
            cx, cy = self.position(element, "cx", "cy", name)
            diagonal = math.hypot(size_x, size_y) / math.sqrt(2.0)
            r = number(element, "r", name, default=0.0, relative=diagonal)
            return self.ellipse(cx, cy, r, r, tolerance)
        if tag == "ellipse":
            cx, cy = self.position(element, "cx", "cy", name)
            rx, ry = self.radii(element, name)
            return self.ellipse(cx, cy, rx, ry, tolerance)
        if tag in ("polygon", "polyline"):
            return self.points(element, name)
        return self.flatten(self.path(element, name), tolerance)

    def position(self, element, x: str, y: str, name) -> tuple[float, float]:
        """The point in attributes ``x`` and ``y`` (0 if absent; a percentage of the size)."""
        number, (size_x, size_y) = self.attributes.number, self.size
        return (
            number(element, x, name, default=0.0, relative=size_x, negative=True),
            number(element, y, name, default=0.0, relative=size_y, negative=True),
        )

    def radii(self, element, name) -> tuple[float, float]:
        """``rx`` and ``ry``, either standing for both if the other is absent; -1 if neither is."""
        number, (size_x, size_y) = self.attributes.number, self.size
        rx = number(element, "rx", name, default=-1.0, relative=size_x)
        ry = number(element, "ry", name, default=-1.0, relative=size_y)
        return (ry if rx < 0 else rx), (rx if ry < 0 else ry)

    def points(self, element, name) -> list[np.ndarray]:
        """A polygon's or polyline's ``points`` as one ring (none if it has no points)."""
        text = element.get("points") or ""
        self.count_path_data(len(text))
        numbers = number_list(text)
        if numbers is None:
            raise self.attributes.fail(f"{name}: points {text[:40]!r} are not a list of numbers")
        values = np.array(numbers, dtype=np.float64)
        if len(values) % 2:
            raise self.attributes.fail(
                f"{name}: points has an odd count of numbers ({len(values)})"
            )
        self.count_vertices(len(values) // 2)
        return [values.reshape(-1, 2)] if len(values) else []

    def ellipse(self, cx, cy, rx, ry, tolerance) -> list[np.ndarray]:
        """A circle or ellipse as one ring, from (cx + rx, cy) clockwise on screen like SVG's."""
        if rx <= 0 or ry <= 0:
            return []
        # A multiple of 4, so the vertices include the extreme points: an exact bounding box.
        pieces = 4 * math.ceil(arc_pieces(max(rx, ry), math.tau, tolerance) / 4)
        self.count_vertices(pieces)
        angle = np.linspace(0.0, math.tau, pieces, endpoint=False)
        return [np.column_stack((cx + rx * np.cos(angle), cy + ry * np.sin(angle)))]

    def path(self, element, name) -> se.Path:
        """The element's parsed path data (cached: <use> clones share it)."""
        cached = self.path_cache.get(element)
        if cached is not None:
            return cached
        data = element.get("d") or ""
        self.count_path_data(len(data))
        stripped = data.strip()
        if stripped:
            match = _PATH_CHARS_RE.match(data)
            assert match is not None, "the pattern matches at least the empty string"
            bad = match.end()
            if bad < len(data):
                raise self.attributes.fail(
                    f"{name}: path data has an invalid character {data[bad]!r} at position {bad}"
                )
            if stripped[0] not in "Mm":
                raise self.attributes.fail(f"{name}: path data must start with a moveto (M or m)")
        path, lexer = se.Path(), se.SVGLexicalParser()
        try:
            lexer.parse(path, stripped)
        except Exception as exc:  # svgelements raises bare ValueErrors (and others) on bad data
            raise self.attributes.fail(
                f"{name}: path data cannot be parsed ({data[:60]!r})"
            ) from exc
        if stripped[lexer.pos :].strip(" \t\r\n,"):  # svgelements stops quietly at junk
            raise self.attributes.fail(
                f"{name}: path data cannot be parsed from position {lexer.pos} "
                f"({stripped[lexer.pos : lexer.pos + 30]!r})"
            )
        self.path_cache[element] = path
        return path

    def count_path_data(self, count: int) -> None:
        self.path_data += count
        if self.path_data > MAX_PATH_DATA:
            raise self.attributes.fail(
                f"more than {MAX_PATH_DATA} characters of path data in total"
            )

    def count_vertices(self, count: int) -> None:
        self.vertices += count
        if self.vertices > MAX_VERTICES:
            raise self.attributes.fail(
                f"more than {MAX_VERTICES} vertices once curves are flattened"
            )

    def flatten(self, segments, tolerance: float) -> list[np.ndarray]:
        """Subpaths as vertex arrays: line ends kept, curves replaced by line segments."""
        rings: list[np.ndarray] = []
        chunks: list[np.ndarray] = []  # flattened curves, in order with the line ends
        points: list[tuple[float, float]] = []  # line ends since the last chunk
        started = False

        def flush() -> None:
            if points:
                self.count_vertices(len(points))
                chunks.append(np.array(points, dtype=np.float64))
                points.clear()

        def close() -> None:
            flush()
            if chunks:
                rings.append(np.concatenate(chunks))
                chunks.clear()

        for segment in segments:
            if isinstance(segment, se.Move):
                close()
                # a parsed path's Move has its end (svgelements types it Optional, and the
                # coordinates of a Point too)
                end = segment.end
                points.append((end.x, end.y))  # pyright: ignore[reportOptionalMemberAccess, reportArgumentType]
                started = True
            elif isinstance(segment, se.Close):
                close()
                started = False
            else:
                start, end = segment.start, segment.end
                if not started:  # drawing on after a close: a new subpath from there
                    points.append((start.x, start.y))
                    started = True
                pieces = 1
                if not isinstance(segment, se.Line) and not (
                    isinstance(segment, se.Arc)
                    and (start == end or segment.rx == 0 or segment.ry == 0)
                ):
                    pieces = curve_pieces(segment, tolerance)
                if pieces > 1:
                    self.count_vertices(pieces)  # before the work, to bound it
                    flush()
                    inner = segment.npoint(np.linspace(0.0, 1.0, pieces + 1)[1:-1])
                    chunks.append(np.asarray(inner, dtype=np.float64).reshape(-1, 2))
                points.append((end.x, end.y))
        close()
        return rings
