"""What the distance rays can hit: each robot's view of the walls and fixed obstacles, the
movables of its own arena and the other robots in it, as the sensors read them (local px).

The outlines are taken once per batch from the world, in each body's own frame
(:class:`RayTargets`), and placed at the bodies' current poses whenever the rays are read
(:meth:`RayTargets.at`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .robot import RobotSpec
from .sensors import Obstructions
from .world import World, wall_rings


def edges(rings: Sequence[np.ndarray]) -> np.ndarray:
    """Closed rings → (E, 4) segments x0, y0, x1, y1."""
    if not rings:
        return np.zeros((0, 4))
    return np.concatenate([np.hstack((r, np.roll(r, -1, axis=0))) for r in rings])


class RayTargets:
    """The outlines a batch's rays can hit: the page's walls and fixed obstacles (shared by
    every robot), each movable part's outline or disc, and a robot's square."""

    def __init__(self, world: World, robot: RobotSpec) -> None:
        scenario = world.scenario
        self.static_segments = edges(
            wall_rings(scenario.width, scenario.height)
            + [r for o in scenario.obstacles if not o.movable for r in o.rings]
        )
        parts = world.parts
        self.part_edges = [edges(p.rings) for p in parts if p.rings]
        self.polygon_parts = np.array([i for i, p in enumerate(parts) if p.rings], dtype=np.intp)
        self.puck_parts = np.array([i for i, p in enumerate(parts) if not p.rings], dtype=np.intp)
        self.puck_radius = np.array([parts[i].radius for i in self.puck_parts])
        half = robot.size / 2
        self.robot_corners = np.array([(-half, -half), (half, -half), (half, half), (-half, half)])
        self.num_robots, self.num_tiles = world.num_robots, world.num_tiles
        self.per_tile, self.robots_per_tile = len(parts), world.robots_per_tile
        self.tile_of_robot = world.tile_of_body[: world.num_robots]

    def at(self, position: np.ndarray, angle: np.ndarray) -> Obstructions:
        """What each robot's rays can hit with every body at local ``position`` (B, 2) and
        ``angle`` (B,), robots first: its tile's movables and other robots."""
        n, tiles, per_tile = self.num_robots, self.num_tiles, self.per_tile
        tile = self.tile_of_robot
        movable_pos = position[n:].reshape(tiles, per_tile, 2)
        movable_angle = angle[n:].reshape(tiles, per_tile)
        own = []
        for part, part_edges in zip(self.polygon_parts, self.part_edges, strict=True):
            c, s = np.cos(movable_angle[:, part]), np.sin(movable_angle[:, part])
            rotation = np.stack((np.stack((c, -s), -1), np.stack((s, c), -1)), -2)  # (T, 2, 2)
            ends = part_edges.reshape(-1, 2, 2)
            world_ends = (
                np.einsum("tij,ekj->teki", rotation, ends) + movable_pos[:, part, None, None]
            )
            own.append(world_ends.reshape(tiles, -1, 4)[tile])
        k = self.robots_per_tile
        if k > 1:  # the outlines of the other robots of each robot's own tile
            c, s = np.cos(angle[:n]), np.sin(angle[:n])
            corners = self.robot_corners
            x = position[:n, 0:1] + corners[:, 0] * c[:, None] - corners[:, 1] * s[:, None]
            y = position[:n, 1:2] + corners[:, 0] * s[:, None] + corners[:, 1] * c[:, None]
            square = np.stack((x, y), -1)  # (N, 4, 2)
            square_edges = np.concatenate((square, np.roll(square, -1, axis=1)), -1)  # (N, 4, 4)
            by_tile = square_edges.reshape(tiles, 1, k * 4, 4)
            others = np.broadcast_to(by_tile, (tiles, k, k * 4, 4)).copy()
            same = np.repeat(np.eye(k, dtype=bool), 4, axis=1)  # (k, k*4)
            others[:, same] = np.nan
            own.append(others.reshape(n, k * 4, 4))
        own_segments = np.concatenate(own, axis=1) if own else np.zeros((n, 0, 4))
        if len(self.puck_parts):
            centers = movable_pos[:, self.puck_parts]  # (T, C, 2)
            radius = np.broadcast_to(self.puck_radius, centers.shape[:2])[..., None]
            circles = np.concatenate((centers, radius), -1)[tile]
        else:
            circles = np.zeros((n, 0, 3))
        return Obstructions(self.static_segments, own_segments, circles)
