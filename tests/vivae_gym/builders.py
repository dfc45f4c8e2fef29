"""Small hand-built scenarios for physics and sensor tests (no SVG involved)."""

from __future__ import annotations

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


def centre_line(name: str) -> CentreLine:
    """A bundled loop's centre line, as its SVG carries it (its ``CentreLine`` path)."""
    (line,) = load_scenario(name).centre_lines
    return line


def with_centre_line(name: str) -> Scenario:
    """The bundled scenario ``name``, which has a centre line (refused if it has none)."""
    scenario = load_scenario(name)
    assert scenario.centre_lines, f"{name} has no centre line"
    return scenario
