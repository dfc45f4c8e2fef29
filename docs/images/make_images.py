"""Regenerate the pictures in docs/images: ``python docs/images/make_images.py [folder]``.

* ``scenario_<name>.png``: each bundled scenario as loaded, robots at their start poses;
* ``demo.png``: what ``python -m vivae_gym.demo --out demo.png`` writes (the road follower's
  1000-step trajectory over the default scenario, with the last frame);
* ``sensors_grid.png``, ``sensors_vivae.png``: close-ups (scale 4) of the two sensor layouts,
  the probes coloured by the friction they read (road dark, grass light), the rays by what they
  hit;
* ``procedural_tracks.png``: twelve generated tracks (seeds 0-11), each with its start pose and
  its centre line (faint, dashed).

Headless: it never opens a window.
"""

from __future__ import annotations

import itertools
import math
import os
import sys
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402

import vivae_gym  # noqa: E402
from vivae_gym import demo  # noqa: E402
from vivae_gym.rendering import (  # noqa: E402
    Renderer,
    from_array,
    pygame,
    render_scenario,
    save_png,
    to_array,
)
from vivae_gym.scenario import SCENARIOS  # noqa: E402
from vivae_gym.scenario.procedural import generate_track  # noqa: E402

HERE = Path(__file__).resolve().parent


def close_up(scenario: str, steps: int, box: tuple[int, int, int, int], **options) -> np.ndarray:
    """The window ``box`` (x, y, width, height in arena px) at scale 4 after ``steps`` steps
    of the demo's road follower (of full thrust and alternate turns, straight ahead, for the
    ``vivae`` layout, which the follower cannot read)."""
    scale = 4
    env = gymnasium.make("ViVAE-Road-v0", scenario=scenario, **options)
    follower = demo.RoadFollower(env.unwrapped.observation_grid)
    if options.get("sensor_layout") == "vivae":
        turns = itertools.cycle([np.array([1.0, 0.96]), np.array([0.96, 1.0])])
        follower = lambda observation, speed: next(turns)  # noqa: E731  (left, right, ...)
    observation, info = env.reset(seed=0)
    renderer = Renderer(env.unwrapped.scenario, "rgb_array", scale=scale, readout=False)
    try:
        for _ in range(steps):
            observation, *_, info = env.step(follower(observation, info["speed"]))
            renderer.render(env.unwrapped.simulation.frame(0))  # grows the trail
        image = renderer.render(env.unwrapped.simulation.frame(0))
    finally:
        renderer.close()
        env.close()
    x, y, w, h = (scale * v for v in box)
    return np.ascontiguousarray(image[y : y + h, x : x + w])


def centre_line_over(image: np.ndarray, points: np.ndarray, scale: float) -> np.ndarray:
    """``image`` with the closed polyline ``points`` (px) dashed over it, faint."""
    picture = image.copy()
    loop = np.vstack((points, points[:1])) * scale
    steps = np.hypot(*np.diff(loop, axis=0).T)
    arc = np.concatenate(([0.0], np.cumsum(steps)))
    at = np.arange(0.0, arc[-1], 0.5)
    xy = np.column_stack((np.interp(at, arc, loop[:, 0]), np.interp(at, arc, loop[:, 1])))
    dashed = xy[(at // (6 * scale)) % 2 == 0].astype(int)
    rows, cols = dashed[:, 1].clip(0, image.shape[0] - 1), dashed[:, 0].clip(0, image.shape[1] - 1)
    picture[rows, cols] = (0.55 * picture[rows, cols] + 0.45 * 255).astype(np.uint8)
    return picture


def start_arrow(image: np.ndarray, pose, scale: float) -> np.ndarray:
    """``image`` with a white arrow from the start pose along its heading (30 px long)."""
    surface = from_array(image)
    ahead = np.array([math.sin(pose.heading), -math.cos(pose.heading)])
    side = np.array([-ahead[1], ahead[0]])
    base = np.array([pose.x, pose.y]) * scale
    tip = base + 30 * scale * ahead
    pygame.draw.line(surface, (255, 255, 255), base.tolist(), tip.tolist(), round(3 * scale))
    head = [tip + 9 * scale * ahead, tip + 7 * scale * side, tip - 7 * scale * side]
    pygame.draw.polygon(surface, (255, 255, 255), [p.tolist() for p in head])
    return to_array(surface)


def procedural_tracks(seeds=range(12), columns: int = 4, scale: float = 1.0) -> np.ndarray:
    """Generated tracks side by side, a 4 px white rule between them, at half size."""
    pictures = []
    for seed in seeds:
        track = generate_track(seed)
        image = render_scenario(track, scale)
        image = centre_line_over(image, track.centre_lines[0].points, scale)
        pictures.append(start_arrow(image, track.robots[0], scale))
    height, width = pictures[0].shape[:2]
    rows = -(-len(pictures) // columns)
    sheet = np.full((rows * (height + 4) - 4, columns * (width + 4) - 4, 3), 255, np.uint8)
    for k, image in enumerate(pictures):
        y, x = (k // columns) * (height + 4), (k % columns) * (width + 4)
        sheet[y : y + height, x : x + width] = image
    rows, cols = sheet.shape[0] // 2 * 2, sheet.shape[1] // 2 * 2
    halves = sheet[:rows, :cols].reshape(rows // 2, 2, cols // 2, 2, 3).mean(axis=(1, 3))
    return np.ascontiguousarray(halves.round().astype(np.uint8))


def main(folder: Path = HERE) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name in SCENARIOS:  # the bundled files (procedural_tracks.png shows generated ones)
        written.append(
            save_png(
                render_scenario(vivae_gym.load_scenario(name)), folder / f"scenario_{name}.png"
            )
        )
    episode = demo.run_episode("road", 1000, 0)
    written.append(save_png(episode.picture(), folder / "demo.png"))
    print(f"demo: average speed {episode.average_speed:.3f}")
    written.append(save_png(close_up("road", 150, (170, 0, 160, 120)), folder / "sensors_grid.png"))
    written.append(
        save_png(
            close_up("road", 140, (200, 0, 160, 120), sensor_layout="vivae"),
            folder / "sensors_vivae.png",
        )
    )
    written.append(save_png(procedural_tracks(), folder / "procedural_tracks.png"))
    for path in written:
        print(f"wrote {path}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE)
