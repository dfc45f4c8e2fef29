"""The batched ViVAE model: N robots stepped, sensed and measured together.

This is the one code path behind both the single env (a batch of one) and the vector env.
Per step and robot, as the original (SEMANTICS.md §2.2, §3, §11):

1. the control law turns (left, right) into thrust and a turn, using last step's speed;
2. thrust is added along the heading (capped at the top speed), the turn to ω;
3. every dynamic body is damped by ``1 - D/m`` with ``D = base + friction`` read from the raster
   at the pose it had at the *start of the previous step* (phys2d's stale damping), ω by
   ``1 - R/I``;
4. one pymunk step of 1/60 s; the distance moved goes to the odometer.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .config import ViVAEConfig
from .control import get_control_law
from .robot import DT, RobotSpec, apply_thrust
from .scenario import NO_SURFACE, Scenario
from .sensors import (
    INITIAL_FRICTION,
    SENSOR_LAYOUTS,
    Obstructions,
    SurfaceGrid,
    VivaeSensors,
)
from .world import World, wall_rings


@dataclass(frozen=True)
class Frame:
    """What a renderer needs to draw one robot's arena at one instant (local px)."""

    position: np.ndarray  # (R, 2) robots sharing the arena, the observed one first
    angle: np.ndarray  # (R,)
    probes: np.ndarray  # (P, 2) friction probe points of the observed robot
    readings: np.ndarray  # (P,) normalised friction readings, road 0 .. grass 1
    rays: np.ndarray  # (k, 2, 2) distance-ray segments (empty for the grid layout)
    ray_readings: np.ndarray  # (k,)
    movables: tuple[np.ndarray, ...]  # current outline rings of movable obstacles
    pucks: np.ndarray  # (C, 3) x, y, radius
    speed: float  # px/s
    average_speed: float  # fraction of the top speed, the paper's fitness
    steps: int


def _edges(rings: Sequence[np.ndarray]) -> np.ndarray:
    """Closed rings → (E, 4) segments x0, y0, x1, y1."""
    if not rings:
        return np.zeros((0, 4))
    return np.concatenate([np.hstack((r, np.roll(r, -1, axis=0))) for r in rings])


class Simulation:
    """``num_envs`` robots on one scenario, independent unless ``shared_arena``."""

    def __init__(
        self,
        scenario: Scenario,
        config: ViVAEConfig,
        num_envs: int,
        shared_arena: bool = False,
        robot: RobotSpec | None = None,
    ) -> None:
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if config.start != "random" and config.start >= len(scenario.robots):
            raise ValueError(
                f"start={config.start} but scenario {scenario.name!r} has "
                f"{len(scenario.robots)} start pose(s) (0..{len(scenario.robots) - 1})"
            )
        self.scenario = scenario
        self.config = config
        self.robot = robot or RobotSpec()
        self.num_envs = num_envs
        self.shared_arena = shared_arena
        #: Distance covered in one step at top speed (px): the unit of reward and fitness.
        self.top_speed_step = self.robot.max_speed * DT
        if config.sensor_layout == "grid":
            self.sensors: SurfaceGrid | VivaeSensors = SurfaceGrid(
                config.sensor_grid, config.sensor_radii
            )
        else:
            self.sensors = SENSOR_LAYOUTS["vivae"](
                config.rays, config.ray_length, config.friction_distance
            )
        self.law = get_control_law(config.control)
        tiles, per_tile = (1, num_envs) if shared_arena else (num_envs, 1)
        self.world = World(scenario, tiles, per_tile, self.robot)
        self.raster = scenario.raster
        height, width = self.raster.shape
        # Damping reads 0 off the page (the original's raster) and -1 where nothing is drawn.
        self._damping_raster = np.where(self.raster == NO_SURFACE, -1.0, self.raster)
        self._raster_size = (width, height)

        n, b = num_envs, self.world.num_bodies
        self.position = np.zeros((b, 2))
        self.velocity = np.zeros((b, 2))
        self.angle = np.zeros(b)
        self.angular_velocity = np.zeros(b)
        self.damping_position = np.zeros((b, 2))
        self.previous_speed = np.zeros(n)
        self.odometer = np.zeros(n)
        self.steps = np.zeros(n, dtype=np.int64)
        self.collisions = np.zeros(n, dtype=np.int64)
        self.touching = np.zeros(n, dtype=bool)
        self.memory = np.full((n, self.sensors.num_probes), INITIAL_FRICTION)
        self.start_index = np.zeros(n, dtype=np.int64)

        self._static_segments = _edges(
            wall_rings(scenario.width, scenario.height)
            + [r for o in scenario.obstacles if not o.movable for r in o.rings]
        )
        parts = self.world.parts
        self._part_edges = [_edges(p.rings) for p in parts if p.rings]
        self._polygon_parts = np.array([i for i, p in enumerate(parts) if p.rings], dtype=np.intp)
        self._puck_parts = np.array([i for i, p in enumerate(parts) if not p.rings], dtype=np.intp)
        self._puck_radius = np.array([parts[i].radius for i in self._puck_parts])
        half = self.robot.size / 2
        self._robot_corners = np.array([(-half, -half), (half, -half), (half, half), (-half, half)])

    # ------------------------------------------------------------------ reset
    def reset(self, rngs: Sequence[np.random.Generator], mask: np.ndarray | None = None) -> None:
        """Put the robots selected by ``mask`` (all by default) at a start pose, at rest."""
        n = self.num_envs
        mask = np.ones(n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        poses = self.scenario.robots
        config = self.config
        for i in np.flatnonzero(mask):
            rng = rngs[i]
            index = int(rng.integers(len(poses))) if config.start == "random" else config.start
            pose = poses[index]
            x, y, heading = pose.x, pose.y, pose.heading
            if config.start_position_noise > 0:
                dx, dy = rng.uniform(-config.start_position_noise, config.start_position_noise, 2)
                x = min(max(x + dx, 0.0), self.scenario.width)
                y = min(max(y + dy, 0.0), self.scenario.height)
            if config.start_heading_noise > 0:
                heading += rng.uniform(-config.start_heading_noise, config.start_heading_noise)
            self.start_index[i] = index
            self.position[i] = (x, y)
            self.angle[i] = heading
        robots = np.flatnonzero(mask)
        self.velocity[robots] = 0.0
        self.angular_velocity[robots] = 0.0
        movables = self._movables_of(mask)
        home = self.world.movable_home
        offset = self.world.num_robots
        self.position[offset + movables] = home[movables, :2]
        self.angle[offset + movables] = home[movables, 2]
        self.velocity[offset + movables] = 0.0
        self.angular_velocity[offset + movables] = 0.0
        self.world.set_state(self.position, self.velocity, self.angle, self.angular_velocity)
        reset_bodies = np.concatenate([robots, offset + movables])
        self.damping_position[reset_bodies] = self.position[reset_bodies]
        self.previous_speed[mask] = 0.0
        self.odometer[mask] = 0.0
        self.steps[mask] = 0
        self.collisions[mask] = 0
        self.touching[mask] = False
        self.memory[mask] = INITIAL_FRICTION

    def _movables_of(self, mask: np.ndarray) -> np.ndarray:
        """Movable-body indices to put back: a tile's own, or all of a shared arena at once."""
        per_tile = len(self.world.parts)
        if self.shared_arena:
            return np.arange(per_tile) if mask.all() else np.zeros(0, dtype=np.intp)
        tiles = np.flatnonzero(mask)
        return (tiles[:, None] * per_tile + np.arange(per_tile)).ravel()

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance every robot one step; returns distance moved (px) and new collisions."""
        n = self.num_envs
        robot = self.robot
        velocity, angular_velocity = self.velocity, self.angular_velocity
        thrust, turn = self.law(actions, self.previous_speed, robot.max_speed)
        speed = np.sqrt(np.einsum("ij,ij->i", velocity[:n], velocity[:n]))
        self.previous_speed = speed
        velocity[:n] = apply_thrust(velocity[:n], self.angle[:n], thrust, robot.max_speed)
        angular_velocity[:n] += turn
        damping = self.world.base_damping + self._friction_under(self.damping_position)
        velocity *= (1.0 - damping / self.world.mass)[:, None]
        angular_velocity *= self.world.angular_factor
        self.world.set_velocities(velocity, angular_velocity)
        self.world.step(DT)
        self.damping_position = self.position
        position, self.velocity, self.angle, self.angular_velocity = self.world.get_state()
        moved = np.hypot(*(position[:n] - self.damping_position[:n]).T)
        self.position = position
        self.odometer += moved
        self.steps += 1
        self.touching, began = self.world.robot_contacts()
        self.collisions += began
        return moved, began

    def _friction_under(self, position: np.ndarray) -> np.ndarray:
        """Surface friction at each body's raster cell: 0 off the page, -1 where undrawn."""
        width, height = self._raster_size
        ix = np.floor(position[:, 0]).astype(np.int64)
        iy = np.floor(position[:, 1]).astype(np.int64)
        inside = (ix >= 0) & (ix < width) & (iy >= 0) & (iy < height)
        friction = np.take(self._damping_raster, np.where(inside, iy * width + ix, 0))
        return np.where(inside, friction, 0.0)

    # ------------------------------------------------------------------ sensing
    def observe(self) -> np.ndarray:
        n = self.num_envs
        obstructions = self.obstructions() if self.sensors.needs_obstructions else None
        return self.sensors.observe(
            self.position[:n], self.angle[:n], self.raster, self.memory, obstructions
        )

    def obstructions(self) -> Obstructions:
        """What each robot's rays can hit right now: its tile's movables and other robots."""
        n = self.num_envs
        world = self.world
        tiles, per_tile = world.num_tiles, len(world.parts)
        tile = world.tile_of_body[:n]
        movable_pos = self.position[n:].reshape(tiles, per_tile, 2)
        movable_angle = self.angle[n:].reshape(tiles, per_tile)
        own = []
        for part, edges in zip(self._polygon_parts, self._part_edges, strict=True):
            c, s = np.cos(movable_angle[:, part]), np.sin(movable_angle[:, part])
            rotation = np.stack((np.stack((c, -s), -1), np.stack((s, c), -1)), -2)  # (T, 2, 2)
            ends = edges.reshape(-1, 2, 2)
            world_ends = np.einsum("tij,ekj->teki", rotation, ends) + movable_pos[:, part, None, None]
            own.append(world_ends.reshape(tiles, -1, 4)[tile])
        if world.robots_per_tile > 1:
            c, s = np.cos(self.angle[:n]), np.sin(self.angle[:n])
            corners = self._robot_corners
            x = self.position[:n, 0:1] + corners[:, 0] * c[:, None] - corners[:, 1] * s[:, None]
            y = self.position[:n, 1:2] + corners[:, 0] * s[:, None] + corners[:, 1] * c[:, None]
            square = np.stack((x, y), -1)  # (N, 4, 2)
            edges = np.concatenate((square, np.roll(square, -1, axis=1)), -1)  # (N, 4, 4)
            others = np.broadcast_to(edges.reshape(1, n * 4, 4), (n, n * 4, 4)).copy()
            same = np.repeat(np.eye(n, dtype=bool), 4, axis=1)  # (N, N*4)
            others[same] = np.nan
            own.append(others)
        own_segments = np.concatenate(own, axis=1) if own else np.zeros((n, 0, 4))
        if len(self._puck_parts):
            centers = movable_pos[:, self._puck_parts]  # (T, C, 2)
            radius = np.broadcast_to(self._puck_radius, centers.shape[:2])[..., None]
            circles = np.concatenate((centers, radius), -1)[tile]
        else:
            circles = np.zeros((n, 0, 3))
        return Obstructions(self._static_segments, own_segments, circles)

    def average_speed(self) -> np.ndarray:
        """Average speed so far as a fraction of the top speed: the paper's fitness."""
        return self.odometer / np.maximum(self.steps, 1) / self.top_speed_step

    def info(self) -> dict[str, np.ndarray]:
        n = self.num_envs
        return {
            "x": self.position[:n, 0].copy(),
            "y": self.position[:n, 1].copy(),
            "heading": np.remainder(self.angle[:n] + math.pi, 2 * math.pi) - math.pi,
            "speed": np.hypot(*self.velocity[:n].T),
            "odometer": self.odometer.copy(),
            "average_speed": self.average_speed(),
            "collisions": self.collisions.copy(),
            "start_index": self.start_index.copy(),
        }

    # ------------------------------------------------------------------ rendering
    def frame(self, index: int = 0) -> Frame:
        """A snapshot of robot ``index`` and the bodies of its arena, for drawing."""
        n = self.num_envs
        world = self.world
        tile = world.tile_of_body[index]
        robots = np.flatnonzero(world.tile_of_body[:n] == tile)
        robots = np.concatenate(([index], robots[robots != index]))
        position, angle = self.position[index : index + 1], self.angle[index : index + 1]
        probes = self.sensors.probes(position, angle)[0]
        readings = np.clip(
            (self.memory[index] - 1.0) / 9.0, -1.0, 1.0
        )
        rays = np.zeros((0, 2, 2))
        ray_readings = np.zeros(0)
        if isinstance(self.sensors, VivaeSensors):
            start, ray = self.sensors.ray_segments(position, angle)
            rays = np.stack((start[0], start[0] + ray[0]), axis=1)
            ray_readings = self.observe()[index, : self.sensors.num_probes]
        per_tile = len(world.parts)
        movables = []
        pucks = []
        for k, part in enumerate(world.parts):
            body = n + tile * per_tile + k
            c, s = math.cos(self.angle[body]), math.sin(self.angle[body])
            rotation = np.array([[c, -s], [s, c]])
            if part.rings:
                movables.extend(ring @ rotation.T + self.position[body] for ring in part.rings)
            else:
                pucks.append((*self.position[body], part.radius))
        return Frame(
            position=self.position[robots].copy(),
            angle=self.angle[robots].copy(),
            probes=probes,
            readings=readings,
            rays=rays,
            ray_readings=ray_readings,
            movables=tuple(movables),
            pucks=np.array(pucks).reshape(-1, 3),
            speed=float(np.hypot(*self.velocity[index])),
            average_speed=float(self.average_speed()[index]),
            steps=int(self.steps[index]),
        )
