"""The env's options as one typed, frozen, validated config."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .control import CONTROL_LAWS
from .scenario import check_rules
from .sensors import SENSOR_LAYOUTS

#: bytes each sensor of the grid layout takes per env copy: its polar position and probe points
#: (float64 pairs), the raster lookup's indices, its reading, memory and observation entry
BYTES_PER_SENSOR = 128
#: the most memory a sensor grid may take per env copy (8 388 608 sensors): far beyond any
#: useful grid (the paper's is 3 × 5), small enough that refusing never needs to allocate
MAX_SENSOR_BYTES = 2**30

#: the most entries ``start`` may list: a scenario holds at most 10 000 shapes, so 10 000 poses
MAX_START_POSES = 10_000

#: fitness scale → the surface whose cruising speed is 1.0 (None: the robot's top speed)
FITNESS_SCALES: dict[str, str | None] = {"top_speed": None, "road_speed": "road"}


@dataclass(frozen=True)
class ViVAEConfig:
    """What a researcher varies about a ViVAE task (all distances in px, angles in rad).

    Attributes:
        sensor_layout: ``"grid"`` (the paper's polar grid) or ``"vivae"`` (the original's rays
            and friction probes).
        sensor_grid: ``(distances, angles)`` of the polar grid.
        sensor_radii: radii of the grid's nearest and farthest rings.
        rays: number of rays (and of friction probes) of the ``vivae`` layout.
        ray_length: reach of the ``vivae`` distance rays.
        friction_distance: distance of the ``vivae`` friction probes' near edge (centre +2.5).
        control: control law name (see ``vivae_gym.control.CONTROL_LAWS``).
        start: index of the scenario's start pose to use, ``"random"`` (drawn per reset), or
            a sequence of indices, one taken per reset by the reset's seed: a reset with seed
            ``s`` starts from ``start[s % len(start)]`` and each later reset without a seed
            from the next entry (cyclically), so that episodes seeded ``s, s + 1, ...`` (a
            trainer's episodes of one individual, or a vector env's robots) start from the
            poses in turn, whatever batch they are run in. One robot per arena only.
        start_position_noise: start position jitter, uniform in ±this along x and y.
        start_heading_noise: start heading jitter, uniform in ±this.
        terminate_on_collision: end the episode (``terminated``) when the robot hits anything.
        fitness_scale: the unit of reward and ``average_speed``: ``"top_speed"`` (a fraction of
            the robot's top speed, 50 px/s) or ``"road_speed"`` (a fraction of its cruising
            speed on road, 48 px/s, so that 1.0 is driving flat out on road all the way; the
            scale the authors' later code treats as solved). See :data:`FITNESS_SCALES`.
        scenario_rules: how a scenario file is read: ``"ours"`` or ``"original"``, the Java
            loader's rules (see :func:`vivae_gym.load_scenario`).
    """

    sensor_layout: str = "grid"
    sensor_grid: tuple[int, int] = (3, 5)
    sensor_radii: tuple[float, float] = (15.0, 45.0)
    rays: int = 5
    ray_length: float = 50.0
    friction_distance: float = 25.0
    control: str = "vivae"
    start: int | str | tuple[int, ...] = 0
    start_position_noise: float = 0.0
    start_heading_noise: float = 0.0
    terminate_on_collision: bool = False
    fitness_scale: str = "top_speed"
    scenario_rules: str = "ours"

    def __post_init__(self) -> None:
        """Check every option: a TypeError for a value of the wrong type (``"3"``, None, a bool
        for a number), a ValueError for one of the right type out of range; numpy integers and
        floats count as Python's."""
        for name, allowed in (
            ("sensor_layout", list(SENSOR_LAYOUTS)),
            ("fitness_scale", list(FITNESS_SCALES)),
        ):
            value = getattr(self, name)
            _check_choice(value, name, allowed, f"{name} must be one of {allowed}, got {value!r}")
        check_rules(self.scenario_rules)
        grid = _pair(self.sensor_grid, "sensor_grid", "two positive integers (distances, angles)")
        if not all(_is_integer(n) for n in grid):
            raise TypeError(f"sensor_grid must be two positive integers, got {grid!r}")
        if min(grid) < 1:
            raise ValueError(f"sensor_grid must be two positive integers, got {grid!r}")
        object.__setattr__(self, "sensor_grid", (int(grid[0]), int(grid[1])))
        check_sensor_count(self.sensor_grid)
        radii = _pair(self.sensor_radii, "sensor_radii", "two radii 0 <= near <= far in px")
        if not all(_is_number(r) for r in radii):
            raise TypeError(f"sensor_radii must be two numbers of px, got {radii!r}")
        if not all(math.isfinite(r) and r >= 0 for r in radii) or radii[0] > radii[1]:
            raise ValueError(
                f"sensor_radii must be two finite radii 0 <= near <= far in px, got {radii!r}"
            )
        object.__setattr__(self, "sensor_radii", (float(radii[0]), float(radii[1])))
        if not _is_integer(self.rays):
            raise TypeError(f"rays must be a positive integer, got {self.rays!r}")
        if self.rays < 1:
            raise ValueError(f"rays must be a positive integer, got {self.rays!r}")
        object.__setattr__(self, "rays", int(self.rays))
        for name, low in (
            ("ray_length", 0.0),
            ("friction_distance", 0.0),
            ("start_position_noise", None),
            ("start_heading_noise", None),
        ):
            _check_number(self, name, low)
        _check_choice(
            self.control,
            "control",
            sorted(CONTROL_LAWS),
            f"control: unknown control law {self.control!r}; choose one of {sorted(CONTROL_LAWS)}",
        )
        object.__setattr__(self, "start", _check_start(self.start))
        if not isinstance(self.terminate_on_collision, (bool, np.bool_)):
            raise TypeError(
                f"terminate_on_collision must be True or False, got {self.terminate_on_collision!r}"
            )
        object.__setattr__(self, "terminate_on_collision", bool(self.terminate_on_collision))

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> ViVAEConfig:
        """Build from keyword arguments, naming any unknown key and the allowed ones."""
        allowed = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(kwargs) - set(allowed))
        if unknown:
            raise TypeError(
                f"unknown ViVAE option(s) {unknown}; "
                f"allowed: {allowed + ['scenario', 'render_mode', 'track_seed', 'track_config']}"
            )
        return cls(**kwargs)

    def to_dict(self) -> dict[str, Any]:
        """The options as plain data (JSON-able), e.g. for a run's config file."""
        return dataclasses.asdict(self)


def _is_integer(value: Any) -> bool:
    """An ``int`` or numpy integer, not a bool."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _is_number(value: Any) -> bool:
    """A real number (``int``, ``float`` or numpy's), not a bool."""
    return _is_integer(value) or isinstance(value, (float, np.floating))


def _is_index(value: Any) -> bool:
    return _is_integer(value) and value >= 0


def _pair(value: Any, name: str, what: str) -> tuple[Any, Any]:
    """``value`` as a pair if it is a tuple, list or 1-D array; TypeError if it is none, a
    ValueError if it holds another number of entries."""
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = tuple(value)
    if not isinstance(value, (tuple, list)):
        raise TypeError(f"{name} must be {what}, got {value!r:.80}")
    if len(value) != 2:
        raise ValueError(f"{name} must be {what}, got {len(value)} values {value!r:.80}")
    return value[0], value[1]


def _check_choice(value: Any, name: str, allowed: Any, refusal: str) -> None:
    """A string among ``allowed``: TypeError for another type, ValueError for another string."""
    if not isinstance(value, str):
        raise TypeError(f"{name} must be one of {list(allowed)}, got {value!r:.80}")
    if value not in allowed:
        raise ValueError(refusal)


def _check_number(config: ViVAEConfig, name: str, positive: float | None) -> None:
    """A finite number, > ``positive`` if it is given (px), else >= 0; stored as a float."""
    value = getattr(config, name)
    what = "a positive number of px" if positive is not None else "a finite number >= 0"
    if not _is_number(value):
        raise TypeError(f"{name} must be {what}, got {value!r:.80}")
    if not math.isfinite(value) or (value <= 0 if positive is not None else value < 0):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    object.__setattr__(config, name, float(value))


def check_sensor_count(grid: tuple[int, int]) -> None:
    """Refuse a grid whose arrays would take more than :data:`MAX_SENSOR_BYTES` per env."""
    sensors = grid[0] * grid[1]
    if sensors * BYTES_PER_SENSOR > MAX_SENSOR_BYTES:
        thousands = f"{sensors:,}".replace(",", " ")
        raise ValueError(
            f"sensor_grid={list(grid)} gives {thousands} sensors; their arrays would need "
            f"{sensors * BYTES_PER_SENSOR / 2**30:.1f} GiB per env "
            f"(limit {MAX_SENSOR_BYTES / 2**30:.1f} GiB)"
        )


def _check_start(start: Any) -> int | str | tuple[int, ...]:
    """``start`` as the config keeps it: an index, ``"random"`` or a tuple of indices (a
    TypeError for another type or a list of non-integers, a ValueError for another string, a
    negative index or an empty list)."""
    if (isinstance(start, str) and start == "random") or _is_index(start):
        return start if isinstance(start, str) else int(start)
    wrong_type = not isinstance(start, (str, list, tuple)) and not _is_integer(start)
    if isinstance(start, (list, tuple)):
        if len(start) > MAX_START_POSES:
            raise ValueError(
                f"start lists {len(start)} start poses; at most {MAX_START_POSES} "
                "(a scenario holds at most 10 000 shapes)"
            )
        if start and all(_is_index(i) for i in start):
            return tuple(int(i) for i in start)
        wrong_type = not all(_is_integer(i) for i in start)
    raise (TypeError if wrong_type else ValueError)(
        "start must be a start-pose index (int >= 0), 'random' or a non-empty list of "
        f"indices, got {start!r:.80}"
    )
