"""Quickstart demo: drive a scenario with a hand-written road follower and save a picture.

``python -m vivae_gym.demo --out demo.png [--scenario road] [--steps 1000] [--seed 0]``

The controller steers from the default ``(3, 5)`` sensor grid (the env's flat observation read
as ``env.unwrapped.observation_grid``: rows near → far, columns left → right, 0 road … 1 grass),
plus the measured speed to notice when an obstacle it cannot see holds it up. Under the default
``control="vivae"`` law the turn only has a sign and shrinks with speed (at top speed the robot
hardly turns), so the follower cuts the thrust when little road lies ahead: coasting slows the
robot, which lets it turn.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import gymnasium
import numpy as np

from . import ENV_ID
from .env import ViVAEEnv
from .rendering import render_trajectory, save_png
from .scenario import Scenario, ScenarioError, list_scenarios, load_scenario
from .simulation import Frame


class RoadFollower:
    """A (left, right) action for the ``vivae`` law from the grid observation.

    The law's turn has a fixed size and only a sign, so a proportional steering command is
    sigma-delta modulated into a sequence of left and right turns whose mean follows it (the
    robot's angular damping smooths them out). The command is the road's lateral balance: the
    road cells weighted by the sine of their angle, positive when more road lies to the right.
    The thrust follows how much road lies ahead (around the heading, on the middle and far
    rings) and drops to a crawl once little does, so the robot coasts, slows and can turn.

    The grid sees surfaces only, not obstacles. Given the measured speed, the follower notices
    when it has been pushing without moving (against an obstacle on the road) and backs off:
    it crawls while turning one way for a while, the other way the next time.

    Args:
        grid: the observation's ``(distances, angles)``, ``env.unwrapped.observation_grid``: the
            follower takes the env's observation as it comes (flat, row-major) or as that grid.
        gain: steering command per unit of lateral balance (the command is clipped to ±1).
        coast: share of road ahead at or below which the robot only crawls.
        crawl: thrust, as ``l + r`` (2 is full), with no road ahead; keeps it off a standstill.
        stuck_speed: px/s below which pushing counts as being stuck.
        patience: steps of being stuck before turning away.
        recovery: steps the turn away lasts.
    """

    def __init__(
        self,
        grid: tuple[int, int] = (3, 5),
        gain: float = 2.0,
        coast: float = 0.3,
        crawl: float = 0.2,
        stuck_speed: float = 8.0,
        patience: int = 20,
        recovery: int = 30,
    ) -> None:
        self.grid = tuple(grid)
        self.gain, self.coast, self.crawl = gain, coast, crawl
        self.stuck_speed, self.patience, self.recovery = stuck_speed, patience, recovery
        self.reset()

    def reset(self) -> None:
        """Forget the modulator's residual and any stuck count: a new episode starts."""
        self._residual = 0.0
        self._stuck = 0
        self._recovering = 0
        self._escape = 1.0  # the next turn away: +1 right, -1 left

    def __call__(self, observation: np.ndarray, speed: float | None = None) -> np.ndarray:
        """The action for one step; ``speed`` (px/s, e.g. ``info["speed"]``) enables recovery."""
        if speed is not None:
            self._stuck = self._stuck + 1 if speed < self.stuck_speed else 0
            if self._stuck >= self.patience and not self._recovering:
                self._recovering, self._stuck = self.recovery, 0
                self._escape = -self._escape
        if self._recovering:
            self._recovering -= 1
            return self._action(self.crawl, -self._escape)
        road = 1.0 - np.clip(np.asarray(observation, dtype=np.float64), 0.0, 1.0)
        if road.size != self.grid[0] * self.grid[1]:
            raise ValueError(
                f"RoadFollower(grid={self.grid}) reads {self.grid[0] * self.grid[1]} sensors, "
                f"got an observation of shape {road.shape}"
            )
        road = road.reshape(self.grid)
        rings, angles = self.grid
        sine = np.sin(np.linspace(-np.pi / 2, np.pi / 2, angles)) if angles > 1 else np.zeros(1)
        balance = (road @ sine).mean() / max(np.abs(sine).sum() / 2, 1e-9)  # in [-1, 1]
        self._residual += float(np.clip(self.gain * balance, -1.0, 1.0))
        sign = 1.0 if self._residual > 0 else -1.0  # +1: turn right (clockwise)
        self._residual -= sign
        offset = np.arange(angles) - (angles - 1) / 2
        around = np.exp(-(offset**2) / 2)  # the heading, and its neighbours at 0.6
        per_ring = road @ (around / around.sum())
        look = np.array([0.0, 0.7, 0.3])[-rings:] if rings >= 3 else np.ones(rings)
        ahead = float(per_ring @ (look / look.sum()))
        share = np.clip((ahead - self.coast) / (1.0 - self.coast), 0.0, 1.0)
        return self._action(self.crawl + (2.0 - self.crawl) * share, sign)

    @staticmethod
    def _action(thrust: float, sign: float) -> np.ndarray:
        """Wheels summing to ``thrust`` (``l + r``), the right one ahead when ``sign > 0``."""
        return np.clip([thrust / 2 - 0.05 * sign, thrust / 2 + 0.05 * sign], -1.0, 1.0)


class Episode(NamedTuple):
    """What one demo run leaves: the path, the last frame and the paper's fitness."""

    scenario: Scenario
    positions: np.ndarray  # (T + 1, 2) px, the start first
    frame: Frame  # the last step, for drawing
    average_speed: float  # fraction of the top speed

    def picture(self, scale: float = 1.0) -> np.ndarray:
        """The whole trajectory over the arena with the last frame, ``(H, W, 3)`` uint8."""
        return render_trajectory(self.scenario, self.positions, self.frame, scale)


def run_episode(
    scenario: str | Path | Scenario = "road", steps: int = 1000, seed: int = 0
) -> Episode:
    """One episode of ``steps`` steps (or until it terminates) with a :class:`RoadFollower`."""
    env = gymnasium.make(
        ENV_ID, render_mode="rgb_array", scenario=scenario, max_episode_steps=steps
    )
    model = env.unwrapped
    assert isinstance(model, ViVAEEnv), f"{ENV_ID} is made by ViVAEEnv"
    follower = RoadFollower(model.observation_grid)
    try:
        observation, info = env.reset(seed=seed)
        positions = [(info["x"], info["y"])]
        for _ in range(steps):
            action = follower(observation, info["speed"])
            observation, _, terminated, truncated, info = env.step(action)
            positions.append((info["x"], info["y"]))
            if terminated or truncated:
                break
        # the frame the env's own render() would draw, without drawing it
        return Episode(
            model.scenario, np.array(positions), model.simulation.frame(0), info["average_speed"]
        )
    finally:
        env.close()


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m vivae_gym.demo",
        description="Drive a ViVAE scenario with a hand-written road follower and save a PNG "
        "of the whole trajectory over the arena, with the last step's robot and sensors.",
    )
    parser.add_argument(
        "--out", type=Path, default=Path("demo.png"), help="PNG file to write (default demo.png)"
    )
    parser.add_argument(
        "--scenario",
        default="road",
        help=f"a bundled scenario ({', '.join(list_scenarios())}) or an Inkscape SVG file "
        "(default road)",
    )
    parser.add_argument("--steps", type=int, default=1000, help="episode length (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="reset seed (default 0)")
    parser.add_argument(
        "--scale", type=float, default=1.0, help="image px per arena px, >= 1 (default 1)"
    )
    return parser


def main(argv: Sequence[str | os.PathLike[str]] | None = None) -> int:
    """The CLI. Returns 0; a bad argument or scenario exits with status 2 and one line."""
    parser = _parser()
    args = parser.parse_args(None if argv is None else [os.fspath(a) for a in argv])
    if args.steps < 1:
        parser.error(f"--steps must be a positive integer, got {args.steps}")
    if not args.scale >= 1:  # also refuses NaN
        parser.error(f"--scale must be >= 1, got {args.scale}")
    if args.out.suffix.lower() != ".png":
        parser.error(f"--out must name a .png file, got {str(args.out)!r}")
    try:
        scenario = load_scenario(args.scenario)
    except (ScenarioError, TypeError) as exc:
        # One line, no usage: the arguments were well formed, the scenario is the problem.
        print(f"{parser.prog}: error: bad --scenario: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    episode = run_episode(scenario, args.steps, args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_png(episode.picture(args.scale), args.out)
    steps = len(episode.positions) - 1
    print(f"average speed {episode.average_speed:.3f} of the top speed over {steps} steps")
    print(f"picture of the trajectory: {args.out.resolve()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
