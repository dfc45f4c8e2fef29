"""What the three env faces share beyond their argument checks: the way from their arguments to
a :class:`~vivae_gym.simulation.Simulation`, what they show of it, and when a collision ends an
episode.

:class:`vivae_gym.ViVAEEnv` (one robot), :class:`vivae_gym.ViVAEVectorEnv` (a batch: robots
alone, in teams or all in one arena) and :class:`vivae_gym.parallel.ViVAEParallelEnv` (every
robot of a scenario in one arena) differ in how they hand out robots and episodes, not in how
they are built, so that a robot behaves the same behind each of them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from .checks import check_robots_per_arena, check_start_poses, check_team
from .config import BYTES_PER_SENSOR, ViVAEConfig
from .memory import check_memory
from .robot import RobotSpec
from .scenario import PROCEDURAL, Scenario, load_scenario
from .sensors import SENSOR_LAYOUTS
from .simulation import Simulation
from .world import ARENA_BYTES

#: The options of ``scenario="procedural"`` (generated tracks), not :class:`ViVAEConfig`'s.
TRACK_OPTIONS = ("track_seed", "track_config")


def resolve(
    scenario: str | Path | Scenario, options: dict[str, Any]
) -> tuple[str | Path | Scenario, dict[str, Any]]:
    """The scenario a face drives and the options left for its config.

    ``scenario="procedural"`` takes ``track_seed`` (an integer, default 0, or a list of them)
    and ``track_config`` (a :class:`~vivae_gym.scenario.procedural.TrackConfig` or a mapping of
    its fields): a list of K tracks is their atlas
    (:func:`~vivae_gym.scenario.atlas.procedural_scenario`), its gutters wider than the
    sensors reach, and ``start`` defaults to every start pose in list order, so that an
    episode seeded ``s`` drives track ``track_seed[s % K]``. Any other scenario refuses them.
    """
    tracks = {k: options[k] for k in TRACK_OPTIONS if k in options}
    rest = {k: v for k, v in options.items() if k not in TRACK_OPTIONS}
    if not (isinstance(scenario, str) and scenario == PROCEDURAL):
        if tracks:
            raise TypeError(
                f"{' and '.join(tracks)}: options of scenario='procedural', not of "
                f"scenario={scenario!r:.60}"
            )
        return scenario, rest
    from .scenario.atlas import check_track_seeds, gutter_for, procedural_scenario
    from .scenario.procedural import TrackConfig

    config = ViVAEConfig.from_kwargs(**rest)  # the options checked before any track is drawn
    track_config = tracks.get("track_config")
    if isinstance(track_config, Mapping):
        track_config = TrackConfig.from_dict(track_config)
    seeds = check_track_seeds(tracks.get("track_seed", 0))
    reach = SENSOR_LAYOUTS[config.sensor_layout].planned_reach(config)
    generated = procedural_scenario(seeds, track_config, gutter_for(reach))
    if len(seeds) > 1 and "start" not in rest:
        rest["start"] = tuple(range(len(seeds)))
    return generated, rest


def build(
    scenario: str | Path | Scenario,
    options: dict[str, Any],
    num_envs: int | None = 1,
    *,
    shared_arena: bool = False,
    team_size: int | str = 1,
) -> Simulation:
    """A face's simulation, from its arguments: ``options`` become the config, the scenario is
    loaded under the config's rules, the arenas are checked (robots per arena, a team's start
    poses), then the simulation is built.

    Args:
        scenario: a bundled name, an SVG path or a :class:`Scenario`.
        options: the :class:`ViVAEConfig` options, and ``scenario="procedural"``'s (see
            :func:`resolve`).
        num_envs: robots in the batch; None: every robot of the scenario in one arena (the
            parallel env, whose messages name the scenario).
        shared_arena, team_size: the vector env's (``team_size="all"``: every robot of the
            scenario per arena).
    """
    scenario, options = resolve(scenario, options)
    config = ViVAEConfig.from_kwargs(**options)
    scenario = load_scenario(scenario, config.scenario_rules)
    if num_envs is None:  # the scenario's robots are the one team
        num_envs = team_size = len(scenario.robots)
        if team_size == 0:
            raise ValueError(f"scenario {scenario.name!r} has no robot start pose")
        arena = where = f"scenario {scenario.name!r}"
    else:
        team_size = check_team(team_size, len(scenario.robots))
        arena, where = (
            f"team_size={team_size}",
            f"team_size={team_size} on scenario {scenario.name!r}",
        )
    sensors = SENSOR_LAYOUTS[config.sensor_layout].planned(config)[0]
    check_memory(  # before any sensor is built (the world checks its arenas itself)
        f"{num_envs} robots of {sensors} sensors each ({config.sensor_layout!r} layout)",
        float(num_envs) * sensors * BYTES_PER_SENSOR,
        "use fewer envs or a smaller sensor_grid",
    )
    if shared_arena:
        check_robots_per_arena(num_envs, f"shared_arena=True with num_envs={num_envs}")
    elif team_size > 1:
        check_robots_per_arena(team_size, arena)
        check_start_poses(scenario.robots, RobotSpec().size, team_size, config.start, where)
    return Simulation(scenario, config, num_envs, shared_arena=shared_arena, team_size=team_size)


@dataclass(frozen=True)
class Blueprint:
    """What an env built from some arguments would show of its sizes, known without building
    it (no sensors, no arenas): a trainer checks a 2000 × 2000 sensor grid's memory on this in
    milliseconds, before the env would take seconds and hundreds of MB to build
    (:meth:`vivae_gym.ViVAEEnv.blueprint`). The spaces have the env's shapes (the observation's
    bounds are [0, 1] whatever the layout); ``sensor_polar`` is a read-only view of zeros of the
    cells' shape; ``copy_nbytes`` is a lower bound (an arena without its shapes, the sensors)."""

    observation_space: spaces.Box
    action_space: spaces.Box
    sensor_polar: np.ndarray
    observation_grid: tuple[int, int]
    copy_nbytes: int
    scenario: Scenario

    @property
    def unwrapped(self) -> Blueprint:
        """Itself, as an env's ``unwrapped``, so that what reads an env's traits reads these."""
        return self


def blueprint(scenario: str | Path | Scenario, options: dict[str, Any]) -> Blueprint:
    """The :class:`Blueprint` of a face built from ``scenario`` and ``options`` (checked as
    :func:`build` checks them; the scenario is loaded, nothing else is built)."""
    scenario, options = resolve(scenario, options)
    config = ViVAEConfig.from_kwargs(**options)
    scenario = load_scenario(scenario, config.scenario_rules)
    size, grid, cells = SENSOR_LAYOUTS[config.sensor_layout].planned(config)
    return Blueprint(
        observation_space=spaces.Box(0.0, 1.0, (size,), dtype=np.float32),
        action_space=action_space(),
        sensor_polar=np.broadcast_to(np.zeros(()), (*cells, 2)),
        observation_grid=grid,
        copy_nbytes=ARENA_BYTES + size * BYTES_PER_SENSOR,
        scenario=scenario,
    )


def action_space() -> spaces.Box:
    """One robot's action space: its left and right wheel outputs."""
    return spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)


class Face:
    """What every face shows of its simulation (the three env classes take it in)."""

    simulation: Simulation
    #: image px per world px of ``render()``'s pictures and window (>= 1; set it before the
    #: first render, as ``python -m vivae_gym.play --zoom`` does)
    render_scale: float = 1.0

    @property
    def config(self) -> ViVAEConfig:
        """The options, typed and checked."""
        return self.simulation.config

    @property
    def scenario(self) -> Scenario:
        """The arena every robot drives in."""
        return self.simulation.scenario

    @property
    def sensor_polar(self) -> np.ndarray:
        """Polar position of each observation cell, ``(rows, columns, 2)``: (radius px, angle
        rad)."""
        return self.simulation.sensors.polar

    @property
    def observation_grid(self) -> tuple[int, int]:
        """The flat observation's shape as a grid, row-major (see the env's Observation Space)."""
        return self.simulation.sensors.grid

    @property
    def absent_info(self) -> dict[str, str]:
        """The info keys this env reports on other scenarios but not on this one, each with
        why: a trainer asked to score by one says so (``progress`` needs a centre line)."""
        if self.scenario.centre_lines:
            return {}
        reason = f"scenario {self.scenario.name!r} has no centre line (no road loop to measure"
        return {"progress": reason + " progress along)"}

    @property
    def descriptors(self) -> dict[str, tuple[float, float]]:
        """The behaviour descriptors this env reports in its info, each with its range: the
        final position in the start's tile (px; an atlas's tiles are one size, so positions
        compare across tracks), the share of steps on road and, with a centre line, the
        progress (its range the fitness scale's [-1, 1]: a shortcut on the inside of a bend
        can pass 1, an archive clips)."""
        tiles = self.scenario.tiles or ((0.0, 0.0, self.scenario.width, self.scenario.height),)
        width, height = max(t[2] for t in tiles), max(t[3] for t in tiles)
        declared = {"tile_x": (0.0, width), "tile_y": (0.0, height), "road_share": (0.0, 1.0)}
        if self.scenario.centre_lines:
            declared["progress"] = (-1.0, 1.0)
        return declared

    @property
    def copy_nbytes(self) -> int:
        """Bytes one env copy (robot) holds: what a trainer's memory check counts per copy."""
        return self.simulation.copy_nbytes

    def collided(self, began: np.ndarray, none: np.ndarray) -> np.ndarray:
        """The robots whose episode a collision ends this step, the rule of every face: those
        that began a contact, with ``terminate_on_collision``. ``none`` (all False) is returned
        as it is when no robot's ends."""
        simulation = self.simulation
        if not simulation.config.terminate_on_collision or began is simulation.world.no_contacts:
            return none
        return began > 0
