"""Drive a ViVAE robot yourself: ``python -m vivae_gym.play [--scenario paper] [--control ...]``.

The arrow keys (or WASD) drive the two wheels, in the env's own window (``render_mode="human"``,
paced at its ``render_fps``): the arena, the robot, its sensor probes coloured by what they read
and the live step, speed and average speed. R starts a new episode, Esc or the window's close
button quits; each episode's fitness, ``info["average_speed"]``, is printed when it ends (on R,
on quit, or when it truncates or terminates, after which a new one starts). As in Gymnasium's
CarRacing and Minigrid's manual control, the keys held make the action of every step.

The keys mix into the wheels as an arcade drive (:mod:`vivae_gym.keys`, which Gymnasium's own
``gymnasium.utils.play.play`` uses too, through the env's ``get_keys_to_action``): a throttle
(up - down) and a turn (right - left) become ``throttle ∓ turn`` on the wheels, clipped to
[-1, 1], with the side that makes the robot turn the way the arrow points under the env's
control law; which side that is, and whether equal wheels drive straight, is asked of the law
itself (:func:`~vivae_gym.keys.steering`). Under the ``vivae`` law equal wheels turn left (ties
turn left, as in the original), so with no turn key held the turn alternates right and left
every step and the robot holds its heading.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import gymnasium

from . import ENV_ID
from .checks import check_seed
from .control import CONTROL_LAWS
from .env import ViVAEEnv
from .keys import BACK, FORWARD, LEFT, RIGHT, STRAIGHT_DITHER, action_for, steering
from .scenario import list_scenarios

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
import pygame  # noqa: E402  (once its support prompt is hidden, as rendering does)

RESET_KEY = pygame.K_r
QUIT_KEY = pygame.K_ESCAPE

KEY_HELP = """\
keys (hold them; the robot turns the way the arrow points, under either law):
  up, W      forward: both wheels ahead
  down, S    back: both wheels back (the vivae law has no reverse: the robot coasts)
  left, A    turn left: with up, one wheel stops; alone, the wheels turn opposite ways
             (on the spot under differential; coasting under vivae)
  right, D   turn right
  R          a new episode (prints the finished one's fitness)
  Esc        quit (prints the episode's fitness); so does the window's close button
Under the vivae law the turn shrinks with speed: let go of up to turn sharply."""

Events = Callable[[], Iterable[Any]]

__all__ = [
    "BACK",
    "FORWARD",
    "LEFT",
    "RIGHT",
    "STRAIGHT_DITHER",
    "action_for",
    "main",
    "play",
    "steering",
]


class Keyboard:
    """What the events have said so far: the keys held, and whether a reset or quit is asked.

    Keys held are followed from key-down and key-up events, as CarRacing does, rather than read
    from ``pygame.key.get_pressed()``, whose state posted events (a test's, a script's) never
    change. A window that loses the focus forgets them: their key-up goes elsewhere.
    """

    def __init__(self) -> None:
        self.held: set[int] = set()
        self.reset = False
        self.quit = False

    def read(self, events: Iterable[Any]) -> None:
        for event in events:
            if event.type == pygame.QUIT:
                self.quit = True
            elif event.type == pygame.KEYDOWN:
                if event.key == QUIT_KEY:
                    self.quit = True
                elif event.key == RESET_KEY:
                    self.reset = True
                else:
                    self.held.add(event.key)
            elif event.type == pygame.KEYUP:
                self.held.discard(event.key)
            elif event.type == pygame.WINDOWFOCUSLOST:
                self.held.clear()


def report(episode: int, info: dict[str, Any], steps: int, end: str) -> float:
    """Print an episode's fitness line; returns the fitness."""
    fitness = float(info["average_speed"])
    print(f"episode {episode}: average speed {fitness:.3f} over {steps} steps ({end})")
    return fitness


def play(
    env: gymnasium.Env, events: Events = pygame.event.get, seed: int | None = None
) -> list[float]:
    """Drive ``env`` from the keyboard until Esc or the window's close button.

    Each turn of the loop reads ``events()`` (pygame's queue, or a script's events), then steps
    the env once with the keys held (:func:`action_for`); an env made with
    ``render_mode="human"`` draws every step in its window, paced at its ``render_fps``. An
    episode ends on R, on quit, or when it truncates or terminates; a new one then starts
    (except on quit). An episode ended before its first step is not counted.

    Args:
        env: a ViVAE env (``gymnasium.make("ViVAE-Road-v0", render_mode="human", ...)``).
        events: what returns the events since its last call.
        seed: the first reset's seed (the later resets continue its generator).

    Returns:
        The fitness (``info["average_speed"]``) of each episode played, in order, as printed.
    """
    model = env.unwrapped
    assert isinstance(model, ViVAEEnv), "play drives a ViVAE env"
    control = model.config.control
    keyboard = Keyboard()
    fitnesses: list[float] = []
    _, info = env.reset(seed=seed)
    if pygame.display.get_init() and pygame.display.get_surface() is not None:
        pygame.display.set_caption("ViVAE: arrows or WASD drive, R resets, Esc quits")
    steps = 0
    while True:
        keyboard.read(events())
        end = "quit" if keyboard.quit else "reset" if keyboard.reset else None
        if end is None:
            action = action_for(keyboard.held, control, steps)
            _, _, terminated, truncated, info = env.step(action)
            steps += 1
            end = "collision" if terminated else "time up" if truncated else None
        if end is None:
            continue
        if steps:
            fitnesses.append(report(len(fitnesses) + 1, info, steps, end))
        if keyboard.quit:
            return fitnesses
        keyboard.reset = False
        _, info = env.reset()
        steps = 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m vivae_gym.play",
        description="Drive a ViVAE robot yourself in a pygame window: the arena, the robot,\n"
        "its sensors coloured by what they read (road dark, grass light) and the live\n"
        "average speed. Each episode's fitness (info['average_speed']) is printed when\n"
        "it ends: on R, on Esc, or when it truncates or terminates (a new one starts).",
        epilog=KEY_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--scenario",
        default="road",
        help=f"a bundled scenario ({', '.join(list_scenarios())}: vivae_gym.list_scenarios() "
        "lists them) or an Inkscape SVG file (default road)",
    )
    parser.add_argument(
        "--sensor-grid",
        nargs=2,
        type=int,
        default=(3, 5),
        metavar=("D", "A"),
        help="the sensor grid's distances and angles (default 3 5)",
    )
    parser.add_argument(
        "--control",
        default="vivae",
        metavar="|".join(CONTROL_LAWS),
        help="the control law: vivae (the original's: the turn has only a sign and shrinks "
        "with speed, no reverse) or differential (a plain differential drive) (default vivae)",
    )
    parser.add_argument("--seed", type=int, default=0, help="the first reset's seed (default 0)")
    parser.add_argument(
        "--max-steps",
        type=int,
        default=1000,
        help="steps before an episode truncates (default 1000, 16.7 s)",
    )
    parser.add_argument(
        "--terminate-on-collision",
        action="store_true",
        help="end an episode when the robot hits anything",
    )
    parser.add_argument(
        "--fps",
        type=float,
        default=60.0,
        help="steps (and frames) per second (default 60: real time, a step is 1/60 s)",
    )
    parser.add_argument(
        "--zoom",
        type=float,
        default=1.0,
        help="window px per arena px, >= 1 (default 1)",
    )
    return parser


def _window_options(fps: float, zoom: float) -> tuple[float, float]:
    """``--fps`` and ``--zoom`` as the env's window takes them, or a ValueError."""
    if not math.isfinite(fps) or fps <= 0:
        raise ValueError(f"--fps must be a positive number, got {fps:g}")
    if not math.isfinite(zoom) or zoom < 1:
        raise ValueError(f"--zoom must be a number >= 1 (window px per arena px), got {zoom:g}")
    return fps, zoom


def main(argv: Sequence[str | os.PathLike[str]] | None = None, events: Events | None = None) -> int:
    """The CLI. Returns 0 (1 if pygame fails, 130 on Ctrl-C); a bad argument exits with status
    2 and one line. ``events`` replaces pygame's queue (a script's keys, for tests)."""
    parser = _parser()
    args = parser.parse_args(None if argv is None else [os.fspath(a) for a in argv])
    try:
        check_seed(args.seed)
        fps, zoom = _window_options(args.fps, args.zoom)
        env = gymnasium.make(
            ENV_ID,
            render_mode="human",
            scenario=args.scenario,
            sensor_grid=tuple(args.sensor_grid),
            control=args.control,
            terminate_on_collision=args.terminate_on_collision,
            max_episode_steps=args.max_steps,
        )
        model = env.unwrapped
        assert isinstance(model, ViVAEEnv), "ViVAE-Road-v0 makes a ViVAEEnv"
        model.metadata = {**model.metadata, "render_fps": fps}  # this env's window only
        model.render_scale = zoom
    except (TypeError, ValueError) as exc:  # the env's own checks (ScenarioError included)
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    print(KEY_HELP)
    try:
        play(env, events or pygame.event.get, seed=args.seed)
    except pygame.error as exc:  # no display to open a window on, typically
        print(f"{parser.prog}: error: pygame: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    finally:
        env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
