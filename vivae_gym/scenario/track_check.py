"""What makes a road track valid, checked on its cells as the robot will meet them.

A generated track (:mod:`vivae_gym.scenario.procedural`) is refused unless: its road is one
connected band (one piece per gap, none without), which closed over its gaps is a ring round an
infield; its centre line runs on road all the way but in the gaps, on grass in them, at half the
road's width from either edge, the width within the configured range; the track keeps its
margin inside the page; the start pose is the centre line's first point, on road, facing along
it, with no obstacle within reach; and no obstacle closes the road to a robot (the road's cells
farther from every obstacle than half the robot's side still go round the infield).

The cells are those of the friction raster (:func:`vivae_gym.raster.friction_raster`): each
surface's coverage of the integer points (:func:`vivae_gym.scenario.insideness.coverage`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .data import SURFACE_FRICTION, Region, Scenario
from .insideness import coverage

#: How far (px) the road's width measured on its cells may stray from the drawn width: a cell
#: is a point, so each edge is known to a px, read every 0.5 px.
WIDTH_TOLERANCE = 2.5
#: Spacing (px) of the points along the centre line that are checked.
SAMPLE_SPACING = 2.0
#: Largest angle (rad) between the start's heading and the centre line's direction there.
HEADING_TOLERANCE = 0.05


@dataclass(frozen=True, eq=False)
class Track:
    """A generated track and what its check needs to know of it.

    Attributes:
        scenario: the track.
        road_widths: the configured range of the road's width (px).
        margin: grass at least between the road's edge and the page's edge (px).
        road_width: the drawn width (px).
        gaps: the gaps' ``(start, end)`` arc positions on the centre line (px).
        robot_size: the robot's side (px).
    """

    scenario: Scenario
    road_widths: tuple[float, float]
    margin: float
    road_width: float
    gaps: tuple[tuple[float, ...], ...]
    robot_size: float


def _mask(regions: list[Region], height: int, width: int) -> np.ndarray:
    """The cells whose integer point is inside any of ``regions``."""
    out = np.zeros((height, width), dtype=bool)
    for region in regions:
        cov = coverage(region.edges, region.fill_rule, height, width)
        if cov is not None:
            mask, r0, c0 = cov
            out[r0 : r0 + mask.shape[0], c0 : c0 + mask.shape[1]] |= mask
    return out


def _pieces(mask: np.ndarray) -> int:
    """The mask's connected pieces (4-connected cells)."""
    _, count = ndimage.label(mask)  # pyright: ignore[reportGeneralTypeIssues]
    return int(count)


def _is_ring(mask: np.ndarray) -> bool:
    """Whether the cells are one piece round one hole (an infield apart from the outside)."""
    return _pieces(mask) == 1 and _pieces(~mask) == 2


def track_problems(track: Track) -> list[str]:
    """What is wrong with ``track`` (an empty list: it is valid)."""
    scenario = track.scenario
    height, width = math.ceil(scenario.height), math.ceil(scenario.width)
    roads = [r for s in scenario.surfaces if s.kind == "road" for r in s.regions]
    gaps = [r for s in scenario.surfaces if s.element_id.startswith("gap") for r in s.regions]
    if len(scenario.centre_lines) != 1 or len(scenario.robots) != 1 or not roads:
        return ["a track has one road, one centre line and one start pose"]
    problems = _fit_problems(track)
    closed = _mask(roads, height, width)
    road = closed & ~_mask(gaps, height, width)
    if not _is_ring(closed):
        problems.append("the road closed over its gaps is not one ring round an infield")
    if _pieces(road) != max(1, len(track.gaps)):
        problems.append(f"the road is in {_pieces(road)} pieces with {len(track.gaps)} gap(s)")
    problems += _centre_problems(track, closed)
    problems += _start_problems(track)
    problems += _obstacle_problems(track, closed)
    return problems


def _fit_problems(track: Track) -> list[str]:
    """The road within its margin of the page, everything within the page."""
    scenario, margin = track.scenario, track.margin
    size = np.array([scenario.width, scenario.height])
    problems = []
    for surface in scenario.surfaces:
        for ring in surface.rings:
            low = margin if surface.kind == "road" else 0.0
            if np.any(ring < low - 1e-9) or np.any(ring > size - low + 1e-9):
                problems.append(f"{surface.element_id} leaves the page's margin of {low:g} px")
    for obstacle in scenario.obstacles:
        if any(np.any(r < 0) or np.any(r > size) for r in obstacle.rings):
            problems.append(f"{obstacle.element_id} leaves the page")
    low, high = track.road_widths
    if not low <= track.road_width <= high:
        problems.append(f"the road is {track.road_width:.6g} px wide, not in [{low:g}, {high:g}]")
    return problems


def _centre_problems(track: Track, closed: np.ndarray) -> list[str]:
    """The centre line on road but in the gaps, on grass in them, half a width from the edges."""
    scenario, centre = track.scenario, track.scenario.centre_lines[0]
    arc = np.arange(0.0, centre.length, SAMPLE_SPACING)
    loop = np.vstack((centre.points, centre.points[:1]))
    along = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(loop, axis=0).T))))
    points = np.column_stack([np.interp(arc, along, loop[:, k]) for k in (0, 1)])
    friction = np.asarray(scenario.friction_at(points[:, 0], points[:, 1]))
    near_gap = np.zeros(len(arc), dtype=bool)
    in_gap = np.zeros(len(arc), dtype=bool)
    for first, last in track.gaps:
        near_gap |= (arc > first - 2) & (arc < last + 2)
        in_gap |= (arc > first + 2) & (arc < last - 2)
    problems = []
    if np.any((friction != SURFACE_FRICTION["road"]) & ~near_gap):
        problems.append("the centre line leaves the road outside the gaps")
    if np.any(friction[in_gap] != SURFACE_FRICTION["grass"]):
        problems.append("a gap is not grass along the centre line")
    # The road's width across the centre line: the run of road cells through each point, read
    # along the line's normal every 0.5 px (where no obstacle stands: they are not surfaces).
    half = track.road_width / 2
    tangent = np.gradient(points, axis=0)
    tangent /= np.hypot(*tangent.T)[:, None]
    normal = np.column_stack((-tangent[:, 1], tangent[:, 0]))
    offsets = np.arange(-half - 4, half + 4 + 1e-9, 0.5)
    across = points[:, None, :] + offsets[None, :, None] * normal[:, None, :]
    cells = np.floor(across).astype(np.intp)
    height, width = closed.shape
    inside = np.zeros(cells.shape[:2], dtype=bool)
    on_page = (cells[..., 0] >= 0) & (cells[..., 0] < width) & (cells[..., 1] >= 0)
    on_page &= cells[..., 1] < height
    inside[on_page] = closed[cells[..., 1][on_page], cells[..., 0][on_page]]
    middle = len(offsets) // 2
    # the run through the middle: road cells up to the first non-road one on each side
    right = np.argmin(inside[:, middle:], axis=1) * 0.5
    left = np.argmin(inside[:, middle::-1], axis=1) * 0.5
    measured = (right + left - 0.5)[~near_gap]  # the middle point counted once
    if len(measured) and np.any(np.abs(measured - track.road_width) > WIDTH_TOLERANCE):
        problems.append(
            f"the road is not {track.road_width:.4g} px wide along the centre line "
            f"({measured.min():.3g} to {measured.max():.3g} px)"
        )
    return problems


def _start_problems(track: Track) -> list[str]:
    """The start on the centre line's first point, on road, facing along it."""
    scenario, centre = track.scenario, track.scenario.centre_lines[0]
    pose = scenario.robots[0]
    problems = []
    if scenario.friction_at(pose.x, pose.y) != SURFACE_FRICTION["road"]:
        problems.append("the start is not on road")
    if math.hypot(pose.x - centre.points[0, 0], pose.y - centre.points[0, 1]) > 1e-9:
        problems.append("the start is not the centre line's first point")
    dx, dy = centre.points[1] - centre.points[-1]  # the direction through the first point
    along = math.atan2(dx, -dy)
    if abs((pose.heading - along + math.pi) % math.tau - math.pi) > HEADING_TOLERANCE:
        problems.append("the start does not face along the centre line")
    return problems


def _obstacle_problems(track: Track, closed: np.ndarray) -> list[str]:
    """No obstacle near the start; none closing the road to a robot: the road's cells (closed
    over its gaps, which a robot crosses on grass) that a robot's centre can reach, clear of
    every obstacle by half its side, still go round the infield."""
    scenario = track.scenario
    if not scenario.obstacles:
        return []
    height, width = closed.shape
    regions = [Region(o.rings) for o in scenario.obstacles]
    blocked = _mask(regions, height, width)
    reach = track.robot_size / 2 + 1
    # Cells within reach of an obstacle, found in the window round the obstacles only.
    free = np.ones_like(blocked)
    pad = math.ceil(reach) + 1
    for region in regions:
        x0, y0, x1, y1 = region.edges.bbox
        r0, c0 = max(math.floor(y0) - pad, 0), max(math.floor(x0) - pad, 0)
        r1, c1 = min(math.ceil(y1) + pad + 1, height), min(math.ceil(x1) + pad + 1, width)
        distance = np.asarray(ndimage.distance_transform_edt(~blocked[r0:r1, c0:c1]))
        free[r0:r1, c0:c1] &= distance > reach
    problems = []
    if not _is_ring(closed & free):
        problems.append("an obstacle closes the road to a robot")
    pose = scenario.robots[0]
    rows, cols = np.ogrid[:height, :width]
    near = (cols - pose.x) ** 2 + (rows - pose.y) ** 2 <= (2 * track.robot_size) ** 2
    if np.any(blocked & near):
        problems.append("an obstacle stands within reach of the start")
    return problems
