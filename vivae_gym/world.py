"""The physical world: one pymunk space per arena, all at the same coordinates.

Each independent env of a batch (or team) has an arena of its own, with its own walls, fixed and
movable obstacles and pucks, in a chipmunk space of its own; :class:`vivae_gym.chipmunk.Spaces`
steps them all in one compiled loop. State goes in and out as numpy arrays in *local*
(scenario) coordinates.

Why a space per arena, not one space for the batch: chipmunk's result for one arena depends on
what else shares its space. Its bounding-box tree hands every touching pair of dynamic shapes to
the narrow phase in the order the tree happens to hold them, and that order depends on every
shape in the tree; a polygon–polygon contact (a robot against a crate or another robot)
computed as (A, B) lists its contact points in another order than (B, A), and the solver, which
applies impulses contact by contact, rounds differently. The order of the arbiters that share a
body (a crate pushed by a robot and touching a wall) moves with the tree too. In a shared space
a robot of a batch of 50 and the same robot in a batch of 25 drifted apart by 2e-10 px within
500 steps of pushing a crate, and then diverged. In a space of its own an arena's tree holds
only its own shapes, so an episode replays bit for bit in any batch, chunk or process; and a
reset renews the arena's index (:meth:`World.renew`), so that it replays after other episodes
in the same env too.

Where nothing can touch (most steps of a robot driving on road or grass), an arena's step is
made by our own compiled loop, bit for bit as ``cpSpaceStep`` would make it, at a fraction of
the cost of a thousand spaces' buffers spread over memory (see :mod:`vivae_gym.chipmunk`);
:attr:`World.free_motion` turns it off.

Every arena sits at the same place, its page's top-left corner at ``ORIGIN`` in world
coordinates: chipmunk's arithmetic works in absolute coordinates and rounds differently at
different offsets. The page lies in [2**20, 2**21), where doubles are evenly spaced, which
keeps free motion exact.
"""

from __future__ import annotations

import math
import pickle
from dataclasses import dataclass
from typing import Any

import numpy as np
import pymunk
import pymunk.autogeometry

from . import kernels
from .chipmunk import (
    Spaces,
    bias_velocities,
    clear_bias_velocities,
    readd_shapes,
    set_bias_velocities,
)
from .damping import (
    OBSTACLE_BASE_DAMPING,
    OBSTACLE_MASS,
    OBSTACLE_ROTATIONAL_DAMPING,
    PUCK_BASE_DAMPING,
    PUCK_MASS,
    PUCK_ROTATIONAL_DAMPING,
    angular_factor,
)
from .memory import check_memory
from .robot import RobotSpec
from .scenario import Scenario

#: World coordinates of every arena's page corner: 100 px of room for the 50 px walls.
ORIGIN = float(2**20) + 100.0
WALL_THICKNESS = 50.0
#: Memory an arena holds whatever its scenario, for memory checks: chipmunk's buffers of a
#: space (four 32 KiB contact buffers, arbiter and tree pools), its walls, and what the
#: simulation keeps per arena (measured: 266 KiB for an empty page after stepping, 330 KiB in
#: ``arena`` with its robots pushing crates).
ARENA_BYTES = 320 * 2**10
#: ... and per convex shape piece (a wall, fixed obstacle or movable piece; measured 1.3 KiB),
#: and per dynamic body (a robot, crate or puck with its rows of the state; measured 3.5 KiB).
PIECE_BYTES = 2 * 2**10
BODY_BYTES = 4 * 2**10

ROBOT, STATIC, MOVABLE = 1, 2, 3  # pymunk collision types


@dataclass(frozen=True)
class MovablePart:
    """A movable body's template: rings relative to its centre, or a disc radius."""

    center: tuple[float, float]
    rings: tuple[np.ndarray, ...]  # local vertices; empty for pucks
    radius: float  # sensed radius for pucks, 0 for polygons
    mass: float
    moment: float
    base_damping: float
    angular_factor: float


def _signed_area(ring: np.ndarray) -> float:
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _is_convex(ring: np.ndarray) -> bool:
    edges = np.roll(ring, -1, axis=0) - ring
    cross = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
    cross = cross[np.abs(cross) > 1e-9]
    return bool(np.all(cross > 0) or np.all(cross < 0))


def convex_pieces(ring: np.ndarray) -> list[np.ndarray]:
    """Split a polygon ring into convex pieces that pymunk's ``Poly`` can hold.

    Concave outlines (the original's U-shapes) go through chipmunk's approximate convex
    decomposition; a ring it cannot handle (self-intersecting) falls back to its convex hull.
    """
    if len(ring) < 3:
        return []
    if _is_convex(ring):
        return [ring]
    points = [tuple(p) for p in ring]
    for candidate in (points, points[::-1]):
        try:
            hulls = pymunk.autogeometry.convex_decomposition(candidate + [candidate[0]], 0.05)
        except Exception:  # chipmunk refuses one winding; try the other
            continue
        pieces = [np.array([(v.x, v.y) for v in hull[:-1]]) for hull in hulls if len(hull) > 3]
        if pieces:
            return pieces
    return [ring]


def movable_parts(scenario: Scenario) -> list[MovablePart]:
    """Templates of the scenario's movable obstacles, then its pucks, in scenario order."""
    parts = []
    for obstacle in scenario.obstacles:
        if not obstacle.movable:
            continue
        points = np.concatenate(obstacle.rings)
        lo, hi = points.min(axis=0), points.max(axis=0)
        center = (lo + hi) / 2.0  # the original's body origin: the bounding-box centre
        area = sum(abs(_signed_area(r)) for r in obstacle.rings)
        moment = OBSTACLE_MASS * area / 12.0  # phys2d: I = m * area / 12
        # phys2d's per-step factor 1 - R/I goes negative below 180 px²; clamp to stay stable.
        factor = min(max(angular_factor(OBSTACLE_ROTATIONAL_DAMPING, moment), 0.0), 1.0)
        parts.append(
            MovablePart(
                center=(float(center[0]), float(center[1])),
                rings=tuple(r - center for r in obstacle.rings),
                radius=0.0,
                mass=OBSTACLE_MASS,
                moment=moment,
                base_damping=OBSTACLE_BASE_DAMPING,
                angular_factor=factor,
            )
        )
    for puck in scenario.pucks:
        body_radius = math.floor(puck.radius)  # phys2d used integer d/2
        moment = PUCK_MASS * (math.pi * body_radius) ** 2 / 12.0
        parts.append(
            MovablePart(
                center=(puck.x, puck.y),
                rings=(),
                radius=puck.radius,
                mass=PUCK_MASS,
                moment=moment,
                base_damping=PUCK_BASE_DAMPING,
                angular_factor=angular_factor(PUCK_ROTATIONAL_DAMPING, moment),
            )
        )
    return parts


def wall_rings(width: float, height: float) -> list[np.ndarray]:
    """The four 50 px walls just outside the page; their inner faces lie on its edges."""
    t = WALL_THICKNESS
    boxes = [(0, -t, width, t), (0, height, width, t), (width, 0, t, height), (-t, 0, t, height)]
    return [
        np.array([(x, y), (x + w, y), (x + w, y + h), (x, y + h)], float) for x, y, w, h in boxes
    ]


def arena_bytes(static_pieces: int, bodies: int, dynamic_pieces: int) -> int:
    """Bytes one arena holds: :data:`ARENA_BYTES`, plus its shapes and bodies (a scenario of
    many obstacles holds more; ``arena``'s 24 shapes and 8 bodies: 400 KiB)."""
    return ARENA_BYTES + PIECE_BYTES * (static_pieces + dynamic_pieces) + BODY_BYTES * bodies


def check_arenas(num_tiles: int, nbytes: int, name: str) -> None:
    """Refuse ``num_tiles`` arenas of ``nbytes`` each (of scenario ``name``) that this process
    could not allocate (:func:`vivae_gym.memory.memory_budget`), before building any: chipmunk
    does not check its allocations and would die with a segfault half-way."""
    check_memory(
        f"{num_tiles} independent arenas of scenario {name!r} (a pymunk space each, "
        f"~{nbytes // 2**10} KiB)",
        float(num_tiles) * nbytes,
        "build fewer envs at once",
    )


class World:
    """``num_tiles`` arenas ("tiles") of a scenario with ``robots_per_tile`` robots each, every
    tile in a pymunk space of its own.

    Dynamic bodies are indexed robots first (tile-major), then movables (tile-major); all
    arrays this class returns or takes follow that order and local coordinates.
    """

    #: Whether arenas in which nothing can touch are stepped by our own loop
    #: (:meth:`vivae_gym.chipmunk.Spaces.step`): the same bits, faster; False forces a full
    #: ``cpSpaceStep`` of every arena (what the tests compare it with).
    free_motion = True

    def __init__(
        self,
        scenario: Scenario,
        num_tiles: int,
        robots_per_tile: int,
        robot: RobotSpec,
    ) -> None:
        self.scenario = scenario
        self.robot = robot
        self.num_tiles = num_tiles
        self.robots_per_tile = robots_per_tile
        self.num_robots = num_tiles * robots_per_tile
        self.parts = movable_parts(scenario)
        self.num_movables = num_tiles * len(self.parts)
        self.num_bodies = self.num_robots + self.num_movables
        #: World coordinates of a tile's page corner, the same for every tile.
        self.origin = np.array([ORIGIN, ORIGIN])
        #: ``origin`` per body, for the kernels that convert between world and local coordinates.
        self.body_origin = np.broadcast_to(self.origin, (self.num_bodies, 2))
        # Chipmunk multiplies the two shapes' coefficients, phys2d took their geometric mean.
        self._shape_friction = math.sqrt(robot.friction)
        static_rings = wall_rings(scenario.width, scenario.height)
        static_rings += [r for o in scenario.obstacles if not o.movable for r in o.rings]
        static_pieces = [p + self.origin for ring in static_rings for p in convex_pieces(ring)]
        movable_shapes = [
            [piece for ring in part.rings for piece in convex_pieces(ring)] for part in self.parts
        ]
        #: Bytes each arena holds, its robots included (see :func:`arena_bytes`).
        self.arena_nbytes = arena_bytes(
            len(static_pieces),
            robots_per_tile + len(self.parts),
            robots_per_tile + sum(max(len(p), 1) for p in movable_shapes),
        )
        check_arenas(num_tiles, self.arena_nbytes, scenario.name)

        robots: list[pymunk.Body] = []
        movables: list[pymunk.Body] = []
        self.spaces = []
        self._static_shapes = len(static_pieces)  # chipmunk numbers a tile's shapes from 0
        #: Each tile's dynamic shapes in the order they were added (see :meth:`renew`).
        self.tile_shapes: list[list[pymunk.Shape]] = []
        for _ in range(num_tiles):
            space, its_robots, its_movables, shapes = self._new_tile(static_pieces, movable_shapes)
            robots += its_robots
            movables += its_movables
            self.spaces.append(space)
            self.tile_shapes.append(shapes)
        self.bodies = robots + movables

        self.mass = np.array([b.mass for b in self.bodies])
        self.angular_factor = np.array(
            [robot.angular_factor] * self.num_robots
            + [p.angular_factor for _ in range(num_tiles) for p in self.parts]
        )
        tile_of_robot = np.repeat(np.arange(num_tiles), robots_per_tile)
        tile_of_movable = np.repeat(np.arange(num_tiles), len(self.parts))
        self.tile_of_body = np.concatenate([tile_of_robot, tile_of_movable])
        self.movable_home = np.array(
            [(*p.center, 0.0) for _ in range(num_tiles) for p in self.parts], float
        ).reshape(-1, 3)

        #: Returned by :meth:`robot_contacts` while nothing touches (never mutate it).
        self.no_contacts = np.zeros(self.num_robots, dtype=np.int64)
        self._bind_batch()
        self.read()

    def _new_tile(
        self, static_pieces: list[np.ndarray], movable_shapes: list[list[np.ndarray]]
    ) -> tuple[pymunk.Space, list[pymunk.Body], list[pymunk.Body], list[pymunk.Shape]]:
        """A tile's space with its walls and fixed obstacles, its robots and its movables; the
        robots, the movables and the dynamic shapes in the order they were added."""
        robot = self.robot
        # Static shapes first: chipmunk stamps each shape it indexes with a counter, and
        # :meth:`renew` re-adds only the dynamic ones, after the static ones, as here.
        space = self._new_space()
        walls = [pymunk.Poly(space.static_body, [tuple(v) for v in p]) for p in static_pieces]
        for wall in walls:
            self._configure(wall, STATIC)
        space.add(*walls)
        robots: list[pymunk.Body] = []
        movables: list[pymunk.Body] = []
        shapes: list[pymunk.Shape] = []
        for _ in range(self.robots_per_tile):
            body = pymunk.Body(robot.mass, robot.moment)
            body.position = tuple(self.origin)
            shape = pymunk.Poly.create_box(body, (robot.size, robot.size))
            self._configure(shape, ROBOT)
            space.add(body, shape)
            robots.append(body)
            shapes.append(shape)
        for part, pieces in zip(self.parts, movable_shapes, strict=True):
            body = pymunk.Body(part.mass, part.moment)
            body.position = tuple(np.asarray(part.center) + self.origin)
            parts: list[pymunk.Shape]
            if part.rings:
                parts = [pymunk.Poly(body, [tuple(v) for v in p]) for p in pieces]
            else:
                parts = [pymunk.Circle(body, math.floor(part.radius))]
            for piece in parts:
                self._configure(piece, MOVABLE)
            space.add(body, *parts)
            movables.append(body)
            shapes.extend(parts)
        return space, robots, movables, shapes

    @staticmethod
    def _new_space() -> pymunk.Space:
        space = pymunk.Space()
        space.iterations = 10
        space.gravity = (0.0, 0.0)
        space.damping = 1.0  # damping is applied by hand, per body, from the friction raster
        # phys2d's contact constants: 0.01 px allowed overlap, 80 % of it corrected per step.
        space.collision_slop = 0.01
        space.collision_bias = (1.0 - 0.8) ** 60
        return space

    def _bind_batch(self, keep: bool = False) -> None:
        """The robots' contact ids and the compiled access to the spaces: everything derived
        from the spaces (rebuilt when a copy is made). ``keep``: reuse the state array (the
        simulation views it)."""
        self._robot_ids = np.array([b.id for b in self.bodies[: self.num_robots]], dtype=np.uintp)
        self._robot_order = np.argsort(self._robot_ids)
        self._robot_ids_sorted = self._robot_ids[self._robot_order]
        if not keep:
            #: [angle, x, y, vx, vy, ω] per body in world coordinates, in our body order.
            self.state = np.zeros((self.num_bodies, 6))
        self._batch = Spaces(self.spaces, self.bodies)

    # ------------------------------------------------------------------ copies
    def __getstate__(self) -> dict[str, Any]:
        """The world without its batch buffers (C structs) and the views into them.

        pymunk copies a space's bodies, shapes and cached contacts, but not the
        contact-correction ("bias") velocities a step leaves on bodies in contact, which the
        next step spends (see :meth:`settle`), nor the numbering of polygon vertices that
        contacts are matched by; both ride along here. Nor can it copy what chipmunk's spatial
        index remembers (each touching pair's closest features last step): a copy taken
        mid-contact would drift from its original by rounding. So the original moves onto
        rebuilt spaces too, ones that its copies rebuild identically: from here on they step the
        same way, bit for bit (and may differ in the last bits from an env never copied).
        """
        self._batch.catch_up()
        snapshot = pickle.dumps(
            (self.spaces, self.bodies, self.tile_shapes), pickle.HIGHEST_PROTOCOL
        )
        physics = self._physics()
        self._restore(pickle.loads(snapshot), *physics, keep=True)
        state = self.__dict__.copy()
        for name in ("spaces", "bodies", "tile_shapes", "_batch", "state"):
            del state[name]
        state["snapshot"], state["physics"] = snapshot, physics  # a copy rebuilds from these
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        snapshot, physics = state.pop("snapshot"), state.pop("physics")
        self.__dict__.update(state)
        self._restore(pickle.loads(snapshot), *physics)

    def _shapes(self) -> list[pymunk.Shape]:
        return [shape for space in self.spaces for shape in space.shapes]

    def _physics(self) -> tuple[np.ndarray, np.ndarray, list[np.ndarray | None]]:
        """The state rows, bias velocities and polygon outlines: what rebuilt spaces need put
        back (pymunk rebuilds a polygon from the convex hull of its vertices, which may start at
        another vertex and so number the contacts differently, losing their cached impulses)."""
        outlines = [
            np.array(shape.get_vertices()) if isinstance(shape, pymunk.Poly) else None
            for shape in self._shapes()
        ]
        return self.state.copy(), bias_velocities(self.bodies), outlines

    def _restore(
        self,
        objects: tuple[list[pymunk.Space], list[pymunk.Body], list[list[pymunk.Shape]]],
        state: np.ndarray,
        bias: np.ndarray,
        outlines: list[np.ndarray | None],
        keep: bool = False,
    ) -> None:
        """Take ``objects`` (a copy of this world's spaces, bodies and tile shapes) with the
        state, bias velocities and outlines of :meth:`_physics`; the state is what the next step
        writes into pymunk."""
        self.spaces, self.bodies, self.tile_shapes = objects
        self._bind_batch(keep)
        np.copyto(self.state, state)
        set_bias_velocities(self.bodies, bias)
        for shape, outline in zip(self._shapes(), outlines, strict=True):
            if outline is not None:
                shape.unsafe_set_vertices(outline.tolist())  # as they were, not re-hulled

    # ------------------------------------------------------------------ state
    def read(self) -> None:
        """Refresh :attr:`state` from pymunk."""
        self._batch.read(self.state)

    def write(self) -> None:
        """Push :attr:`state` (poses and velocities) into pymunk."""
        self._batch.write(self.state)

    def settle(self, bodies: np.ndarray) -> None:
        """Forget the contact-correction ("bias") velocity of teleported ``bodies``: a body put
        back at its start must not inherit its last contact's push."""
        clear_bias_velocities(self.bodies[index] for index in np.asarray(bodies, dtype=np.intp))

    def renew(self, tiles: np.ndarray) -> None:
        """Make the physics of ``tiles`` (their bodies just put back at rest) what it is in a
        world just built: an episode must not depend on the ones its arena ran before.

        A teleport leaves behind what chipmunk's spatial index learned from the last episode:
        the shape of its bounding-box tree (which orients and orders the contact pairs, see the
        module docstring), the pairs' cached closest features and the cached contacts with their
        impulses. Taking every dynamic shape of the tile out of its space and putting it back,
        in the order they were first added, after the static shapes, rebuilds all of it as
        :meth:`__init__` built it: from an empty tree, with no pairs and no contacts.
        """
        tiles = np.asarray(tiles, dtype=np.intp)
        self._batch.catch_up(tiles)
        for tile in tiles.tolist():
            readd_shapes(self.spaces[tile], self.tile_shapes[tile], self._static_shapes)
        self._batch.observe(tiles)

    def set_local_pose(self, bodies: np.ndarray, position: np.ndarray, angle: np.ndarray) -> None:
        """Teleport ``bodies`` to local ``position``/``angle`` at rest; :meth:`write` applies it."""
        self.state[bodies, 0] = angle
        self.state[bodies, 1:3] = position + self.origin
        self.state[bodies, 3:6] = 0.0

    def _configure(self, shape: pymunk.Shape, collision_type: int) -> None:
        shape.friction = self._shape_friction
        shape.elasticity = 0.0
        shape.collision_type = collision_type

    def advance(self, dt: float) -> None:
        """:meth:`write`, one physics step of every arena, :meth:`read`: the per-step round trip."""
        self.write()
        self._batch.step(dt, self.free_motion)
        self._batch.read(self.state)

    def robot_contacts(self) -> np.ndarray:
        """How many contacts each robot began in the last step (a shared zero array if none)."""
        records = self._batch.contacts()
        if records is None:
            return self.no_contacts
        counts = np.zeros(self.num_robots, dtype=np.int64)
        if not kernels.count_first_contacts(
            records, self._robot_ids_sorted, self._robot_order, counts
        ):
            return self.no_contacts
        return counts
