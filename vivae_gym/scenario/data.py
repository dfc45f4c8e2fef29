"""The scenario data model: an arena as read-only plain data (no pymunk, no pygame, no SVG).

The SVG reader (:mod:`vivae_gym.scenario.svg_reader`) builds these; the simulator, sensors and
renderer only read them, so one loaded scenario can be shared by every env.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from .centre_line import CentreLine
from .insideness import FILL_RULES, EdgeTable, covers, lookup

#: Friction of each surface type, as in the original ViVAE (Road 1, Grass 10, ...).
SURFACE_FRICTION: dict[str, float] = {
    "road": 1.0,
    "grass": 10.0,
    "sand": 3.5,
    "water": 6.5,
    "target": 0.5,
}
#: Value of :meth:`Scenario.friction_at` and of raster cells where no surface is drawn.
NO_SURFACE = -1.0

#: Every part type, lower-case key -> the spelling used in messages and docs.
PART_LABELS: dict[str, str] = {
    "road": "Road",
    "grass": "Grass",
    "sand": "Sand",
    "water": "Water",
    "target": "Target",
    "fixedobstacle": "FixedObstacle",
    "obstacle": "Obstacle",
    "puck": "Puck",
    "smallpuck": "SmallPuck",
    "bigpuck": "BigPuck",
    "robot": "Robot",
    "centreline": "CentreLine",
}
#: The parts that are not physical: a road loop's centre line (what progress is measured on)
#: changes no raster, observation or physics bit; the original had no such label.
NON_PHYSICAL = frozenset({"centreline"})
#: Other labels accepted for a part type (lower case). The original's abstract ``Fixed`` class
#: and its robot subclasses, as the scenario files use them.
LABEL_ALIASES: dict[str, str] = {
    "fixed": "fixedobstacle",
    "frnncontrolledrobot": "robot",
    "myrobot": "robot",
    "centerline": "centreline",
}
#: The labels the original's loader turned into parts, exactly as written (Java class names,
#: case-sensitive): a bare name is in ``vivae.arena.parts``. Any other label, the abstract
#: ``Fixed`` and ``Puck`` and our ``CentreLine`` included, it skipped
#: (docs/fidelity.md#scenario-format).
_JAVA_PARTS = {key: name for key, name in PART_LABELS.items() if key not in {"puck", *NON_PHYSICAL}}
ORIGINAL_LABELS: dict[str, str] = {
    **{name: key for key, name in _JAVA_PARTS.items()},
    **{f"vivae.arena.parts.{name}": key for key, name in _JAVA_PARTS.items()},
    "vivae.example.FRNNControlledRobot": "robot",
    "vivae.example.MyRobot": "robot",
}
#: How a scenario file is read: ``"ours"`` (the default) or ``"original"``, the Java loader's
#: rules (see ``docs/scenarios.md``).
SCENARIO_RULES = ("ours", "original")
#: Drawn radius (px) of the fixed-size pucks, as in the original (diameters 45 and 15).
PUCK_RADIUS: dict[str, float] = {"bigpuck": 22.5, "smallpuck": 7.5}


class ScenarioError(ValueError):
    """A scenario file that cannot be loaded; the message names the file and the problem."""


def _frozen_rings(rings) -> tuple[np.ndarray, ...]:
    """Rings as read-only (n, 2) float64 arrays, so a shared scenario cannot be altered."""
    out = []
    for ring in rings:
        array = np.array(ring, dtype=np.float64).reshape(-1, 2)
        array.setflags(write=False)
        out.append(array)
    return tuple(out)


@dataclass(frozen=True)
class Pose:
    """A robot start pose: position in px (y down), heading in rad (0 faces up, + is clockwise)."""

    x: float
    y: float
    heading: float = 0.0


@dataclass(frozen=True, eq=False)
class Region:
    """Rings filled under one SVG fill rule: the outline of one drawn shape.

    Rings are (n, 2) float64 arrays of absolute px, implicitly closed (no repeated vertex).
    """

    rings: tuple[np.ndarray, ...]
    fill_rule: str = "nonzero"

    def __post_init__(self) -> None:
        if self.fill_rule not in FILL_RULES:
            raise ValueError(f"fill_rule must be one of {FILL_RULES}, not {self.fill_rule!r}")
        object.__setattr__(self, "rings", _frozen_rings(self.rings))

    @functools.cached_property
    def edges(self) -> EdgeTable:
        """The rings' edges, prepared for the half-open insideness test."""
        return EdgeTable.from_rings(self.rings)

    def contains(self, x, y) -> np.ndarray:
        """Whether each point is inside (the half-open rule of
        :mod:`vivae_gym.scenario.insideness`)."""
        return covers(self.edges, self.fill_rule, x, y)


@dataclass(frozen=True, eq=False)
class Surface:
    """A painted area with a friction; later surfaces cover earlier ones.

    ``rings`` and ``fill_rule`` describe a single drawn shape. A labelled group is the union of
    its children, each with its own fill rule: then ``regions`` holds one :class:`Region` per
    child (the truth for insideness) and ``rings`` all their rings, for drawing.
    """

    kind: str
    friction: float
    rings: tuple[np.ndarray, ...]
    fill_rule: str = "nonzero"
    element_id: str = ""
    regions: tuple[Region, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "rings", _frozen_rings(self.rings))
        if not self.regions:
            object.__setattr__(self, "regions", (Region(self.rings, self.fill_rule),))

    def contains(self, x, y) -> np.ndarray:
        """Whether each point is on this surface (half-open rule, fill rules respected)."""
        x, y = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
        inside = np.zeros(x.shape, dtype=bool)
        for region in self.regions:
            inside |= region.contains(x, y)
        return inside


@dataclass(frozen=True, eq=False)
class Obstacle:
    """A solid polygon (one or more rings, absolute px); ``movable`` ones are pushed by robots."""

    movable: bool
    rings: tuple[np.ndarray, ...]
    element_id: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "rings", _frozen_rings(self.rings))


@dataclass(frozen=True)
class Puck:
    """A movable disc; ``radius`` is the drawn (sensed) radius in px.

    ``kind`` is the lower-case label: ``"bigpuck"``, ``"smallpuck"`` or ``"puck"``.
    """

    x: float
    y: float
    radius: float
    kind: str = "puck"
    element_id: str = field(default="", compare=False)


@dataclass(frozen=True, eq=False)
class Scenario:
    """An arena: size, start poses, surfaces in painting order, obstacles and pucks.

    Sizes and coordinates are px with y down; ``robots`` are in document order (the order in
    which controllers are handed out). ``centre_lines`` are the road loops' centre lines in
    driving order, what progress along the road is measured on (none: no progress).
    ``tiles`` are the ``(x, y, width, height)`` px of the walled-off tiles of an atlas of
    tracks (:mod:`vivae_gym.scenario.atlas`): a picture of a robot shows the tile it is in
    (none: the whole page).
    """

    name: str
    width: float
    height: float
    robots: tuple[Pose, ...]
    surfaces: tuple[Surface, ...]
    obstacles: tuple[Obstacle, ...] = ()
    pucks: tuple[Puck, ...] = ()
    source: str | None = None
    centre_lines: tuple[CentreLine, ...] = ()
    tiles: tuple[tuple[float, float, float, float], ...] = ()

    def tile_at(self, x: float, y: float) -> tuple[float, float, float, float]:
        """The tile holding the point ``(x, y)`` px, or the whole page if none does."""
        for tile in self.tiles:
            if tile[0] <= x < tile[0] + tile[2] and tile[1] <= y < tile[1] + tile[3]:
                return tile
        return (0.0, 0.0, self.width, self.height)

    @functools.cached_property
    def friction_layers(self) -> tuple[tuple[EdgeTable, str, float], ...]:
        """``(edges, fill rule, friction)`` of every region in painting order: what
        :meth:`friction_at` looks up and :func:`vivae_gym.raster.friction_raster` paints."""
        return tuple(
            (region.edges, region.fill_rule, float(surface.friction))
            for surface in self.surfaces
            for region in surface.regions
        )

    def friction_at(self, x, y):
        """Friction of the topmost surface containing each point, :data:`NO_SURFACE` if none.

        Exact on floats, half-open like Java's ``Shape.contains``: a ``<rect x y w h>`` holds
        ``x <= px < x + w`` and ``y <= py < y + h``.

        Args:
            x, y: coordinates in px, scalars or arrays (broadcast together).

        Returns:
            A float for scalar input, else a float64 array of the broadcast shape.
        """
        return lookup(self.friction_layers, x, y, NO_SURFACE)
