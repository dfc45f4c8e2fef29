"""Small hand-built scenarios for physics and sensor tests (no SVG involved)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from vivae_gym.scenario import (
    SURFACE_FRICTION,
    CentreLine,
    Obstacle,
    Pose,
    Puck,
    Scenario,
    Surface,
    load_scenario,
)


def rect(x: float, y: float, w: float, h: float) -> np.ndarray:
    return np.array([(x, y), (x + w, y), (x + w, y + h), (x, y + h)], dtype=float)


def surface(kind: str, *rects) -> Surface:
    return Surface(kind, SURFACE_FRICTION[kind], tuple(rect(*r) for r in rects))


def scenario(
    width: float,
    height: float,
    robots,
    surfaces=(),
    fixed=(),
    movable=(),
    pucks=(),
    name: str = "test",
) -> Scenario:
    return Scenario(
        name=name,
        width=width,
        height=height,
        robots=tuple(Pose(*r) for r in robots),
        surfaces=tuple(surfaces),
        obstacles=tuple(Obstacle(False, (rect(*r),)) for r in fixed)
        + tuple(Obstacle(True, (rect(*r),)) for r in movable),
        pucks=tuple(Puck(*p) for p in pucks),
    )


def strip(kind: str, robots=((50.0, 1150.0, 0.0),)) -> Scenario:
    """The reference's 100×1200 straight-run arena, covered by one surface (or none)."""
    surfaces = [] if kind == "none" else [surface(kind, (0, 0, 100, 1200))]
    return scenario(100, 1200, robots, surfaces)


#: the bundled road's centre line, midway between its two edges (road.svg's path), in driving
#: order: clockwise on the page from the left edge's top
ROAD_CENTRE = (
    "M 60,120 A 60,60 0 0 1 120,60 L 520,60 A 60,60 0 0 1 580,120 L 580,360 "
    "A 60,60 0 0 1 520,420 L 426.759,420 A 50,50 0 0 1 385.157,397.735 L 361.603,362.404 "
    "A 50,50 0 0 0 278.397,362.404 L 254.843,397.735 A 50,50 0 0 1 213.241,420 L 120,420 "
    "A 60,60 0 0 1 60,360 Z"
)
#: the paper loop's centre line (paper.yaml's ``behaviour.centre_line``), counter-clockwise
PAPER_CENTRE = ((570, 340), (570, 70), (140, 70), (140, 340))


def centre_line(name: str) -> CentreLine:
    """A bundled loop's centre line: ``road`` (its path flattened to 300 points), ``oval`` (the
    ellipse midway between the road's edges, 240 points, clockwise from the robot's start) or
    ``paper`` / ``paper-starts``."""
    if name == "road":
        import svgelements

        return CentreLine(svgelements.Path(ROAD_CENTRE).npoint(np.linspace(0, 1, 300, False)))
    if name == "oval":
        angle = np.linspace(0, 2 * np.pi, 240, endpoint=False)
        return CentreLine(np.stack([320 - 260 * np.cos(angle), 240 - 180 * np.sin(angle)], 1))
    return CentreLine(np.array(PAPER_CENTRE, dtype=float))


def with_centre_line(name: str) -> Scenario:
    """The bundled scenario ``name`` with its centre line (until the SVGs carry theirs)."""
    return replace(load_scenario(name), centre_lines=(centre_line(name),))
