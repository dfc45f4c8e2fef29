"""Drawing ViVAE arenas with pygame: the env's ``render()``, trajectory pictures, PNG files.

The simulation never imports this module; it hands over a :class:`~vivae_gym.simulation.Frame`
(pure arrays) and the renderer draws it, as HighwayEnv's graphics package does:

* :class:`WorldSurface` converts world px (y down) to image px at a fixed ``scale``;
* one drawer per domain object (:class:`SurfaceDrawer`, :class:`ObstacleDrawer`,
  :class:`PuckDrawer`, :class:`RobotDrawer`, :class:`TrailDrawer`, :class:`SensorDrawer`,
  :class:`ReadoutDrawer`);
* :class:`Renderer`, the viewer, owns the off-screen canvas, and the window and clock in
  ``"human"`` mode.

The static part of an arena (surfaces and fixed obstacles) is painted once per scenario and
scale, with the same half-open scanline fill the friction raster uses, so at ``scale=1`` every
pixel shows exactly the surface the robot's sensors read there.
"""

from __future__ import annotations

import functools
import math
import os
from collections import deque
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .scenario import Scenario, insideness
from .simulation import Frame

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
try:
    import pygame
except ImportError as exc:  # pragma: no cover - pygame-ce is a hard dependency
    from gymnasium.error import DependencyNotInstalled

    raise DependencyNotInstalled(
        'pygame is needed to render ViVAE; install it with `pip install "pygame-ce>=2.4"`'
    ) from exc

Colour = tuple[int, int, int]

#: Fill colour of each surface kind; unknown kinds fall back to :data:`UNKNOWN_SURFACE_COLOUR`.
SURFACE_COLOURS: dict[str, Colour] = {
    "road": (74, 76, 82),
    "grass": (112, 168, 84),
    "sand": (222, 198, 140),
    "water": (72, 132, 200),
    "target": (206, 92, 196),
}
UNKNOWN_SURFACE_COLOUR: Colour = (190, 120, 190)
#: Where nothing is drawn: a friction-free void in the physics, so it must not look like grass.
NO_SURFACE_COLOUR: Colour = (238, 238, 232)
FIXED_FILL: Colour = (96, 70, 58)
FIXED_OUTLINE: Colour = (30, 24, 22)
MOVABLE_FILL: Colour = (240, 160, 48)
MOVABLE_OUTLINE: Colour = (112, 64, 12)
ROBOT_FILL: Colour = (214, 40, 40)
OTHER_ROBOT_FILL: Colour = (52, 96, 220)
ROBOT_OUTLINE: Colour = (20, 20, 20)
HEADING_MARK: Colour = (255, 255, 255)
TRAIL: Colour = (255, 214, 64)
#: Sensor colours at reading 0 (road) and 1 (grass), as in the paper's Fig. 1.
SENSOR_ROAD: Colour = (24, 24, 28)
SENSOR_GRASS: Colour = (232, 255, 214)
RAY_CLEAR: Colour = (250, 250, 250)
RAY_CLOSE: Colour = (255, 40, 40)
TEXT: Colour = (255, 255, 255)
#: The window's readout band below the arena.
BAND: Colour = (28, 30, 34)

#: Positions the live trail keeps: 600 steps, 10 s at 60 fps.
TRAIL_LENGTH = 600
# The trail fades in this many equal steps of opacity, one pygame call each.
_TRAIL_SHADES = 12


def _mix(a: Colour, b: Colour, t: float) -> Colour:
    """Linear interpolation between two colours, ``t`` clipped to [0, 1]."""
    t = min(max(float(t), 0.0), 1.0)
    return tuple(round(x + (y - x) * t) for x, y in zip(a, b, strict=True))  # type: ignore[return-value]


def check_scale(scale: float) -> float:
    """The pixel scale as a float, refused below 1 (images never shrink below the arena)."""
    if isinstance(scale, bool) or not isinstance(scale, int | float) or not math.isfinite(scale):
        raise ValueError(
            f"scale must be a finite number >= 1 (image px per world px), got {scale!r}"
        )
    if scale < 1:
        raise ValueError(f"scale must be >= 1 (image px per world px), got {scale!r}")
    return float(scale)


class WorldSurface:
    """An off-screen pygame Surface of the arena (or of the part of it from ``origin``),
    ``scale`` image px per world px."""

    def __init__(
        self, width: float, height: float, scale: float = 1.0, origin: tuple[float, float] = (0, 0)
    ) -> None:
        self.scale = check_scale(scale)
        self.size = (max(1, math.ceil(width * self.scale)), max(1, math.ceil(height * self.scale)))
        self.origin = np.array(origin, dtype=np.float64)
        self.surface = pygame.Surface(self.size)

    def to_pixels(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 2) → image points (..., 2), floats."""
        return (np.asarray(points, dtype=np.float64) - self.origin) * self.scale

    def length(self, world_px: float) -> float:
        """A world length in image px."""
        return world_px * self.scale

    def to_array(self) -> np.ndarray:
        """The picture as a fresh ``(H, W, 3)`` uint8 array."""
        return to_array(self.surface)


def to_array(surface: pygame.Surface) -> np.ndarray:
    """A Surface as a writable ``(H, W, 3)`` uint8 array (row-major, unlike ``surfarray``)."""
    width, height = surface.get_size()
    data = bytearray(pygame.image.tobytes(surface, "RGB"))
    return np.frombuffer(data, dtype=np.uint8).reshape(height, width, 3)


def from_array(image: np.ndarray) -> pygame.Surface:
    """An ``(H, W, 3)`` uint8 array as a Surface."""
    height, width = image.shape[:2]
    return pygame.image.frombytes(np.ascontiguousarray(image).tobytes(), (width, height), "RGB")


class SurfaceDrawer:
    """Ground surfaces, in painter's order, honouring each region's fill rule and holes."""

    @staticmethod
    def paint(
        scenario: Scenario, size: tuple[int, int], scale: float, origin: np.ndarray | None = None
    ) -> np.ndarray:
        """An ``(H, W, 3)`` uint8 picture of the surfaces (from the world point ``origin``).

        Pixel ``(i, j)`` samples the world point ``origin + (i, j) / scale`` with the raster's
        own scanline fill, so at scale 1 it is the friction raster's cell ``[j, i]`` (shifted by
        an integer origin).
        """
        origin = np.zeros(2) if origin is None else origin
        width, height = size
        image = np.empty((height, width, 3), dtype=np.uint8)
        image[:] = NO_SURFACE_COLOUR
        for surface in scenario.surfaces:
            colour = SURFACE_COLOURS.get(surface.kind, UNKNOWN_SURFACE_COLOUR)
            for region in surface.regions:
                rings = [(ring - origin) * scale for ring in region.rings]
                table = insideness.EdgeTable.from_rings(rings)
                covered = insideness.coverage(table, region.fill_rule, height, width)
                if covered is None:
                    continue
                mask, row, col = covered
                window = image[row : row + mask.shape[0], col : col + mask.shape[1]]
                window[mask] = colour
        return image


class ObstacleDrawer:
    """Solid polygons: fixed ones dark and outlined, movable ones bright at their current pose."""

    @staticmethod
    def draw(
        world: WorldSurface, rings: Sequence[np.ndarray], fill: Colour, outline: Colour
    ) -> None:
        width = max(1, round(world.scale))
        for ring in rings:
            if len(ring) < 3:
                continue
            points = world.to_pixels(ring).tolist()
            pygame.draw.polygon(world.surface, fill, points)
            pygame.draw.polygon(world.surface, outline, points, width)


class PuckDrawer:
    """Movable discs at their current position."""

    @staticmethod
    def draw(world: WorldSurface, pucks: np.ndarray) -> None:
        width = max(1, round(world.scale))
        for x, y, radius in np.asarray(pucks, dtype=np.float64).reshape(-1, 3):
            centre = world.to_pixels(np.array((x, y))).tolist()
            r = max(1.0, world.length(radius))
            pygame.draw.circle(world.surface, MOVABLE_FILL, centre, r)
            pygame.draw.circle(world.surface, MOVABLE_OUTLINE, centre, r, width)


class RobotDrawer:
    """Robots as rotated squares with a white heading triangle; the observed one in red."""

    def __init__(self, size: float = 12.0) -> None:
        half = size / 2
        self.corners = np.array([(-half, -half), (half, -half), (half, half), (-half, half)])
        # Heading mark in the body frame: angle 0 faces up (-y).
        self.mark = np.array(
            [(0.0, -half), (-0.55 * half, 0.25 * half), (0.55 * half, 0.25 * half)]
        )

    def draw(self, world: WorldSurface, position: np.ndarray, angle: np.ndarray) -> None:
        width = max(1, round(world.scale))
        # Draw the others first so the observed robot stays on top where they overlap.
        for k in reversed(range(len(position))):
            c, s = math.cos(angle[k]), math.sin(angle[k])
            rotation = np.array([[c, -s], [s, c]])  # positive angles turn clockwise on screen
            body = world.to_pixels(self.corners @ rotation.T + position[k]).tolist()
            mark = world.to_pixels(self.mark @ rotation.T + position[k]).tolist()
            fill = ROBOT_FILL if k == 0 else OTHER_ROBOT_FILL
            pygame.draw.polygon(world.surface, fill, body)
            pygame.draw.polygon(world.surface, ROBOT_OUTLINE, body, width)
            pygame.draw.polygon(world.surface, HEADING_MARK, mark)


class TrailDrawer:
    """The observed robot's recent path, fading from transparent (oldest) to opaque."""

    def __init__(self, maxlen: int | None = TRAIL_LENGTH) -> None:
        self.points: deque[tuple[float, float]] = deque(maxlen=maxlen)

    def clear(self) -> None:
        self.points.clear()

    def append(self, point: np.ndarray) -> None:
        self.points.append((float(point[0]), float(point[1])))

    def extend(self, points: np.ndarray) -> None:
        for point in np.asarray(points, dtype=np.float64).reshape(-1, 2):
            self.append(point)

    def draw(self, world: WorldSurface, fade: bool = True, colour: Colour = TRAIL) -> None:
        if len(self.points) < 2:
            return
        path = world.to_pixels(np.array(self.points))
        width = max(2, round(2 * world.scale))
        overlay = pygame.Surface(world.size, pygame.SRCALPHA)
        # Chunks share an end point so the polyline has no gaps between shades.
        bounds = np.linspace(0, len(path) - 1, min(_TRAIL_SHADES, len(path) - 1) + 1).astype(int)
        for shade, (lo, hi) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
            if hi <= lo:
                continue
            alpha = round(255 * (shade + 1) / (len(bounds) - 1)) if fade else 255
            pygame.draw.lines(overlay, (*colour, alpha), False, path[lo : hi + 1].tolist(), width)
        world.surface.blit(overlay, (0, 0))


class SensorDrawer:
    """Friction probes as dots coloured by their reading, distance rays by how close they hit."""

    @staticmethod
    def draw_probes(world: WorldSurface, probes: np.ndarray, readings: np.ndarray) -> None:
        radius = max(2.0, world.length(2.5))
        for point, reading in zip(np.reshape(probes, (-1, 2)), np.ravel(readings), strict=True):
            centre = world.to_pixels(point).tolist()
            colour = _mix(SENSOR_ROAD, SENSOR_GRASS, reading)
            # A contrasting rim keeps a road-coloured dot visible on the road and vice versa.
            rim = SENSOR_GRASS if reading < 0.5 else SENSOR_ROAD
            pygame.draw.circle(world.surface, rim, centre, radius + max(1.0, world.scale / 2))
            pygame.draw.circle(world.surface, colour, centre, radius)

    @staticmethod
    def draw_rays(world: WorldSurface, rays: np.ndarray, readings: np.ndarray) -> None:
        """Each ray's full reach thin; from its start to what it hits (reading > 0) thick.

        A reading is ``1 - distance / length`` with the distance measured from the ray's start
        (to half a pixel: the rays start 0.5 px beside the robot's centre).
        """
        width = max(1, round(world.scale))
        for (start, end), reading in zip(
            np.reshape(rays, (-1, 2, 2)), np.ravel(readings), strict=True
        ):
            a, b = world.to_pixels(start), world.to_pixels(end)
            pygame.draw.line(world.surface, RAY_CLEAR, a.tolist(), b.tolist(), width)
            if reading > 0:
                hit = a + (b - a) * (1.0 - min(float(reading), 1.0))
                colour = _mix(RAY_CLEAR, RAY_CLOSE, 0.4 + 0.6 * reading)
                pygame.draw.line(world.surface, colour, a.tolist(), hit.tolist(), 2 * width)
                pygame.draw.circle(world.surface, colour, hit.tolist(), 2 * width)


class ReadoutDrawer:
    """Step, speed and average speed in a translucent box in the top-left corner."""

    def __init__(self, scale: float = 1.0) -> None:
        if not pygame.font.get_init():
            pygame.font.init()
        self.font = pygame.font.Font(None, max(12, round(18 * scale)))
        self.margin = max(3, round(4 * scale))

    @property
    def band_height(self) -> int:
        """Height of the band below the arena that a window shows the readout in (px)."""
        return self.font.get_linesize() + 2 * self.margin

    def label(self, frame: Frame) -> pygame.Surface:
        text = (
            f"step {frame.steps}   speed {frame.speed:5.1f} px/s   "
            f"average speed {frame.average_speed:.3f}"
        )
        return self.font.render(text, True, TEXT)

    def draw(self, world: WorldSurface, frame: Frame) -> None:
        """The readout in a translucent box over the arena's top-left corner (pictures)."""
        label = self.label(frame)
        m = self.margin
        box = pygame.Surface(
            (label.get_width() + 2 * m, label.get_height() + 2 * m), pygame.SRCALPHA
        )
        box.fill((0, 0, 0, 150))
        box.blit(label, (m, m))
        world.surface.blit(box, (m, m))

    def draw_band(self, window: pygame.Surface, top: int, frame: Frame) -> None:
        """The readout in the band from ``top`` down, below the arena (a window)."""
        window.fill(BAND, pygame.Rect(0, top, window.get_width(), self.band_height))
        window.blit(self.label(frame), (self.margin, top + self.margin))


@functools.lru_cache(maxsize=8)
def static_background(
    scenario: Scenario, scale: float, view: tuple[float, float, float, float] | None = None
) -> np.ndarray:
    """Surfaces and fixed obstacles of a scenario (or of its ``view``, ``(x, y, width,
    height)`` px: an atlas's tile) as a read-only ``(H, W, 3)`` uint8 array.

    Cached by scenario identity, scale and view: the N renderers of a vector env share one.
    """
    world = _world(scenario, scale, view)
    world.surface = from_array(SurfaceDrawer.paint(scenario, world.size, world.scale, world.origin))
    fixed = [
        ring for obstacle in scenario.obstacles if not obstacle.movable for ring in obstacle.rings
    ]
    ObstacleDrawer.draw(world, fixed, FIXED_FILL, FIXED_OUTLINE)
    image = world.to_array()
    image.setflags(write=False)
    return image


def _world(
    scenario: Scenario, scale: float, view: tuple[float, float, float, float] | None
) -> WorldSurface:
    """The picture of the whole page, or of the ``view`` of it."""
    if view is None:
        return WorldSurface(scenario.width, scenario.height, scale)
    return WorldSurface(view[2], view[3], scale, (view[0], view[1]))


def _initial_movables(scenario: Scenario) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """Movable outlines and pucks at their scenario (start) poses."""
    rings = tuple(ring for o in scenario.obstacles if o.movable for ring in o.rings)
    pucks = np.array([(p.x, p.y, p.radius) for p in scenario.pucks], dtype=np.float64)
    return rings, pucks.reshape(-1, 3)


class Renderer:
    """The viewer of one robot's arena: draws its frames off-screen, or into a window.

    Args:
        scenario: the arena to draw.
        render_mode: ``"rgb_array"`` (return pictures, never open a window) or ``"human"``
            (show them in a pygame window, paced at ``render_fps``).
        render_fps: frames per second of the human window.
        scale: image px per world px (>= 1); pictures are ``ceil(scale * size)`` px.
        trail_length: positions of the observed robot the fading trail keeps.
        readout: whether to print step, speed and average speed: in a band below the arena
            in the ``"human"`` window (nothing of the arena hidden), in pictures (which keep
            the arena's size) in a translucent box over its top-left corner, under the robots
            and probes.
        by_tile: whether to draw an atlas of tracks (:attr:`Scenario.tiles`) by its tiles, the
            one of the observed robot (or of the first start pose, before a frame), not whole.
    """

    render_modes = ("human", "rgb_array")

    def __init__(
        self,
        scenario: Scenario,
        render_mode: str = "rgb_array",
        render_fps: float = 60,
        scale: float = 1.0,
        trail_length: int = TRAIL_LENGTH,
        readout: bool = True,
        by_tile: bool = True,
    ) -> None:
        if render_mode not in self.render_modes:
            raise ValueError(
                f"render_mode must be one of {list(self.render_modes)}, got {render_mode!r}"
            )
        self.scenario = scenario
        self.render_mode = render_mode
        self.render_fps = render_fps
        #: The part of the page drawn: an atlas's tile (the observed robot's), else all of it.
        self.view: tuple[float, float, float, float] | None = None
        self.by_tile = by_tile and bool(scenario.tiles)
        if self.by_tile:
            first = scenario.robots[0] if scenario.robots else None
            self.view = scenario.tile_at(first.x, first.y) if first else scenario.tiles[0]
        self.world = _world(scenario, scale, self.view)
        self._background = from_array(static_background(scenario, self.world.scale, self.view))
        self.robots = RobotDrawer()
        self.trail = TrailDrawer(trail_length)
        self.readout = ReadoutDrawer(self.world.scale) if readout else None
        self._last_step = -1
        self._window: pygame.Surface | None = None
        self._clock: pygame.time.Clock | None = None
        self._closed = False

    @property
    def size(self) -> tuple[int, int]:
        """Picture size (width, height) in px."""
        return self.world.size

    def reset(self) -> None:
        """Forget the trail: a new episode starts."""
        self.trail.clear()
        self._last_step = -1

    def draw(self, frame: Frame | None, trail_fade: bool = True) -> None:
        """Paint the canvas: background, movables, trail, then (with a frame) robots and sensors."""
        world = self.world
        world.surface.blit(self._background, (0, 0))
        if frame is None:
            rings, pucks = _initial_movables(self.scenario)
        else:
            rings, pucks = frame.movables, frame.pucks
        ObstacleDrawer.draw(world, rings, MOVABLE_FILL, MOVABLE_OUTLINE)
        PuckDrawer.draw(world, pucks)
        self.trail.draw(world, fade=trail_fade)
        if frame is None:
            return
        if self.readout is not None and self.render_mode == "rgb_array":
            self.readout.draw(world, frame)  # under the robots and probes: it hides none
        SensorDrawer.draw_rays(world, frame.rays, frame.ray_readings)
        self.robots.draw(world, np.reshape(frame.position, (-1, 2)), np.ravel(frame.angle))
        SensorDrawer.draw_probes(world, frame.probes, frame.readings)

    def render(self, frame: Frame) -> np.ndarray | None:
        """Draw ``frame``; an ``(H, W, 3)`` uint8 array in ``"rgb_array"`` mode, else None."""
        if self._closed:
            raise RuntimeError("render() called on a closed Renderer")
        # A vector env autoresets without telling its renderers: a step count that goes back
        # means a new episode, whose trail must not start with a jump from the old one.
        if frame.steps < self._last_step:
            self.trail.clear()
        self._last_step = frame.steps
        if len(frame.position):
            self.look_at(np.reshape(frame.position, (-1, 2))[0])
            self.trail.append(np.reshape(frame.position, (-1, 2))[0])
        self.draw(frame)
        if self.render_mode == "rgb_array":
            return self.world.to_array()
        self._show(frame)
        return None

    def look_at(self, point: np.ndarray) -> None:
        """Show the tile of an atlas that holds ``point`` (a robot's position): a robot cannot
        leave its tile, so the view changes only when an episode starts on another track."""
        if not self.by_tile:
            return
        view = self.scenario.tile_at(float(point[0]), float(point[1]))
        if view != self.view:
            self.view = view
            self.trail.clear()
            self.world = _world(self.scenario, self.world.scale, view)
            self._background = from_array(static_background(self.scenario, self.world.scale, view))

    @property
    def window_size(self) -> tuple[int, int]:
        """The human window's size: the arena, and the readout's band below it."""
        width, height = self.world.size
        return width, height + (self.readout.band_height if self.readout is not None else 0)

    def _show(self, frame: Frame) -> None:
        if self._window is None:
            pygame.display.init()
            pygame.display.set_caption("ViVAE")
            self._window = pygame.display.set_mode(self.window_size)
            self._clock = pygame.time.Clock()
        pygame.event.pump()
        self._window.blit(self.world.surface, (0, 0))
        if self.readout is not None:
            self.readout.draw_band(self._window, self.world.size[1], frame)
        pygame.display.flip()
        assert self._clock is not None, "made with the window"
        self._clock.tick(self.render_fps)

    def close(self) -> None:
        """Close the window, if one was opened; safe to call more than once."""
        if self._window is not None:
            pygame.display.quit()
            self._window = None
            self._clock = None
        self._closed = True


def render_trajectory(
    scenario: Scenario,
    positions: np.ndarray,
    frame: Frame | None = None,
    scale: float = 1.0,
) -> np.ndarray:
    """A picture of a whole path over the arena, as the paper's Fig. 1b.

    Args:
        scenario: the arena.
        positions: ``(T, 2)`` positions of the robot (px), in order.
        frame: if given, the robots, sensors, movables and readout at that instant (e.g. the
            last step) are drawn over the path; otherwise the movables at their start poses.
        scale: image px per world px (>= 1).

    Returns:
        An ``(H, W, 3)`` uint8 array.
    """
    path = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    renderer = Renderer(scenario, "rgb_array", scale=scale, trail_length=max(1, len(path)))
    try:
        if len(path):
            renderer.look_at(path[0])
        renderer.trail.extend(path)
        renderer.draw(frame, trail_fade=False)
        if len(path):
            # The start as a ring, so the picture shows which end the robot set off from.
            start = renderer.world.to_pixels(path[0]).tolist()
            ring = renderer.world.length(5.0)
            pygame.draw.circle(renderer.world.surface, TRAIL, start, ring, max(2, round(2 * scale)))
        return renderer.world.to_array()
    finally:
        renderer.close()


def render_scenario(scenario: Scenario, scale: float = 1.0) -> np.ndarray:
    """A picture of an arena as loaded: movables at rest and every robot at its start pose.

    The first start pose is drawn red, the others blue, as :class:`Renderer` draws the observed
    robot and the others.
    """
    renderer = Renderer(scenario, "rgb_array", scale=scale, readout=False, by_tile=False)
    try:
        renderer.draw(None)
        if scenario.robots:
            position = np.array([(pose.x, pose.y) for pose in scenario.robots])
            angle = np.array([pose.heading for pose in scenario.robots])
            renderer.robots.draw(renderer.world, position, angle)
        return renderer.world.to_array()
    finally:
        renderer.close()


def save_png(image: np.ndarray, path: str | os.PathLike[str]) -> Path:
    """Write an ``(H, W, 3)`` uint8 array as a PNG file; returns the path."""
    array = np.asarray(image)
    if array.ndim != 3 or array.shape[2] != 3 or array.dtype != np.uint8:
        raise ValueError(f"image must be an (H, W, 3) uint8 array, got {array.dtype} {array.shape}")
    path = Path(path)
    pygame.image.save(from_array(array), str(path))
    return path
