"""Procedural road tracks: closed road loops drawn from a seed, each a normal :class:`Scenario`.

A controller evolved on one track can learn that track's route instead of learning to drive
roads; trained on some generated tracks and tested on held-out ones, it cannot. A track is a
pure function of its seed and :class:`TrackConfig`: every draw comes from one
``numpy.random.default_rng(seed)``.

How a track is drawn: a star-shaped polar curve (a periodic cubic spline of the radius through
jittered control points, some dented inwards: each dent makes an S-bend on either side of it, a
deep one a hairpin) is stretched into the page within its margins, run clockwise or
counter-clockwise; its centre line is offset by half the road width to either side (an outer
and an inner ring, filled even-odd, so the road is a band). A draw whose bends are tighter than
``min_turn_radius`` or whose stretches of road come closer than ``min_grass`` of grass is
redrawn from the same generator. Optional fixed obstacles sit on the road (leaving
``min_passage`` px of it free) or beside it, and a gap is a stretch of grass painted over the
road, as the paper arena's gap. The start pose is the centre line's first point, facing along
it; every track is checked by :func:`~vivae_gym.scenario.track_check.track_problems` before it
is returned.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from .centre_line import CentreLine
from .data import SURFACE_FRICTION, Obstacle, Pose, Scenario, Surface
from .limits import MAX_ARENA_SIDE
from .track_check import Track, track_problems

#: The robot's side (px), as :class:`vivae_gym.robot.RobotSpec` has it (this package cannot
#: import the robot; a test keeps the two equal).
ROBOT_SIZE = 12.0
#: Seeds are integers in ``[0, MAX_TRACK_SEED]``.
MAX_TRACK_SEED = 2**63 - 1
#: Spacing (px) of the road edges' vertices, and every how many of them the centre line keeps one.
EDGE_SPACING = 2.0
CENTRE_STRIDE = 4
#: Samples of the spline before the loop is resampled by arc length.
_SPLINE_SAMPLES = 2048
#: Room (px) kept free of gaps and obstacles behind and ahead of the start.
_BEHIND, _AHEAD = 40.0, 80.0
#: Share of the radius a dent and a hairpin keep.
DENT, HAIRPIN = (0.45, 0.75), (0.22, 0.4)


@dataclass(frozen=True)
class TrackConfig:
    """What varies between generated tracks (px unless said; ranges are ``(low, high)``).

    Attributes:
        width, height: the page (the track's arena).
        road_width: range of the road's width; the paper's road is 40 px.
        margin: grass at least between the road's edge and the page's edge.
        extent: range of the share of the page (within its margins) that the loop spans along
            x and along y, drawn for each: loops of varying length.
        bends: range of the number of control points round the loop (more: more bends).
        wobble: radial jitter of the control points, a share of the radius (gentle S-bends).
        dents: range of the number of control points dented inwards to 45-75 % of the radius:
            an S-bend on each side of the dent.
        hairpin_probability: chance that one control point is dented to 22-40 % of the radius:
            a U-turn into the infield and out (a draw whose legs come too close is redrawn).
        min_turn_radius: the tightest bend of the centre line; more than half the widest road.
        min_grass: grass at least between two stretches of road that are not the same stretch.
        obstacles: range of the number of fixed obstacles.
        on_road_probability: chance that an obstacle stands on the road (from one edge), not
            beside it.
        min_passage: road width an obstacle on it leaves free, at least (>= the robot's 12 px).
        gap_probability: chance of a gap, a stretch of grass across the road.
        gap_length: range of a gap's length along the road (the paper arena's is 60 px).
        attempts: draws tried before a seed is refused (a tight config may need many).
    """

    width: float = 640.0
    height: float = 480.0
    road_width: tuple[float, float] = (32.0, 48.0)
    margin: float = 30.0
    extent: tuple[float, float] = (0.6, 1.0)
    bends: tuple[int, int] = (6, 11)
    wobble: float = 0.25
    dents: tuple[int, int] = (1, 3)
    hairpin_probability: float = 0.5
    min_turn_radius: float = 30.0
    min_grass: float = 16.0
    obstacles: tuple[int, int] = (0, 3)
    on_road_probability: float = 0.5
    min_passage: float = 24.0
    gap_probability: float = 0.3
    gap_length: tuple[float, float] = (20.0, 60.0)
    attempts: int = 500

    def __post_init__(self) -> None:
        for name in ("width", "height", "margin", "wobble", "min_turn_radius", "min_grass"):
            object.__setattr__(self, name, _number(getattr(self, name), name))
        for name in ("road_width", "extent", "gap_length"):
            object.__setattr__(self, name, _range(getattr(self, name), name, float))
        for name in ("bends", "dents", "obstacles"):
            object.__setattr__(self, name, _range(getattr(self, name), name, int))
        for name in ("hairpin_probability", "on_road_probability", "gap_probability"):
            value = _number(getattr(self, name), name)
            if value > 1:
                raise ValueError(f"TrackConfig.{name} must be a probability in [0, 1], not {value}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "min_passage", _number(self.min_passage, "min_passage"))
        if not isinstance(self.attempts, int | np.integer) or isinstance(self.attempts, bool):
            raise TypeError(f"TrackConfig.attempts must be an integer, not {self.attempts!r:.40}")
        self._check_sizes()

    def _check_sizes(self) -> None:
        """Refuse values that cannot make a track, each with what would."""
        low, high = self.road_width
        problems = [
            (not 100 <= min(self.width, self.height), "width and height must be >= 100 px"),
            (max(self.width, self.height) > MAX_ARENA_SIDE, f"a side is > {MAX_ARENA_SIDE} px"),
            (
                low < 2 * ROBOT_SIZE,
                f"road_width must be >= {2 * ROBOT_SIZE:g} px (twice the robot)",
            ),
            (self.min_turn_radius <= high / 2, "min_turn_radius must exceed half the widest road"),
            (
                min(self.width, self.height) < 2 * (self.margin + high + self.min_turn_radius),
                "the page is too small for its margins, road and tightest bend",
            ),
            (not 0 < self.extent[0] <= self.extent[1] <= 1, "extent must lie in (0, 1]"),
            (not 3 <= self.bends[0] <= self.bends[1] <= 64, "bends must lie in [3, 64]"),
            (self.dents[1] > self.bends[0], "dents must not exceed the fewest bends"),
            (self.wobble >= 0.5, "wobble must be < 0.5"),
            (self.obstacles[1] > 16, "obstacles must be at most 16"),
            (
                not ROBOT_SIZE <= self.min_passage <= low,
                "min_passage must lie in [12, road_width[0]]",
            ),
            (self.gap_length[0] <= 0, "gap_length must be positive"),
            (not 1 <= self.attempts <= 10_000, "attempts must lie in [1, 10000]"),
        ]
        for bad, message in problems:
            if bad:
                raise ValueError(f"TrackConfig: {message}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> TrackConfig:
        """Build from plain data (a run's YAML or JSON), naming any unknown key."""
        if not isinstance(values, Mapping):
            raise TypeError(f"a track config must be a mapping, not {type(values).__name__}")
        allowed = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(values) - set(allowed))
        if unknown:
            raise TypeError(f"unknown track config key(s) {unknown}; allowed: {allowed}")
        plain: dict[str, Any] = {
            k: tuple(v) if isinstance(v, list) else v for k, v in values.items()
        }
        return cls(**plain)

    def to_dict(self) -> dict[str, Any]:
        """The config as plain data (JSON-able)."""
        return dataclasses.asdict(self)


def _number(value: Any, name: str) -> float:
    """A finite number >= 0 as a float (TypeError for another type, ValueError out of range)."""
    if not isinstance(value, int | float | np.integer | np.floating) or isinstance(value, bool):
        raise TypeError(f"TrackConfig.{name} must be a number, not {value!r:.40}")
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"TrackConfig.{name} must be a finite number >= 0, not {value!r}")
    return float(value)


def _range(value: Any, name: str, kind: type) -> tuple[Any, Any]:
    """A ``(low, high)`` pair of numbers >= 0 (integers if ``kind`` is int), low <= high."""
    if not isinstance(value, tuple | list) or len(value) != 2:
        raise TypeError(f"TrackConfig.{name} must be a (low, high) pair, not {value!r:.40}")
    if kind is int and not all(
        isinstance(v, int | np.integer) and not isinstance(v, bool) for v in value
    ):
        raise TypeError(f"TrackConfig.{name} must be a pair of integers, not {value!r:.40}")
    low, high = (_number(v, name) for v in value)
    if low > high:
        raise ValueError(f"TrackConfig.{name} must be (low, high) with low <= high, not {value!r}")
    return (int(low), int(high)) if kind is int else (low, high)


def check_track_seed(seed: Any) -> int:
    """A track seed: an integer in ``[0, MAX_TRACK_SEED]`` (TypeError, ValueError)."""
    if not isinstance(seed, int | np.integer) or isinstance(seed, bool):
        raise TypeError(f"a track seed must be an integer, not {seed!r:.40}")
    if not 0 <= seed <= MAX_TRACK_SEED:
        raise ValueError(f"a track seed must lie in [0, 2**63 - 1], not {seed}")
    return int(seed)


def generate_track(seed: int, config: TrackConfig | None = None) -> Scenario:
    """The track of ``seed``: a :class:`Scenario` named ``procedural-<seed>`` with one robot
    start pose and one centre line (cached: the same seed and config give the same object).

    Raises:
        ValueError: no valid track in ``config.attempts`` draws (a config too tight), or a bad
            seed; TypeError: a seed or config of the wrong type.
    """
    return draw_track(seed, config).scenario


def draw_track(seed: int, config: TrackConfig | None = None) -> Track:
    """The track of ``seed`` with what the check needs to know of it (see :class:`Track`)."""
    config = TrackConfig() if config is None else config
    if not isinstance(config, TrackConfig):
        raise TypeError(f"config must be a TrackConfig, not {type(config).__name__}")
    return _draw_track(check_track_seed(seed), config)


@functools.lru_cache(maxsize=64)
def _draw_track(seed: int, config: TrackConfig) -> Track:
    rng = np.random.default_rng(seed)
    for _ in range(config.attempts):
        track = _attempt(rng, config, seed)
        if track is not None and not track_problems(track):
            return track
    raise ValueError(
        f"no valid track for seed {seed} in {config.attempts} draws: the TrackConfig is too tight "
        "(allow more attempts, a larger page, narrower roads or gentler bends)"
    )


def _attempt(rng: np.random.Generator, config: TrackConfig, seed: int) -> Track | None:
    """One draw of a track, or None if its loop bends too tightly or comes too close to itself."""
    width = float(rng.uniform(*config.road_width))
    loop = _loop(rng, config, width)
    if rng.random() < 0.5:
        loop = loop[::-1]
    points = _resample(loop, EDGE_SPACING)
    if _tightest_bend(points) < config.min_turn_radius or not _apart(points, width, config):
        return None
    points = np.roll(points, -int(rng.integers(len(points))), axis=0)  # the start first
    tangent = np.roll(points, -1, axis=0) - np.roll(points, 1, axis=0)
    tangent /= np.hypot(*tangent.T)[:, None]
    normal = np.column_stack((-tangent[:, 1], tangent[:, 0]))  # to the right of travel
    road = Surface(
        "road",
        SURFACE_FRICTION["road"],
        (points + normal * width / 2, points - normal * width / 2),
        "evenodd",
        "road",
    )
    page = np.array([[0, 0], [config.width, 0], [config.width, config.height], [0, config.height]])
    surfaces = [Surface("grass", SURFACE_FRICTION["grass"], (page,), element_id="grass"), road]
    spans = []
    if rng.random() < config.gap_probability:
        length = float(rng.uniform(*config.gap_length))
        first = float(rng.uniform(_AHEAD, len(points) * EDGE_SPACING - _BEHIND - length))
        span = (round(first / EDGE_SPACING), round((first + length) / EDGE_SPACING))
        side = normal[span[0] : span[1] + 1] * (width / 2 + 1)
        ring = np.concatenate(
            (points[span[0] : span[1] + 1] + side, (points[span[0] : span[1] + 1] - side)[::-1])
        )
        surfaces.append(Surface("grass", SURFACE_FRICTION["grass"], (ring,), element_id="gap-1"))
        spans.append(span)
    obstacles = _obstacles(rng, config, points, tangent, normal, width, spans)
    centre = CentreLine(points[::CENTRE_STRIDE])
    gaps = tuple(tuple(float(a) for a in centre.project(points[list(span)])[0]) for span in spans)
    heading = math.atan2(tangent[0, 0], -tangent[0, 1])  # 0 faces up (-y), + is clockwise
    scenario = Scenario(
        name=f"procedural-{seed}",
        width=config.width,
        height=config.height,
        robots=(Pose(float(points[0, 0]), float(points[0, 1]), heading),),
        surfaces=tuple(surfaces),
        obstacles=tuple(obstacles),
        centre_lines=(centre,),
    )
    return Track(scenario, config.road_width, config.margin, width, gaps, ROBOT_SIZE)


def _loop(rng: np.random.Generator, config: TrackConfig, width: float) -> np.ndarray:
    """The loop's dense points (clockwise on screen), stretched into the page's margins."""
    n = int(rng.integers(config.bends[0], config.bends[1] + 1))
    phase = float(rng.uniform(0.0, math.tau))
    angles = phase + (np.arange(n) + rng.uniform(-0.3, 0.3, n)) * math.tau / n
    radii = rng.uniform(1.0 - config.wobble, 1.0 + config.wobble, n)
    dents = rng.permutation(n)[: int(rng.integers(config.dents[0], config.dents[1] + 1))]
    radii[dents] *= rng.uniform(DENT[0], DENT[1], len(dents))
    if rng.random() < config.hairpin_probability:
        radii[int(rng.integers(n))] *= float(rng.uniform(*HAIRPIN))
    spline = CubicSpline(
        np.append(angles, angles[0] + math.tau), np.append(radii, radii[0]), bc_type="periodic"
    )
    theta = phase + np.linspace(0.0, math.tau, _SPLINE_SAMPLES, endpoint=False)
    radius = np.maximum(spline(theta), 0.02)  # a loop through the centre bends too tightly
    unit = np.column_stack((radius * np.cos(theta), radius * np.sin(theta)))
    low = config.margin + width / 2
    room = np.array([config.width, config.height]) - 2 * low
    span = np.ptp(unit, axis=0)
    size = rng.uniform(*config.extent, 2) * room
    corner = low + rng.uniform(0.0, 1.0, 2) * (room - size)
    return corner + (unit - unit.min(axis=0)) * (size / span)


def _resample(loop: np.ndarray, spacing: float) -> np.ndarray:
    """The closed polyline ``loop`` resampled at equal arc steps of about ``spacing`` px."""
    closed = np.vstack((loop, loop[:1]))
    arc = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))))
    count = max(3, round(arc[-1] / spacing))
    at = np.arange(count) * (arc[-1] / count)
    return np.column_stack((np.interp(at, arc, closed[:, 0]), np.interp(at, arc, closed[:, 1])))


def _tightest_bend(points: np.ndarray, step: int = 4) -> float:
    """The smallest radius (px) of the circles through each point and the points ``step``
    before and after it (smooths the resampling's ripple)."""
    a, b, c = np.roll(points, step, axis=0), points, np.roll(points, -step, axis=0)
    ab, bc, ca = (np.hypot(*(q - p).T) for p, q in ((a, b), (b, c), (c, a)))
    cross = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    with np.errstate(divide="ignore"):
        radius = ab * bc * ca / (2 * cross)
    return float(radius.min())


def _apart(points: np.ndarray, width: float, config: TrackConfig) -> bool:
    """Whether stretches of the loop that are not the same stretch (farther apart along it
    than a quarter turn round a circle of the road's width and grass) keep ``min_grass`` of
    grass between their road edges."""
    sample = points[::2]
    n, spacing = len(sample), 2 * EDGE_SPACING
    clear = width + config.min_grass
    index = np.arange(n)
    steps = np.abs(index[:, None] - index[None, :])
    along = np.minimum(steps, n - steps) * spacing
    gaps = np.hypot(*(sample[:, None, :] - sample[None, :, :]).transpose(2, 0, 1))
    return bool(gaps[along > math.pi / 2 * clear].min(initial=math.inf) >= clear)


def _obstacles(rng, config, points, tangent, normal, width, spans) -> list[Obstacle]:
    """Fixed obstacles on or beside the road, clear of the start, the gap and each other and
    of the other stretches of road; a draw that does not fit is dropped."""
    count = int(rng.integers(config.obstacles[0], config.obstacles[1] + 1))
    total = len(points) * EDGE_SPACING
    taken = [(a * EDGE_SPACING - 40.0, b * EDGE_SPACING + 40.0) for a, b in spans]
    far = math.pi / 2 * (width + config.min_grass)
    obstacles = []
    for k in range(count):
        at = float(rng.uniform(_AHEAD, total - _BEHIND))
        length = float(rng.uniform(12.0, 30.0))
        side = 1.0 if rng.random() < 0.5 else -1.0
        on_road = rng.random() < config.on_road_probability and width - config.min_passage >= 8
        if on_road:
            near = width / 2 - float(rng.uniform(8.0, width - config.min_passage))
            outer = width / 2 + 6.0
        else:
            near = width / 2 + float(rng.uniform(2.0, 12.0))
            outer = near + float(rng.uniform(8.0, 24.0))
        if any(a - length < at < b + length for a, b in taken):
            continue
        i = round(at / EDGE_SPACING) % len(points)
        along = tangent[i] * length / 2
        across = normal[i] * side
        ring = np.array(
            [points[i] - along + across * near, points[i] + along + across * near,
             points[i] + along + across * outer, points[i] - along + across * outer]
        )  # fmt: skip
        if not _fits(ring, config) or not _clear_of_road(ring, points, i, far, width):
            continue
        taken.append((at - length / 2 - 30.0, at + length / 2 + 30.0))
        obstacles.append(Obstacle(False, (ring,), f"obstacle-{k + 1}"))
    return obstacles


def _fits(ring: np.ndarray, config: TrackConfig) -> bool:
    """Whether the ring lies inside the page, 2 px from its edges."""
    size = np.array([config.width, config.height])
    return bool(np.all(ring >= 2.0) and np.all(ring <= size - 2.0))


def _clear_of_road(ring, points, i, far, width) -> bool:
    """Whether an obstacle at centre point ``i`` keeps clear of every other stretch of road
    (points farther than ``far`` along the loop), with room for a robot to pass."""
    n = len(points)
    steps = np.abs(np.arange(n) - i)
    other = points[np.minimum(steps, n - steps) * EDGE_SPACING > far]
    corners = np.vstack((ring, ring.mean(axis=0)))
    gaps = np.hypot(*(corners[:, None, :] - other[None, :, :]).transpose(2, 0, 1))
    return bool(gaps.min(initial=math.inf) >= width / 2 + 2 * ROBOT_SIZE)
