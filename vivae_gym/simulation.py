"""The batched ViVAE model: N robots stepped, sensed and measured together.

This is the one code path behind both the single env (a batch of one) and the vector env.
Per step and robot, as the original (docs/fidelity.md#order-of-a-step):

1. the control law turns (left, right) into thrust and a turn, using last step's speed;
2. thrust is added along the heading (capped at the top speed), the turn to ω;
3. every dynamic body is damped by the friction under it at the start of the previous step
   (:mod:`vivae_gym.damping`);
4. one pymunk step of 1/60 s; the distance moved goes to the odometer.

Steps 1–3 and the sensing after step 4 run as compiled kernels (:mod:`vivae_gym.kernels`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import kernels
from .config import BYTES_PER_SENSOR, FITNESS_SCALES, ViVAEConfig
from .control import get_control_law
from .damping import velocity_factor
from .lookup import cell_lookup
from .progress import Progress
from .raster import friction_raster
from .rays import RayTargets
from .robot import DT, RobotSpec
from .scenario import SURFACE_FRICTION, Scenario
from .sensors import SENSOR_LAYOUTS, Obstructions, VivaeSensors
from .world import World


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


def fitness_unit(robot: RobotSpec, fitness_scale: str) -> float:
    """The unit of reward and fitness (px per step): a step at top speed, or at cruising speed
    on the surface that ``fitness_scale`` names (:data:`vivae_gym.config.FITNESS_SCALES`)."""
    surface = FITNESS_SCALES[fitness_scale]
    speed = robot.max_speed if surface is None else robot.cruising_speed(SURFACE_FRICTION[surface])
    return speed * DT


def average_speed(odometer: Any, steps: Any, unit: float) -> Any:
    """Average speed as a fraction of ``unit`` (px per step): the paper's fitness,
    ``odometer / (steps · unit)``, with at least one step (0 right after a reset).

    The one formula behind every face's ``info["average_speed"]`` (and ``info["progress"]``,
    the net progress along the road in its place): on the arrays of a batch (the vector env)
    or on one robot's numbers (the single and the PettingZoo env), the same floating-point
    operations in the same order, so the three report the same bits. A full info divides both
    entries by one :func:`unit_distance`, the same operations.
    """
    return odometer / unit_distance(steps, unit)


def unit_distance(steps: Any, unit: float) -> Any:
    """``steps · unit`` (px) with at least one step: what :func:`average_speed` divides by."""
    return np.maximum(steps, 1) * unit


def check_batch(
    scenario: Scenario, config: ViVAEConfig, num_envs: int, shared_arena: bool, team_size: int
) -> None:
    """Refuse a batch the scenario cannot hold: its size, its teams, its start pose."""
    if not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
    check_team_size(team_size, num_envs, scenario, shared_arena)
    start = config.start
    if isinstance(start, tuple):
        if team_size > 1:
            raise ValueError(
                f"start={list(start)!r:.80} (a list of start poses) takes one robot per arena; "
                f"a team of {team_size} takes consecutive poses from one index or 'random'"
            )
        wrong = [i for i in start if i >= len(scenario.robots)]
        if wrong:
            raise ValueError(
                f"start lists pose {wrong[0]} but scenario {scenario.name!r} has "
                f"{len(scenario.robots)} start pose(s) (0..{len(scenario.robots) - 1})"
            )
    elif isinstance(start, int) and start >= len(scenario.robots):
        raise ValueError(
            f"start={start} but scenario {scenario.name!r} has "
            f"{len(scenario.robots)} start pose(s) (0..{len(scenario.robots) - 1})"
        )


def check_team_size(team_size: int, num_envs: int, scenario: Scenario, shared_arena: bool) -> None:
    """Refuse a team size that does not divide the batch or outnumbers the start poses."""
    if not isinstance(team_size, int) or isinstance(team_size, bool) or team_size < 1:
        raise ValueError(f"team_size must be a positive integer, got {team_size!r}")
    if team_size == 1:
        return
    if shared_arena:
        raise ValueError("team_size and shared_arena exclude each other: a team has its own arena")
    if num_envs % team_size:
        raise ValueError(f"num_envs={num_envs} is not a whole number of teams of {team_size}")
    if team_size > len(scenario.robots):
        raise ValueError(
            f"team_size={team_size} but scenario {scenario.name!r} has "
            f"{len(scenario.robots)} start pose(s)"
        )


class Simulation:
    """``num_envs`` robots on one scenario, independent unless ``shared_arena`` or in teams.

    ``team_size=k`` puts the robots into arenas of ``k`` (``num_envs / k`` of them): robot
    ``i`` is member ``i % k`` of arena ``i // k`` and starts at the scenario's start pose
    ``(start + i % k) mod len(scenario.robots)``, so a team of all the scenario's robots drives
    them all, as the original's multi-robot scenarios. Team members collide with and see each
    other; a team resets as one (``mask`` selects whole teams), and the first member's generator
    draws a ``"random"`` start (the team's rotation of the poses) before each member draws its
    noise, so a team given one generator reproduces from that generator's seed alone.
    """

    def __init__(
        self,
        scenario: Scenario,
        config: ViVAEConfig,
        num_envs: int,
        shared_arena: bool = False,
        robot: RobotSpec | None = None,
        team_size: int = 1,
    ) -> None:
        check_batch(scenario, config, num_envs, shared_arena, team_size)
        self.scenario = scenario
        self.config = config
        self.robot = robot or RobotSpec()
        self.num_envs = num_envs
        self.shared_arena = shared_arena
        #: Robots per arena whose start poses are consecutive (1: each robot on its own).
        self.team_size = team_size
        #: The unit of reward and fitness (px per step), see :func:`fitness_unit`.
        self.fitness_unit = fitness_unit(self.robot, config.fitness_scale)
        self.sensors = SENSOR_LAYOUTS[config.sensor_layout].from_options(config)
        self.law = get_control_law(config.control)
        self._law_code = self.law.code  # type: ignore[attr-defined]
        tiles, per_tile = (1, num_envs) if shared_arena else (num_envs // team_size, team_size)
        self.world = World(scenario, tiles, per_tile, self.robot)
        #: Bytes a robot of this batch holds (its arena, shared in a team, and its sensors).
        self.copy_nbytes = int(
            self.world.arena_nbytes * tiles / num_envs + self.sensors.num_probes * BYTES_PER_SENSOR
        )
        self.raster = friction_raster(scenario)

        n, b = num_envs, self.world.num_bodies
        self._bind_views()
        self._robot_angular_factor = self.robot.angular_factor
        self._max_speed = self.robot.max_speed
        # Local positions double-buffered: the previous step's is the (stale) damping position.
        self.position = np.zeros((b, 2))
        self.damping_position = np.zeros((b, 2))
        #: exp(i·angle) of each robot, shared by the thrust and the sensors.
        self.rotation = np.zeros(n, dtype=np.complex128)
        self._pose()
        self.previous_speed = np.zeros(n)
        self.odometer = np.zeros(n)
        # Steps since each robot's reset = the batch's step count minus its count at reset:
        # one Python increment per step instead of an array update.
        self._clock = 0
        self._reset_clock = np.zeros(n, dtype=np.int64)
        self._earliest_reset = 0  # min(_reset_clock)
        self.collisions = np.zeros(n, dtype=np.int64)
        self.memory = np.full((n, self.sensors.num_probes), self.sensors.initial_reading)
        self.start_index = np.zeros(n, dtype=np.int64)
        #: Steps since each robot's reset that ended with its centre on road (``road_share``).
        self.on_road = np.zeros(n, dtype=np.int64)
        # The velocity factor of a robot on road, as the own-cell layer holds it (the same
        # formula on the same numbers: the same bits), what an on-road cell reads.
        self._road_factor = velocity_factor(
            SURFACE_FRICTION["road"], self.robot.base_damping, self.robot.mass
        )
        #: (left, top) px of the tile each robot started in (an atlas's track; else the page).
        self.tile_origin = np.zeros((n, 2))
        self._pose_tiles = np.array(
            [scenario.tile_at(pose.x, pose.y)[:2] for pose in scenario.robots], dtype=np.float64
        ).reshape(-1, 2)
        #: With ``start`` a list: each robot's entry of it at its last reset (-1: none yet).
        self.start_turn = np.full(n, -1, dtype=np.int64)
        self._build_cell_lookup()
        # Each robot's velocity factor at its pose at the start of this step and the last one.
        self._fresh_factor, self._stale_factor = np.ones(n), np.ones(n)

        self.ray_targets = RayTargets(self.world, self.robot)
        #: Each robot's progress along the road's centre line; None: the scenario has none.
        self.progress = Progress(scenario.centre_lines, n) if scenario.centre_lines else None
        #: The keys of :meth:`info`, in order (``progress`` with a centre line).
        self.info_keys = self.INFO_KEYS + (("progress",) if self.progress is not None else ())

    def _bind_views(self) -> None:
        """Name the columns of the world's state ([angle, x, y, vx, vy, ω] per body, world
        coordinates): views, so writing them writes the state."""
        state, n = self.world.state, self.num_envs
        self.angle = state[:, 0]
        self.velocity = state[:, 3:5]
        self.angular_velocity = state[:, 5]
        self._robot_velocity = state[:n, 3:5].view(np.complex128)[:, 0]  # vx + i vy
        self._robot_angle = state[:n, 0]

    #: Attributes rebuilt rather than copied: views of the world's state, the control law (a
    #: closure) and the raster stack (megabytes, a function of the scenario).
    _DERIVED = (
        "angle",
        "velocity",
        "angular_velocity",
        "_robot_velocity",
        "_robot_angle",
        "law",
        "_cells",
        "_movable_layers",
        "_probes",
    )

    def __getstate__(self) -> dict[str, Any]:
        """Everything a copy needs to continue bit for bit: counters, buffers, the world."""
        return {k: v for k, v in self.__dict__.items() if k not in self._DERIVED}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind_views()
        self.law = get_control_law(self.config.control)
        self._build_cell_lookup()

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        rngs: Sequence[np.random.Generator],
        mask: np.ndarray | None = None,
        seeds: Sequence[int | None] | None = None,
    ) -> None:
        """Put the robots selected by ``mask`` (all by default) at a start pose, at rest.

        ``seeds`` (one per robot, None where a reset has no seed) choose the entry of a
        ``start`` list (see :class:`ViVAEConfig`); other starts ignore them.
        """
        n, k = self.num_envs, self.team_size
        mask = np.ones(n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if k > 1 and mask.shape == (n,):
            split = (mask.reshape(-1, k) != mask[::k, None]).any(axis=1)
            if split.any():
                partial = np.flatnonzero(split).tolist()
                raise ValueError(
                    f"a reset must select whole teams of {k} robots; team(s) {partial} are "
                    "selected only in part"
                )
        poses = self.scenario.robots
        config = self.config
        first = 0
        for i in np.flatnonzero(mask):
            rng = rngs[int(i)]
            member = i % k
            if member == 0:  # the team's first start pose (a team of one: the robot's)
                seed = None if seeds is None else seeds[int(i)]
                first = self._first_pose(int(i), rng, seed)
            index = (first + member) % len(poses)
            pose = poses[index]
            x, y, heading = pose.x, pose.y, pose.heading
            if config.start_position_noise > 0:
                dx, dy = rng.uniform(-config.start_position_noise, config.start_position_noise, 2)
                left, top, width, height = self.scenario.tile_at(x, y)  # an atlas: its track's
                x = min(max(x + dx, left), left + width)
                y = min(max(y + dy, top), top + height)
            if config.start_heading_noise > 0:
                heading += rng.uniform(-config.start_heading_noise, config.start_heading_noise)
            self.start_index[i] = index
            self.position[i] = (x, y)
            self.angle[i] = heading  # a view of the world's state, written by set_local_pose
        robots = np.flatnonzero(mask)
        world = self.world
        tiles = self._whole_tiles(mask)
        per_tile = len(world.parts)
        movables = world.num_robots + (tiles[:, None] * per_tile + np.arange(per_tile)).ravel()
        home = world.movable_home[movables - world.num_robots]
        world.set_local_pose(robots, self.position[robots], self.angle[robots])
        world.set_local_pose(movables, home[:, :2], home[:, 2])
        world.write()
        world.settle(np.concatenate([robots, movables]))
        world.renew(tiles)
        self._pose()
        if self.progress is not None:
            self.progress.start(self.position, robots)
        reset_bodies = np.concatenate([robots, movables])
        self.damping_position[reset_bodies] = self.position[reset_bodies]
        self.previous_speed[mask] = 0.0
        self.odometer[mask] = 0.0
        self.on_road[mask] = 0
        self.tile_origin[mask] = self._pose_tiles[self.start_index[mask]]
        self._reset_clock[mask] = self._clock
        self._earliest_reset = int(self._reset_clock.min())
        self.collisions[mask] = 0
        self.memory[mask] = self.sensors.initial_reading
        self._sense(mask)

    def _first_pose(self, robot: int, rng: np.random.Generator, seed: int | None) -> int:
        """The start pose of ``robot``'s team: the configured index, a draw from its generator
        (``"random"``), or the entry of a ``start`` list that its seed (or, without one, the
        turn after its last) picks."""
        start = self.config.start
        if isinstance(start, tuple):
            turn = (self.start_turn[robot] + 1 if seed is None else seed) % len(start)
            self.start_turn[robot] = turn
            return start[turn]
        if isinstance(start, int):
            return start
        return int(rng.integers(len(self.scenario.robots)))  # "random"

    def teleport(self, robot: int, x: float, y: float, angle: float) -> None:
        """Put one robot at a pose, at rest, and read its sensors there (keeps its counters)."""
        n = self.num_envs
        self.world.set_local_pose(np.array([robot]), np.array([[x, y]]), np.array([angle]))
        self.world.write()
        self.world.settle(np.array([robot]))
        self._pose()
        if self.progress is not None:  # a move by hand is not driven
            self.progress.move(self.position, np.array([robot]))
        self.damping_position[robot] = self.position[robot]
        mask = np.zeros(n, dtype=bool)
        mask[robot] = True
        self._sense(mask)

    def _whole_tiles(self, mask: np.ndarray) -> np.ndarray:
        """The arenas a reset puts back whole (their movables home, their physics renewed):
        each selected team's (a robot alone is a team of one), or a shared arena's once all of
        its robots are selected."""
        if self.shared_arena:
            return np.zeros(int(mask.all()), dtype=np.intp)
        return np.flatnonzero(mask[:: self.team_size])

    # ------------------------------------------------------------------ step
    def _build_cell_lookup(self) -> None:
        """The padded raster stack a step reads (:func:`vivae_gym.lookup.cell_lookup`)."""
        world = self.world
        lookup = cell_lookup(self.raster, self.sensors, self.robot, world.parts, world.num_tiles)
        self._cells, self._probes = lookup.cells, lookup.probes
        self._movable_layers = lookup.movable_layers

    def _pose(self) -> None:
        """Local positions and rotations from the physics state (after a teleport)."""
        kernels.pose(self.world.state, self.world.body_origin, self.position, self.rotation)

    def _sense(self, mask: np.ndarray) -> None:
        """Read every robot's probes at its pose; the robots in ``mask`` were just placed, so
        their stale pose (for damping) is their start pose too."""
        own = np.empty(self.num_envs)
        kernels.read_probes(self.position, self.rotation, self._probes, self.memory, own)
        self._fresh_factor[mask] = own[mask]
        self._stale_factor[mask] = own[mask]

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance every robot one step; returns each robot's reward (distance moved over the
        unit of :func:`fitness_unit`) and its new collisions.

        ``actions`` is a float ``(N, 2)`` array (:func:`vivae_gym.env.check_action`), clipped to
        [-1, 1]; a non-finite action is refused with a ValueError before anything moves.
        """
        n = self.num_envs
        world = self.world
        if actions.shape != (n, 2) or actions.dtype.kind != "f":  # the kernel reads unchecked
            raise ValueError(f"actions must be a float array of shape ({n}, 2), got {actions!r}")
        # Damping from the pose at the start of the previous step (phys2d's stale position).
        finite = kernels.drive(
            self._law_code,
            actions,
            self.previous_speed,
            world.state,
            self.rotation,
            self._stale_factor,
            self._max_speed,
            self._robot_angular_factor,
        )
        if not finite:
            raise ValueError(f"action must be finite, got {actions.tolist()!r}")
        stale = self.damping_position
        if n < world.num_bodies:
            factor = self._cells.at(stale[n:, 0], stale[n:, 1], self._movable_layers)
            self.velocity[n:] *= factor[:, None]
            self.angular_velocity[n:] *= world.angular_factor[n:]
        world.advance(DT)
        before = self.position
        self.damping_position = before
        self.position = stale  # reuse the stale buffer
        # This step's fresh factor becomes the next step's stale one.
        self._stale_factor, self._fresh_factor = self._fresh_factor, self._stale_factor
        reward = np.empty(n)
        kernels.after_physics(
            world.state,
            world.body_origin,
            stale,
            before,
            self.rotation,
            self._probes,
            self.memory,
            self._fresh_factor,
            self.odometer,
            self.fitness_unit,
            reward,
        )
        if self.progress is not None:
            self.progress.advance(self.position)
        self.on_road += self._fresh_factor == self._road_factor  # the cell under the centre
        self._clock += 1
        began = world.robot_contacts()
        if began is not world.no_contacts:
            self.collisions += began
        return reward, began

    # ------------------------------------------------------------------ sensing
    def observe(self) -> np.ndarray:
        """Observations of every robot at its current pose (probes were read by the step)."""
        if not self.sensors.has_rays:  # the grid reads only the probes' memory
            return self.sensors.observation(self.memory, self.position, self.angle)
        n = self.num_envs
        return self.sensors.observation(
            self.memory, self.position[:n], self.angle[:n], self.obstructions()
        )

    def obstructions(self) -> Obstructions:
        """What each robot's rays can hit right now: its tile's movables and other robots."""
        return self.ray_targets.at(self.position, self.angle)

    @property
    def steps(self) -> np.ndarray:
        """Steps each robot has taken since its reset (N,)."""
        return self._clock - self._reset_clock

    def reached(self, steps: int, none: np.ndarray | None = None) -> np.ndarray:
        """``self.steps >= steps``, as one comparison of the robots' reset clocks; ``none`` (an
        all-False array) is returned as is when no robot has, a test of one Python int."""
        if none is not None and self._clock - steps < self._earliest_reset:
            return none
        return self._reset_clock <= self._clock - steps

    def average_speed(self) -> np.ndarray:
        """Each robot's average speed so far (:func:`average_speed`), the paper's fitness."""
        return average_speed(self.odometer, self.steps, self.fitness_unit)

    def average_progress(self) -> np.ndarray:
        """Each robot's net progress along its centre line so far over ``steps · unit``, by
        the formula of :func:`average_speed` (needs a centre line)."""
        assert self.progress is not None, "info_keys holds progress only with a centre line"
        return average_speed(self.progress.total, self.steps, self.fitness_unit)

    def road_share(self) -> np.ndarray:
        """Each robot's share of its steps since its reset that ended with its centre on road
        (0.0 right after a reset): a behaviour descriptor."""
        return self.on_road / np.maximum(self.steps, 1)

    #: The keys of :meth:`info` every scenario has, in order (:attr:`info_keys`: this one's).
    INFO_KEYS = (
        "x",
        "y",
        "heading",
        "speed",
        "odometer",
        "average_speed",
        "collisions",
        "start_index",
        "tile_x",
        "tile_y",
        "road_share",
    )

    def info(self, keys: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """Per-robot arrays: pose, speed, odometer, average speed, collisions, start index, the
        position in the start's tile, the share of steps on road, and progress with a centre
        line.

        ``keys`` (a subset of :attr:`info_keys`) computes only those entries, with the same
        arithmetic: the lean per-step path of an evaluator that reads one fitness key.
        """
        if keys is not None:
            return {key: self._info_entry(key) for key in keys}
        n = self.num_envs
        x, y = self.position[:n].T.copy()  # one copy for both columns
        odometer = self.odometer.copy()
        distance = unit_distance(self.steps, self.fitness_unit)  # average_speed's, once for both
        info = {
            "x": x,
            "y": y,
            "heading": np.remainder(self._robot_angle + math.pi, 2 * math.pi) - math.pi,
            "speed": np.abs(self._robot_velocity),
            "odometer": odometer,
            "average_speed": self.odometer / distance,
            "collisions": self.collisions.copy(),
            "start_index": self.start_index.copy(),
            "tile_x": x - self.tile_origin[:, 0],
            "tile_y": y - self.tile_origin[:, 1],
            "road_share": self.road_share(),
        }
        if self.progress is not None:
            info["progress"] = self.progress.total / distance
        return info

    def _info_entry(self, key: str) -> np.ndarray:
        """One entry of :meth:`info`, computed as :meth:`info` computes it."""
        if key == "average_speed":
            return self.average_speed()
        if key == "progress":
            return self.average_progress()
        if key == "road_share":
            return self.road_share()
        if key in ("tile_x", "tile_y"):
            axis = int(key == "tile_y")
            return self.position[: self.num_envs, axis] - self.tile_origin[:, axis]
        return self.info()[key]

    def info_of(self, index: int) -> dict[str, float | int]:
        """:meth:`info` of one robot as Python numbers (the single env's per-step info)."""
        x, y = self.position[index].tolist()
        angle, _, _, vx, vy, _ = self.world.state[index].tolist()
        odometer = float(self.odometer[index])  # float()/int() beat .item() on one element
        steps = self._clock - int(self._reset_clock[index])
        distance = float(unit_distance(steps, self.fitness_unit))  # average_speed's divisor
        info: dict[str, float | int] = {
            "x": x,
            "y": y,
            "heading": (angle + math.pi) % (2 * math.pi) - math.pi,
            "speed": math.hypot(vx, vy),
            "odometer": odometer,
            "average_speed": odometer / distance,
            "collisions": int(self.collisions[index]),
            "start_index": int(self.start_index[index]),
            "tile_x": x - float(self.tile_origin[index, 0]),
            "tile_y": y - float(self.tile_origin[index, 1]),
            "road_share": int(self.on_road[index]) / max(steps, 1),
        }
        if self.progress is not None:
            info["progress"] = float(self.progress.total[index]) / distance
        return info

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
        rays = np.zeros((0, 2, 2))
        ray_readings = np.zeros(0)
        if self.sensors.has_rays:
            assert isinstance(self.sensors, VivaeSensors), "the only layout with rays"
            start, ray = self.sensors.ray_segments(position, angle)
            rays = np.stack((start[0], start[0] + ray[0]), axis=1)
            ray_readings = self.sensors.ranges(
                self.position[:n], self.angle[:n], self.obstructions()
            )[index]
        per_tile = len(world.parts)
        movables: list[np.ndarray] = []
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
            probes=np.stack((probes.real, probes.imag), axis=-1),
            readings=self.memory[index].copy(),
            rays=rays,
            ray_readings=ray_readings,
            movables=tuple(movables),
            pucks=np.array(pucks).reshape(-1, 3),
            speed=float(np.hypot(*self.velocity[index])),
            average_speed=float(self.average_speed()[index]),
            steps=int(self.steps[index]),
        )
