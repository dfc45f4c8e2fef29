"""Several generated tracks as one scenario: an atlas of walled-off tiles, one track each.

Training on a list of tracks must stay a function of each episode's seed, whatever batch or
worker runs it. An env has one scenario, and its ``start`` option already picks an episode's
start pose by the episode's seed (``start[seed % len(start)]``); so the K tracks of a list are
laid out side by side in one page, tile ``k`` holding track ``k`` and start pose ``k``, and an
episode seeded ``s`` that starts from pose ``s % K`` drives track ``k = s % K`` in the single
env, the vector env and any worker's chunk alike.

Between the tiles runs a gutter of fixed obstacle (a wall) with no surface under it, wider than
the sensors reach: a robot cannot cross it, and a sensor looking into it reads nothing, as it
would past the page's edge, so no robot or sensor of one track can reach another. A list of one
track is the track itself.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from .centre_line import CentreLine
from .data import Obstacle, Pose, Region, Scenario, Surface
from .limits import MAX_ARENA_SIDE, raster_size_error
from .procedural import TrackConfig, check_track_seed, generate_track

#: The most tracks a ``track_seed`` list may hold (the raster's size bounds it further).
MAX_TRACKS = 256
#: The narrowest gutter (px) between two tiles: the page's own walls are 50 px thick.
MIN_GUTTER = 64


def gutter_for(reach: float) -> int:
    """The gutter (px) between tiles for sensors that reach ``reach`` px from the robot's
    centre: wider than that reach, so that none sees past it into another tile."""
    return max(MIN_GUTTER, math.ceil(reach) + 1)


def check_track_seeds(track_seed: Any) -> tuple[int, ...]:
    """``track_seed`` as a tuple of seeds: an integer or a non-empty list of at most
    :data:`MAX_TRACKS` of them (TypeError for another type, ValueError out of range)."""
    if isinstance(track_seed, np.ndarray) and track_seed.ndim == 1:
        track_seed = track_seed.tolist()
    if isinstance(track_seed, list | tuple):
        if not track_seed:
            raise ValueError("track_seed is an empty list: give a seed or a list of seeds")
        if len(track_seed) > MAX_TRACKS:
            raise ValueError(f"track_seed lists {len(track_seed)} tracks; at most {MAX_TRACKS}")
        return tuple(check_track_seed(seed) for seed in track_seed)
    if isinstance(track_seed, int | np.integer) and not isinstance(track_seed, bool):
        return (check_track_seed(track_seed),)
    raise TypeError(f"track_seed must be an integer or a list of them, not {track_seed!r:.60}")


def layout(count: int, config: TrackConfig, gutter: int) -> tuple[int, int]:
    """The (columns, rows) of the atlas of ``count`` tiles with the smallest page, or a
    ValueError if even that page is too large to rasterise."""
    best = None
    for columns in range(1, count + 1):
        rows = math.ceil(count / columns)
        width = columns * config.width + (columns - 1) * gutter
        height = rows * config.height + (rows - 1) * gutter
        if max(width, height) <= MAX_ARENA_SIDE:
            key = (math.ceil(width) * math.ceil(height), abs(width - height))
            if best is None or key < best[0]:
                best = (key, (columns, rows), (width, height))
    if best is not None:
        (columns, rows), (width, height) = best[1], best[2]
        too_big = raster_size_error(math.ceil(height), math.ceil(width))
        if too_big is None:
            return columns, rows
    else:
        too_big = f"has a side over {MAX_ARENA_SIDE} px"
    tile = (config.width + gutter) * (config.height + gutter)
    raise ValueError(
        f"track_seed lists {count} tracks: their atlas {too_big}; at most about "
        f"{int(2**24 // tile)} tracks of {config.width:g} x {config.height:g} px"
    )


def procedural_scenario(
    track_seed: Any, config: TrackConfig | None = None, gutter: int = MIN_GUTTER
) -> Scenario:
    """The scenario of ``track_seed``: its track (a seed, or a list of one), or the atlas of a
    list's tracks, tile ``k`` and start pose ``k`` for ``track_seed[k]`` (cached)."""
    seeds = check_track_seeds(track_seed)
    config = TrackConfig() if config is None else config
    if not isinstance(config, TrackConfig):
        raise TypeError(f"track_config must be a TrackConfig, not {type(config).__name__}")
    if len(seeds) == 1:
        return generate_track(seeds[0], config)
    return _atlas(seeds, config, int(gutter))


@functools.lru_cache(maxsize=8)
def _atlas(seeds: tuple[int, ...], config: TrackConfig, gutter: int) -> Scenario:
    columns, rows = layout(len(seeds), config, gutter)
    width = columns * config.width + (columns - 1) * gutter
    height = rows * config.height + (rows - 1) * gutter
    surfaces, obstacles, robots, lines, tiles = [], [], [], [], []
    for k, seed in enumerate(seeds):
        track = generate_track(seed, config)
        x, y = (k % columns) * (config.width + gutter), (k // columns) * (config.height + gutter)
        shift = np.array([x, y], dtype=np.float64)
        prefix = f"track-{k + 1}-"
        surfaces += [_shifted_surface(s, shift, prefix) for s in track.surfaces]
        obstacles += [
            Obstacle(o.movable, tuple(r + shift for r in o.rings), prefix + o.element_id)
            for o in track.obstacles
        ]
        robots += [Pose(p.x + x, p.y + y, p.heading) for p in track.robots]
        lines += [CentreLine(line.points + shift) for line in track.centre_lines]
        tiles.append((float(x), float(y), config.width, config.height))
    for c in range(1, columns):  # the walls between the columns, then between the rows
        left = c * (config.width + gutter) - gutter
        obstacles.append(_wall(left, 0.0, gutter, height, f"gutter-column-{c}"))
    for r in range(1, rows):
        top = r * (config.height + gutter) - gutter
        obstacles.append(_wall(0.0, top, width, gutter, f"gutter-row-{r}"))
    return Scenario(
        name=f"procedural-{len(seeds)}-tracks",
        width=float(width),
        height=float(height),
        robots=tuple(robots),
        surfaces=tuple(surfaces),
        obstacles=tuple(obstacles),
        centre_lines=tuple(lines),
        tiles=tuple(tiles),
    )


def _shifted_surface(surface: Surface, shift: np.ndarray, prefix: str) -> Surface:
    regions = tuple(Region(tuple(r + shift for r in g.rings), g.fill_rule) for g in surface.regions)
    return Surface(
        surface.kind,
        surface.friction,
        tuple(r for g in regions for r in g.rings),
        surface.fill_rule,
        prefix + surface.element_id,
        regions,
    )


def _wall(x: float, y: float, width: float, height: float, ident: str) -> Obstacle:
    ring = np.array([[x, y], [x + width, y], [x + width, y + height], [x, y + height]])
    return Obstacle(False, (ring,), ident)
