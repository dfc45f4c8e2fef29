"""Regenerate the pictures in docs/images: ``python docs/images/make_images.py [folder]``.

* ``scenario_<name>.png``: each bundled scenario as loaded, robots at their start poses;
* ``demo.png``: what ``python -m vivae_gym.demo --out demo.png`` writes (the road follower's
  1000-step trajectory over the default scenario, with the last frame);
* ``sensors_grid.png``, ``sensors_vivae.png``: close-ups (scale 4) of the two sensor layouts,
  the probes coloured by the friction they read (road dark, grass light), the rays by what they
  hit.

Headless: it never opens a window.
"""

from __future__ import annotations

import itertools
import os
import sys
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402

import vivae_gym  # noqa: E402
from vivae_gym import demo  # noqa: E402
from vivae_gym.rendering import Renderer, render_scenario, save_png  # noqa: E402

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


def main(folder: Path = HERE) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name in vivae_gym.list_scenarios():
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
    for path in written:
        print(f"wrote {path}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE)
