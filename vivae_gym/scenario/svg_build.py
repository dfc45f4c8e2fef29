"""From the parts a walk collected to the :class:`Scenario`: outlines cleaned into surfaces and
obstacles, start poses and pucks placed at the centres of what is drawn, and the raster's cost
bounded before anyone paints it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import svgelements as se

from .centre_line import CentreLine
from .data import (
    PUCK_RADIUS,
    SURFACE_FRICTION,
    Obstacle,
    Pose,
    Puck,
    Region,
    Scenario,
    ScenarioError,
    Surface,
)
from .geometry import bbox, clean_ring, without_repeats
from .insideness import fill_cost
from .limits import MAX_RASTER_WORK


@dataclass(eq=False)
class Part:
    """A labelled element being collected: its outline regions and total transform."""

    kind: str
    label: str
    name: str  # how messages name it
    element_id: str
    matrix: se.Matrix
    regions: list[tuple[list[np.ndarray], str]] = field(default_factory=list)


@dataclass(frozen=True)
class Document:
    """The document the parts come from: the scenario's name and source, the arena size (px),
    the reading's rules, and how to refuse it."""

    name: str
    source: object
    width: float
    height: float
    original: bool
    fail: Callable[[str], ScenarioError]


def build(parts: list[Part], doc: Document) -> Scenario:
    """The scenario of ``parts`` (in document order), or the refusal of the first bad one."""
    robots, surfaces, obstacles, pucks, centre_lines = [], [], [], [], []
    for part in parts:
        if part.kind == "centreline":
            centre_lines += _centre_lines(part, doc)
        elif part.kind in SURFACE_FRICTION or part.kind in ("fixedobstacle", "obstacle"):
            regions = _regions(part, doc)
            rings = tuple(r for region in regions for r in region.rings)
            if part.kind in SURFACE_FRICTION:
                surfaces.append(_surface(part, regions, rings))
            else:
                obstacles.append(Obstacle(part.kind == "obstacle", rings, part.element_id))
        elif part.kind == "robot":
            robots.append(_pose(part, doc))
        else:
            pucks.append(_puck(part, doc))
    if not robots:
        raise doc.fail(
            "no robot: label at least one element 'Robot' (its centre is the start pose)"
            + (
                "; under the original's rules labels are case-sensitive class names: "
                "Robot, vivae.example.FRNNControlledRobot or vivae.example.MyRobot"
                if doc.original
                else ""
            )
        )
    _check_raster_work(surfaces, doc)
    return Scenario(
        name=doc.name,
        width=float(doc.width),
        height=float(doc.height),
        robots=tuple(robots),
        surfaces=tuple(surfaces),
        obstacles=tuple(obstacles),
        pucks=tuple(pucks),
        source=None if doc.source is None else str(doc.source),
        centre_lines=tuple(centre_lines),
    )


def _centre_lines(part: Part, doc: Document) -> list[CentreLine]:
    """A ``CentreLine`` part's loops: each outline (a path's subpath, a polyline) one closed
    polyline in the order drawn."""
    lines = []
    for rings, _ in part.regions:
        for ring in rings:
            try:
                lines.append(CentreLine(without_repeats(ring)))
            except ValueError:
                raise doc.fail(
                    f"{part.name}: a centre line needs 3 or more distinct points in driving order"
                ) from None
    if not lines:
        raise doc.fail(f"{part.name} has no shape")
    return lines


def _regions(part: Part, doc: Document) -> list[Region]:
    """The part's regions with their degenerate rings dropped; refused if nothing is left."""
    regions = []
    for rings, rule in part.regions:
        cleaned = [c for c in map(clean_ring, rings) if c is not None]
        if cleaned:
            regions.append(Region(tuple(cleaned), rule))
    if not regions:
        raise doc.fail(f"{part.name} has zero area")
    return regions


def _surface(part: Part, regions: list[Region], rings: tuple[np.ndarray, ...]) -> Surface:
    rules = {region.fill_rule for region in regions}
    return Surface(
        kind=part.kind,
        friction=SURFACE_FRICTION[part.kind],
        rings=rings,
        fill_rule=rules.pop() if len(rules) == 1 else "nonzero",
        element_id=part.element_id,
        regions=tuple(regions),
    )


def _centre(part: Part, doc: Document) -> tuple[float, float, tuple[float, float, float, float]]:
    """The centre of the part's bounding box, and the box; refused if it has no shape."""
    box = bbox([r for rings, _ in part.regions for r in rings])
    if box is None:
        raise doc.fail(f"{part.name} has no shape")
    return (box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0, box


def _pose(part: Part, doc: Document) -> Pose:
    """A robot's start pose: the centre of what is drawn, heading where its "up" points."""
    x, y, _ = _centre(part, doc)
    width, height = doc.width, doc.height
    # The original let a robot start off the page (minimal1.svg's, transforms ignored); the
    # simulation cannot, under either rules.
    if not (0.0 <= x < width and 0.0 <= y < height):
        raise doc.fail(
            f"{part.name} is outside the {width:g} x {height:g} arena: its centre "
            f"is at ({x:.6g}, {y:.6g}) "
            + (
                "with transforms ignored (the original's rules)"
                if doc.original
                else "once transforms are applied"
            )
        )
    m = part.matrix
    # Heading: where the element's own "up" axis (0, -1) points after transforms.
    heading = math.atan2(-m.c, m.d) if (m.c or m.d) else 0.0
    return Pose(x, y, heading + 0.0)


def _puck(part: Part, doc: Document) -> Puck:
    """A puck at the centre of what is drawn (the original's rules: its box's top left)."""
    x, y, box = _centre(part, doc)
    radius = PUCK_RADIUS.get(part.kind, (box[2] - box[0] + box[3] - box[1]) / 4.0)
    if radius <= 0:
        raise doc.fail(f"{part.name} has zero size")
    if doc.original:  # the original's puck centre: the bounding box's top left
        x, y = box[0], box[1]
    return Puck(x, y, radius, part.kind, part.element_id)


def _check_raster_work(surfaces: list[Surface], doc: Document) -> None:
    """Refuse surfaces whose raster would take more than :data:`MAX_RASTER_WORK` steps."""
    height, width = math.ceil(doc.height), math.ceil(doc.width)
    cost = sum(
        fill_cost(region.edges, height, width) for surface in surfaces for region in surface.regions
    )
    if cost > MAX_RASTER_WORK:
        raise doc.fail(
            f"the surfaces are too complex to rasterise (about {cost:.3g} steps, at most "
            f"{MAX_RASTER_WORK:.3g}: fewer, smaller or simpler surfaces)"
        )
