"""The physical world: copies ("tiles") of a scenario's solid parts in one pymunk space.

Each independent env of a batch lives in its own tile, so robots of different envs never touch
and every env has its own movable obstacles and pucks, while one ``space.step`` advances them all.
State goes in and out through ``pymunk.batch`` as numpy arrays in *local* (scenario) coordinates.

Where a tile sits is a function of the episode's seed (slot ``seed mod SLOTS``), not of the
env's position in the batch: chipmunk's contact arithmetic works in absolute coordinates and
rounds differently at different offsets, so an episode is reproducible bit for bit only in the
same place. A robot seeded ``s`` therefore drives in the same slot whether it is a single env,
robot 17 of a vector env, or robot 3 of a process worker's chunk. All slots lie in
[2**20, 2**21), where doubles are evenly spaced, which keeps free motion exact in every slot.
Slots get their walls and fixed obstacles when first used.
"""

from __future__ import annotations

import functools
import math
import pickle
from dataclasses import dataclass

import numpy as np
import pymunk
import pymunk.autogeometry
import pymunk.batch as pb

from . import kernels
from .robot import RobotSpec
from .scenario import Scenario

_BASE = float(2**20)
_MARGIN = 100  # px of empty space around a tile, beyond its 50 px walls
#: Number of tile slots seeds map onto (fewer for very large arenas, see ``slot_capacity``).
SLOTS = 4096
#: Odd multiplier that scatters consecutive seeds over the slots (a bijection mod a power of 2).
#: Chipmunk's bounding-box tree degenerates when its leaves arrive sorted along a line: spread
#: out, a step of 1000 robots costs 0.13 ms instead of 1.2 ms.
_SCATTER = 2654435761
WALL_THICKNESS = 50.0

ROBOT, STATIC, MOVABLE = 1, 2, 3  # pymunk collision types

#: Movable obstacle constants of the original (SEMANTICS.md §2.5).
OBSTACLE_MASS, OBSTACLE_BASE_DAMPING, OBSTACLE_ROTATIONAL_DAMPING = 300.0, 4.5, 4500.0
PUCK_MASS, PUCK_BASE_DAMPING, PUCK_ROTATIONAL_DAMPING = 100.0, 0.3, 300.0
#: Chipmunk multiplies the two shapes' coefficients, phys2d took their geometric mean.
_STATE_FIELDS = (
    pb.BodyFields.ANGLE
    | pb.BodyFields.POSITION
    | pb.BodyFields.VELOCITY
    | pb.BodyFields.ANGULAR_VELOCITY
)
_CONTACT_FIELDS = (
    pb.ArbiterFields.BODY_A_ID | pb.ArbiterFields.BODY_B_ID | pb.ArbiterFields.IS_FIRST_CONTACT
)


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
        factor = min(max(1.0 - OBSTACLE_ROTATIONAL_DAMPING / moment, 0.0), 1.0)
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
                angular_factor=1.0 - PUCK_ROTATIONAL_DAMPING / moment,
            )
        )
    return parts


def _slot_grid(width: float, height: float) -> tuple[int, int, int, int]:
    """Slot pitch (px) and how many slots fit per row and column inside [2**20, 2**21)."""
    pitch_x = math.ceil(width) + 2 * _MARGIN
    pitch_y = math.ceil(height) + 2 * _MARGIN
    columns = int((_BASE - 2 * _MARGIN) // pitch_x)
    rows = int((_BASE - 2 * _MARGIN) // pitch_y)
    return pitch_x, pitch_y, columns, rows


def slot_capacity(width: float, height: float) -> int:
    """How many slots an arena of this size has: :data:`SLOTS`, or a smaller power of 2 if huge."""
    _, _, columns, rows = _slot_grid(width, height)
    return min(SLOTS, 1 << ((columns * rows).bit_length() - 1))


def slot_origins(slots: np.ndarray, width: float, height: float) -> np.ndarray:
    """World coordinates (k, 2) of the top-left page corner of each slot; all in one binade."""
    pitch_x, pitch_y, columns, _ = _slot_grid(width, height)
    k = np.asarray(slots, dtype=np.int64)
    return np.stack(
        (_BASE + _MARGIN + (k % columns) * pitch_x, _BASE + _MARGIN + (k // columns) * pitch_y),
        axis=1,
    ).astype(float)


def wall_rings(width: float, height: float) -> list[np.ndarray]:
    """The four 50 px walls just outside the page; their inner faces lie on its edges."""
    t = WALL_THICKNESS
    boxes = [(0, -t, width, t), (0, height, width, t), (width, 0, t, height), (-t, 0, t, height)]
    return [
        np.array([(x, y), (x + w, y), (x + w, y + h), (x, y + h)], float) for x, y, w, h in boxes
    ]


class World:
    """``num_tiles`` copies of a scenario with ``robots_per_tile`` robots each, in one space.

    Dynamic bodies are indexed robots first (tile-major), then movables (tile-major); all
    arrays this class returns or takes follow that order and local coordinates.
    """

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
        self.slots = slot_capacity(scenario.width, scenario.height)
        if num_tiles > self.slots:
            raise ValueError(
                f"{num_tiles} independent arenas of {scenario.width:g}×{scenario.height:g} px do "
                f"not fit in one physics space (at most {self.slots})"
            )
        #: The slot each tile occupies; tile i starts where seed i would put it.
        self.slot_of_tile = np.array([self.slot_for(i) for i in range(num_tiles)], dtype=np.int64)
        self.origins = slot_origins(self.slot_of_tile, scenario.width, scenario.height)

        space = pymunk.Space()
        space.iterations = 10
        space.gravity = (0.0, 0.0)
        space.damping = 1.0  # damping is applied by hand, per body, from the friction raster
        # phys2d's contact constants: 0.01 px allowed overlap, 80 % of it corrected per step.
        space.collision_slop = 0.01
        space.collision_bias = (1.0 - 0.8) ** 60
        self.space = space
        self._shape_friction = math.sqrt(robot.friction)
        static_rings = wall_rings(scenario.width, scenario.height)
        static_rings += [r for o in scenario.obstacles if not o.movable for r in o.rings]
        self._static_pieces = [p for ring in static_rings for p in convex_pieces(ring)]
        self._built: set[int] = set()

        bodies: list[pymunk.Body] = []
        for origin in self.origins:
            for _ in range(robots_per_tile):
                body = pymunk.Body(robot.mass, robot.moment)
                body.position = tuple(origin)
                shape = pymunk.Poly.create_box(body, (robot.size, robot.size))
                self._configure(shape, ROBOT)
                space.add(body, shape)
                bodies.append(body)
        for slot in self.slot_of_tile:
            self._build_slot(int(slot))
        for origin in self.origins:
            for part in self.parts:
                body = pymunk.Body(part.mass, part.moment)
                body.position = tuple(np.asarray(part.center) + origin)
                if part.rings:
                    shapes = [
                        pymunk.Poly(body, [tuple(v) for v in piece])
                        for ring in part.rings
                        for piece in convex_pieces(ring)
                    ]
                else:
                    shapes = [pymunk.Circle(body, math.floor(part.radius))]
                for shape in shapes:
                    self._configure(shape, MOVABLE)
                space.add(body, *shapes)
                bodies.append(body)
        self.bodies = bodies

        self.mass = np.array([b.mass for b in bodies])
        self.angular_factor = np.array(
            [robot.angular_factor] * self.num_robots
            + [p.angular_factor for _ in range(num_tiles) for p in self.parts]
        )
        tile_of_robot = np.repeat(np.arange(num_tiles), robots_per_tile)
        tile_of_movable = np.repeat(np.arange(num_tiles), len(self.parts))
        self.tile_of_body = np.concatenate([tile_of_robot, tile_of_movable])
        self.body_origin = self.origins[self.tile_of_body]
        self.movable_home = np.array(
            [(*p.center, 0.0) for _ in range(num_tiles) for p in self.parts], float
        ).reshape(-1, 3)

        #: Returned by :meth:`robot_contacts` while nothing touches (never mutate it).
        self.no_contacts = np.zeros(self.num_robots, dtype=np.int64)
        self._bind_batch()
        self.read()

    def _bind_batch(self, keep: bool = False) -> None:
        """Where each body sits in pymunk's batch order, the state records and their views, and
        the batch calls: everything derived from the space (rebuilt when a copy is made).
        ``keep``: reuse the records and state arrays."""
        space, bodies = self.space, self.bodies
        # pymunk.batch walks bodies in its own order (dynamic ones, then the static body):
        # find where each of ours sits in it.
        buffer = pb.Buffer()
        pb.get_space_bodies(space, pb.BodyFields.BODY_ID, buffer)
        native_ids = np.frombuffer(buffer.int_buf(), dtype=np.uintp).copy()
        position_of = {int(i): k for k, i in enumerate(native_ids)}
        self._native = np.array([position_of[b.id] for b in bodies], dtype=np.intp)
        self._identity = bool(np.array_equal(self._native, np.arange(len(bodies))))
        self._robot_ids = np.array([b.id for b in bodies[: self.num_robots]], dtype=np.uintp)
        self._robot_order = np.argsort(self._robot_ids)
        self._robot_ids_sorted = self._robot_ids[self._robot_order]

        # One record per body in native order, [angle, x, y, vx, vy, ω] in world coordinates;
        # the static body's record stays at the origin. ``state`` is the dynamic bodies' rows
        # in our order: a view of the records when the orders agree, so writing costs no copy.
        # A world moving onto a rebuilt space keeps its arrays (the simulation views them).
        shape = (len(native_ids), 6)
        if not keep:
            self._records = np.zeros(shape)
            self.state = (
                self._records[: self.num_bodies]
                if self._identity
                else np.zeros((self.num_bodies, 6))
            )
        elif self._records.shape != shape or (self.state.base is self._records) != self._identity:
            raise RuntimeError("a rebuilt pymunk space orders its bodies differently")
        self._batch = _Batch(space, self._records)
        self._read_from = self._read_rows = None

    # ------------------------------------------------------------------ copies
    def __getstate__(self) -> dict:
        """The world without its batch buffers (C structs) and the views into them.

        pymunk copies a space's bodies, shapes and cached contacts, but not the
        contact-correction ("bias") velocities a step leaves on bodies in contact, which the
        next step spends (see :meth:`settle`), nor the numbering of polygon vertices that
        contacts are matched by; both ride along here. Nor can it copy what chipmunk's spatial
        index remembers (each touching pair's closest features last step): a copy taken
        mid-contact would drift from its original by rounding. So the original moves onto a
        rebuilt space too, one that its copies rebuild identically: from here on they step the
        same way, bit for bit (and may differ in the last bits from an env never copied).
        """
        snapshot = pickle.dumps((self.space, self.bodies), pickle.HIGHEST_PROTOCOL)
        physics = self._physics()
        self._restore(pickle.loads(snapshot), *physics, keep=True)
        state = self.__dict__.copy()
        for name in ("space", "bodies", "_batch", "_read_from", "_read_rows", "_records", "state"):
            del state[name]
        state["snapshot"], state["physics"] = snapshot, physics  # a copy rebuilds from these
        return state

    def __setstate__(self, state: dict) -> None:
        snapshot, physics = state.pop("snapshot"), state.pop("physics")
        self.__dict__.update(state)
        self._restore(pickle.loads(snapshot), *physics)

    def _physics(self) -> tuple[np.ndarray, np.ndarray, list]:
        """The state rows, bias velocities and polygon outlines: what a rebuilt space needs put
        back (pymunk rebuilds a polygon from the convex hull of its vertices, which may start at
        another vertex and so number the contacts differently, losing their cached impulses)."""
        outlines = [
            np.array(shape.get_vertices()) if isinstance(shape, pymunk.Poly) else None
            for shape in self.space.shapes
        ]
        return self.state.copy(), bias_velocities(self.bodies), outlines

    def _restore(
        self,
        space_and_bodies: tuple[pymunk.Space, list],
        state: np.ndarray,
        bias: np.ndarray,
        outlines: list,
        keep: bool = False,
    ) -> None:
        """Take ``space_and_bodies`` (a copy of this world's) with the state, bias velocities
        and outlines of :meth:`_physics`; the state is what the next step writes into pymunk."""
        self.space, self.bodies = space_and_bodies
        self._bind_batch(keep)
        np.copyto(self.state, state)
        set_bias_velocities(self.bodies, bias)
        for shape, outline in zip(self.space.shapes, outlines, strict=True):
            if outline is not None:
                shape.unsafe_set_vertices(outline.tolist())  # as they were, not re-hulled

    def read(self) -> None:
        """Refresh :attr:`state` from pymunk."""
        records = self._batch.get()
        if self._identity:
            if records is not self._read_from:  # a new view of pymunk's array: slice it once
                self._read_from, self._read_rows = records, records[: self.num_bodies]
            np.copyto(self.state, self._read_rows)
        else:
            np.take(records, self._native, axis=0, out=self.state)

    def write(self) -> None:
        """Push :attr:`state` (poses and velocities) into pymunk."""
        if not self._identity:
            self._records[self._native] = self.state
        self._batch.set()

    def settle(self, bodies: np.ndarray) -> None:
        """Forget the contact-correction velocity of teleported ``bodies``.

        Chipmunk carries each body's position-correction ("bias") velocity from one step's
        solver into the next step's position update; a body put back at its start must not
        inherit its last contact's push. A position update over dt = 0 moves nothing and clears it.
        """
        for index in np.asarray(bodies, dtype=np.intp):
            pymunk.Body.update_position(self.bodies[index], 0.0)

    def set_local_pose(self, bodies: np.ndarray, position: np.ndarray, angle: np.ndarray) -> None:
        """Teleport ``bodies`` to local ``position``/``angle`` at rest; :meth:`write` applies it."""
        self.state[bodies, 0] = angle
        self.state[bodies, 1:3] = position + self.body_origin[bodies]
        self.state[bodies, 3:6] = 0.0

    def slot_for(self, seed: int) -> int:
        """The slot an episode with this seed runs in."""
        return (int(seed) % self.slots) * _SCATTER % self.slots

    def _build_slot(self, slot: int) -> None:
        """Give a slot its walls and fixed obstacles (once)."""
        if slot in self._built:
            return
        origin = slot_origins(np.array([slot]), self.scenario.width, self.scenario.height)[0]
        shapes = []
        for piece in self._static_pieces:
            shape = pymunk.Poly(self.space.static_body, [tuple(v) for v in piece + origin])
            self._configure(shape, STATIC)
            shapes.append(shape)
        self.space.add(*shapes)
        self._built.add(slot)

    def move_tiles(self, tiles: np.ndarray, slots: np.ndarray) -> None:
        """Move tiles (their robots and movables) to other slots; teleport them afterwards."""
        for tile, slot in zip(tiles, slots, strict=True):
            self._build_slot(int(slot))
            self.slot_of_tile[tile] = slot
        self.origins = slot_origins(self.slot_of_tile, self.scenario.width, self.scenario.height)
        self.body_origin = self.origins[self.tile_of_body]

    def _configure(self, shape: pymunk.Shape, collision_type: int) -> None:
        shape.friction = self._shape_friction
        shape.elasticity = 0.0
        shape.collision_type = collision_type

    def advance(self, dt: float) -> None:
        """:meth:`write`, one physics step, :meth:`read`: the per-step round trip."""
        self.write()
        self._batch.step(dt)
        self.read()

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


#: Where chipmunk's ``cpBody`` keeps v_bias (x, y) and w_bias, in doubles from its start; pymunk
#: exposes neither. Checked against the fields pymunk does expose (:func:`_body_layout_ok`).
_BIAS_SLOT = 24
#: Doubles of ``cpBody`` before v_bias: two function pointers, m, m_inv, i, i_inv, cog (2),
#: p (2), v (2), f (2), a, w, t, the transform (6) and the user data pointer.
_LAYOUT = {"p": 8, "v": 10, "a": 14, "w": 15, "transform": 17}


def _body_doubles(body: pymunk.Body):
    return pb.ffi.cast("double *", body._body)


@functools.cache
def _body_layout_ok() -> bool:
    """Whether ``cpBody`` is laid out as :data:`_LAYOUT` says (this pymunk's chipmunk)."""
    probe = pymunk.Body(2.0, 3.0)
    probe.position, probe.velocity = (11.5, -12.25), (1.5, -2.5)
    probe.angle, probe.angular_velocity = 0.75, 0.125
    d = _body_doubles(probe)
    c, s = math.cos(0.75), math.sin(0.75)
    expected = {
        "p": (11.5, -12.25),
        "v": (1.5, -2.5),
        "a": (0.75,),
        "w": (0.125,),
        "transform": (c, s, -s, c, 11.5, -12.25),
    }
    for field, values in expected.items():
        start = _LAYOUT[field]
        if any(abs(d[start + k] - v) > 1e-12 for k, v in enumerate(values)):
            return False
    return d[4] == 3.0 and all(d[_BIAS_SLOT + k] == 0.0 for k in range(3))


def _check_layout() -> None:
    if not _body_layout_ok():  # pragma: no cover - a pymunk whose cpBody differs from 7.x's
        raise RuntimeError(
            f"pymunk {pymunk.version}: cannot read chipmunk's bias velocities, so a ViVAE world "
            "cannot be copied exactly"
        )


def bias_velocities(bodies: list[pymunk.Body]) -> np.ndarray:
    """(B, 3) contact-correction velocities [vx, vy, ω] each body carries into its next step."""
    _check_layout()
    out = np.empty((len(bodies), 3))
    for row, body in zip(out, bodies, strict=True):
        d = _body_doubles(body)
        row[:] = d[_BIAS_SLOT], d[_BIAS_SLOT + 1], d[_BIAS_SLOT + 2]
    return out


def set_bias_velocities(bodies: list[pymunk.Body], bias: np.ndarray) -> None:
    """Give ``bodies`` the bias velocities :func:`bias_velocities` read."""
    _check_layout()
    for body, (vx, vy, w) in zip(bodies, bias.tolist(), strict=True):
        d = _body_doubles(body)
        d[_BIAS_SLOT], d[_BIAS_SLOT + 1], d[_BIAS_SLOT + 2] = vx, vy, w


class _Batch:
    """``pymunk.batch`` calls with their C arguments prepared once.

    The public functions rebuild a ``pmBatchedData`` struct and wrap the result in a new buffer on
    every call, several µs each, which dominates a single robot's step. Here the structs are made
    once and the output array is viewed once (re-viewed if pymunk ever reallocates it). Falls back
    to the public functions if pymunk's internals differ from what this expects.
    """

    def __init__(self, space: pymunk.Space, records: np.ndarray) -> None:
        self.space = space
        self.records = records
        self._get_buffer = pb.Buffer()
        self._set_buffer = pb.Buffer()
        self._set_buffer.set_float_buf(records)
        self._contact_buffer = pb.Buffer()
        self._contact_view: np.ndarray | None = None
        self._contact_capacity = -1
        self._view = None
        self._view_capacity = -1
        try:
            ffi, lib = pb.ffi, pb.lib
            self._space_ptr = space._space
            self._get_data = self._prepare(self._get_buffer, _STATE_FIELDS)
            self._set_data = self._prepare(self._set_buffer, _STATE_FIELDS)
            self._contact_data = self._prepare(self._contact_buffer, _CONTACT_FIELDS)
            self._get_fn = ffi.addressof(lib, "pmSpaceBodyGetIteratorFuncBatched")
            self._set_fn = ffi.addressof(lib, "pmSpaceBodySetIteratorFuncBatched")
            self._contact_fn = ffi.addressof(lib, "pmSpaceArbiterIteratorFuncBatched")
            self._each_body = lib.cpSpaceEachBody
            self._space_step = lib.cpSpaceStep
            self._each_arbiter = lib.cpSpaceEachCachedArbiter
            self.fast = True
        except Exception:  # pragma: no cover - a pymunk without these internals
            self.fast = False

    @staticmethod
    def _prepare(buffer: pb.Buffer, fields) -> object:
        data = pb.ffi.new("pmBatchedData *")
        data.fields = fields.value
        data.floatArray = buffer._float_arr
        data.intArray = buffer._int_arr
        return data

    def get(self) -> np.ndarray:
        """All bodies' records (native order) as a (num_records, 6) array view."""
        buffer = self._get_buffer
        if not self.fast:
            buffer.clear()
            pb.get_space_bodies(self.space, _STATE_FIELDS, buffer)
            return np.frombuffer(buffer.float_buf(), dtype=np.float64).reshape(-1, 6)
        array = buffer._float_arr
        array.num = 0
        self._each_body(self._space_ptr, self._get_fn, self._get_data)
        if array.max != self._view_capacity:  # pymunk grew (reallocated) its array: re-view it
            view = np.frombuffer(pb.ffi.buffer(array.arr, 8 * array.num), dtype=np.float64)
            self._view = view.reshape(-1, 6)
            self._view_capacity = array.max
        return self._view

    def step(self, dt: float) -> None:
        """``space.step`` without pymunk's Python bookkeeping for callbacks and deferred adds,
        neither of which this world uses."""
        if self.fast:
            self._space_step(self._space_ptr, dt)
        else:
            self.space.step(dt)

    def set(self) -> None:
        """Apply :attr:`records` to all bodies."""
        if not self.fast:
            pb.set_space_bodies(self.space, _STATE_FIELDS, self._set_buffer)
            return
        array = self._set_buffer._float_arr
        array.num = 0
        self._each_body(self._space_ptr, self._set_fn, self._set_data)
        array.num = array.max

    def contacts(self) -> np.ndarray | None:
        """(M, 3) records [body a id, body b id, first contact] of touching pairs, or None."""
        buffer = self._contact_buffer
        if not self.fast:
            buffer.clear()
            pb.get_space_arbiters(self.space, _CONTACT_FIELDS, buffer)
            ints = np.frombuffer(buffer.int_buf(), dtype=np.uintp)
            return ints.reshape(-1, 3) if ints.size else None
        array = buffer._int_arr
        array.num = 0
        self._each_arbiter(self._space_ptr, self._contact_fn, self._contact_data)
        num = array.num
        if num == 0:
            return None
        if array.max != self._contact_capacity:  # (re)allocated: view its whole capacity once
            view = np.frombuffer(pb.ffi.buffer(array.arr, 8 * array.max), dtype=np.uintp)
            self._contact_view = view[: array.max // 3 * 3].reshape(-1, 3)
            self._contact_capacity = array.max
        return self._contact_view[: num // 3]
