"""``hyper-train replay DIR``: replay a run's best (or a chosen generation's) controller, print
its fitness, optionally render it or record a video (:mod:`hyper_trainers.runs.replay`)."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hyper_trainers.cli.parser import (
    Parser,
    UsageError,
    check_output,
    fail,
    integer,
    integers,
    number,
    text,
)
from hyper_trainers.core.envs import EnvError
from hyper_trainers.core.limits import count
from hyper_trainers.core.typed_config import ConfigError, from_dict
from hyper_trainers.runs.config import HeldoutSet
from hyper_trainers.runs.plots import PlotError, read_metrics
from hyper_trainers.runs.replay import Controller, play
from hyper_trainers.runs.saved import ReplayError, RunFolderError, run_config
from hyper_trainers.runs.video import VIDEO_FRAMES, FrameRecorder, check_video, write_video
from hyper_trainers.training import run_kind_of

PROG = "hyper-train replay"
#: the most episodes one replay plays (one after the other; each is a whole rollout)
MAX_EPISODES = 100_000
#: the largest episode seed: the rollout's seeds are 31-bit (envs may store them in an int32)
MAX_SEED = 2**31 - 1
#: the most start poses or tracks one --starts or --tracks lists
MAX_LISTED = 10_000
#: the scenario --tracks plays (vivae_gym's generated tracks, one per track_seed)
PROCEDURAL = "procedural"
#: the largest --frame-skip (beyond any episode length: first and last frame only)
MAX_FRAME_SKIP = 1_000_000
#: the largest --fps (GIF frames last at least 20 ms; video players do not go beyond this)
MAX_FPS = 1000.0


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog=PROG,
        description="Replay a run's best controller (or a generation's): print its fitness, "
        "optionally render it or record a video.",
    )
    parser.add_argument("folder", metavar="DIR", help="a hyper-train run folder")
    parser.add_argument(
        "--generation",
        type=integer(0, MAX_SEED),
        metavar="G",
        help="replay generation G's best instead",
    )
    parser.add_argument(
        "--episodes",
        type=integer(1, MAX_EPISODES),
        metavar="K",
        help=f"episodes (default: those it was scored on; at most {count(MAX_EPISODES)})",
    )
    parser.add_argument(
        "--seed",
        type=integer(0, MAX_SEED),
        metavar="S",
        help="play fresh episodes with seeds S, S+1, … (up to 2**31 - 1)",
    )
    parser.add_argument(
        "--starts",
        type=integers(0, MAX_SEED, MAX_LISTED),
        metavar="I,J,…",
        help="play from these start poses instead (env kwarg start=[I, J, …]; one episode each)",
    )
    parser.add_argument(
        "--tracks",
        type=integers(0, MAX_SEED, MAX_LISTED),
        metavar="T,U,…",
        help="play on these procedural tracks instead (scenario=procedural, track_seed=[T, U, "
        "…]; one episode each)",
    )
    parser.add_argument(
        "--heldout",
        type=text(100),
        metavar="NAME",
        help="play the episodes of the run's held-out set NAME instead (its config's heldout)",
    )
    parser.add_argument("--render", choices=["human"], help="show the first episode in a window")
    parser.add_argument(
        "--video", metavar="FILE", help="record the first episode as .gif (or .mp4 with ffmpeg)"
    )
    parser.add_argument(
        "--frame-skip",
        type=integer(0, MAX_FRAME_SKIP),
        default=0,
        metavar="N",
        help=f"keep every N-th frame in the video (default: at most {VIDEO_FRAMES} frames)",
    )
    parser.add_argument(
        "--fps",
        type=number(0.0, MAX_FPS, open_low=True),
        default=30.0,
        help=f"video frame rate (30; at most {MAX_FPS:g})",
    )
    return parser


class _Window(gym.vector.VectorWrapper):
    """Shows a team vector env's first frame (its whole arena) in a pygame window as it resets
    and steps, since the team env renders ``rgb_array`` only."""

    def __init__(self, env: gym.vector.VectorEnv) -> None:
        super().__init__(env)
        self._fps = float(env.metadata.get("render_fps", 30))
        self._screen: Any = None
        self._clock: Any = None

    def reset(self, **kwargs: Any) -> Any:
        result = self.env.reset(**kwargs)
        self._show()
        return result

    def step(self, actions: Any) -> Any:
        result = self.env.step(actions)
        self._show()
        return result

    def _show(self) -> None:
        import pygame

        frames = self.env.render()
        assert frames is not None, "the team env renders rgb_array"
        frame = np.asarray(frames[0])
        if self._screen is None:
            pygame.display.init()
            pygame.display.set_caption(PROG)
            self._screen = pygame.display.set_mode(frame.shape[1::-1])
            self._clock = pygame.time.Clock()
        pygame.event.pump()
        pygame.surfarray.blit_array(self._screen, frame.swapaxes(0, 1))
        pygame.display.flip()
        self._clock.tick(self._fps)

    def close(self, **kwargs: Any) -> None:
        if self._screen is not None:
            import pygame

            pygame.display.quit()
            self._screen = None
        self.env.close(**kwargs)


def _seeds(args: argparse.Namespace, logged: tuple[int, ...]) -> tuple[int, ...]:
    if args.seed is None:
        k = len(logged) if args.episodes is None else args.episodes
        if k > len(logged):  # more than it was scored on: continue the same seed sequence
            return tuple(range(logged[0], logged[0] + k))
        return logged[:k]
    return tuple(range(args.seed, args.seed + (args.episodes or 1)))


def replay_episodes(
    starts: Sequence[int] | None, tracks: Sequence[int] | None
) -> HeldoutSet | None:
    """The episodes ``--starts`` and ``--tracks`` ask for: the env kwargs ``start=[…]`` and
    ``scenario="procedural", track_seed=[…]``, the episode seeded s starting from the
    ``s % len``-th pose on the ``s % len``-th track, seeds 0, 1, … as many as it takes to drive
    every one (their least common multiple when both are given); None without either."""
    kwargs: dict[str, Any] = {}
    if starts:
        kwargs["start"] = list(starts)
    if tracks:
        kwargs.update(scenario=PROCEDURAL, track_seed=list(tracks))
    if not kwargs:
        return None
    episodes = math.lcm(len(starts or ()) or 1, len(tracks or ()) or 1)
    if episodes > MAX_EPISODES:
        raise ReplayError(
            f"--starts and --tracks: {count(episodes)} episodes to drive every pair, above "
            f"the limit of {count(MAX_EPISODES)}"
        )
    return HeldoutSet(env_kwargs=kwargs, episodes=episodes)


def heldout_episodes(folder: Path, name: str) -> HeldoutSet:
    """The run's held-out set ``name`` (``--heldout NAME``), as its config.json holds it."""
    sets = run_config(folder).get("heldout") or {}
    if not isinstance(sets, dict) or name not in sets:
        have = ", ".join(sorted(map(str, sets))) if isinstance(sets, dict) and sets else "none"
        raise ReplayError(f"--heldout {name}: the run has no such held-out set (it has {have})")
    try:
        return from_dict(HeldoutSet, sets[name], where=f"heldout.{name}.")
    except ConfigError as error:
        raise ReplayError(f"'{Path(folder) / 'config.json'}': {error}") from None


def _episodes(args: argparse.Namespace) -> HeldoutSet | None:
    if args.heldout is not None:
        return heldout_episodes(Path(args.folder), args.heldout)
    return replay_episodes(args.starts, args.tracks)


def logged_heldout(args: argparse.Namespace, generation: int) -> float | None:
    """metrics.csv's ``heldout_NAME_best`` of ``generation`` (its best's score on the held-out
    set ``--heldout NAME``), None where the file has none."""
    column = f"heldout_{args.heldout}_best"
    try:
        logged = read_metrics(Path(args.folder), (column,))
    except PlotError:
        return None
    values = logged.get(column)
    if values is None or generation >= len(values) or not np.isfinite(values[generation]):
        return None
    return float(values[generation])


def _check_flags(args: argparse.Namespace) -> None:
    """The flags that go together, and the video's path, before the run is read."""
    if args.render and args.video:
        raise ReplayError("choose --render human or --video, not both")
    if args.heldout is not None and (args.starts or args.tracks):
        raise ReplayError("choose --heldout NAME or --starts/--tracks, not both")
    if args.seed is not None and args.seed + (args.episodes or 1) - 1 > MAX_SEED:
        raise ReplayError(
            f"--seed {args.seed} --episodes {args.episodes or 1}: the last episode seed "
            f"would be above the limit of {count(MAX_SEED)}"
        )
    if args.video is not None:
        check_video(Path(args.video))
        check_output(Path(args.video))


def main(argv: Sequence[str]) -> int:
    try:
        args = build_parser().parse_args(list(argv))
        _check_flags(args)
        episodes = _episodes(args)
        kind = run_kind_of(Path(args.folder))
        parts = kind.replay(Path(args.folder), args.generation, episodes)
        seeds = _seeds(args, parts.controller.seeds)
        # the training code path: the logged fitness, bit for bit
        env_fitness = None if parts.scored is None else parts.scored(seeds)
    except (RunFolderError, UsageError, ConfigError, EnvError, ValueError) as error:
        return fail(str(error), 2)

    per_episode: list[float] = []
    recorder = FrameRecorder(args.frame_skip)
    for i, seed in enumerate(seeds):
        record = i == 0 and (args.video is not None or args.render is not None)
        if env_fitness is not None and not record:
            per_episode.append(float(env_fitness[i]))
            continue
        mode = args.render if args.render else ("rgb_array" if args.video else None)
        env = parts.make_env(mode)
        if mode == "human" and isinstance(env, gym.vector.VectorEnv):
            env = _Window(env)  # a team's vector env renders rgb_array only
        try:
            act, reset = parts.make_policy()
            reset()
            fitness, _, _ = play(
                env,
                act,
                seed,
                parts.measure,
                record=args.video is not None,
                max_steps=parts.max_steps,
                recorder=recorder,
            )
        except ReplayError as error:  # the video would not fit in memory
            return fail(str(error), 2)
        finally:
            env.close()
        if env_fitness is not None:
            # The training path's number is the run's (a close-but-not-equal rendered score was
            # printed before, differing from the logged fitness in the last digit).
            if not np.isclose(fitness, env_fitness[i], 1e-9, 1e-12):
                print(
                    f"{PROG}: note: the rendered episode scored {fitness:.6g}, the vector env "
                    f"{env_fitness[i]:.6g}",
                    file=sys.stderr,
                )
            fitness = float(env_fitness[i])
        per_episode.append(fitness)
    controller = parts.controller
    if args.heldout is not None:  # the held-out score metrics.csv logged for it
        controller = replace(controller, fitness=logged_heldout(args, controller.generation))
    _print_fitness(args, controller, seeds, per_episode)
    if args.video is not None:
        return _write_video(Path(args.video), recorder, args.fps)
    return 0


def _print_fitness(
    args: argparse.Namespace,
    controller: Controller,
    seeds: Sequence[int],
    per_episode: list[float],
) -> None:
    """The mean fitness over the episodes beside the logged one, both in full (the replay
    reproduces the logged number exactly, so all of it is shown), and each episode's."""
    mean = float(np.mean(per_episode))
    which = "best" if args.generation is None else f"generation {args.generation}'s best"
    logged = "n/a" if controller.fitness is None else repr(float(controller.fitness))
    seeds_text = ", ".join(map(str, seeds)) if len(seeds) <= 5 else f"{seeds[0]}…{seeds[-1]}"
    print(
        f"{which} controller (generation {controller.generation}): fitness {mean!r} over "
        f"{len(seeds)} episode(s) (seeds {seeds_text}); logged {logged}"
    )
    if len(per_episode) > 1:
        print("  per episode: " + ", ".join(repr(f) for f in per_episode))


def _write_video(path: Path, recorder: FrameRecorder, fps: float) -> int:
    """The recorded episode's frames as ``path``: 0 written, 1 no frames or the folder gone, 2
    a video the writer refuses."""
    kept, skip = recorder.frames()
    if not kept or kept[0] is None:
        return fail("the env rendered no rgb_array frames", 1)
    try:
        written = write_video(path, kept, fps)
    except ReplayError as error:
        return fail(str(error), 2)
    except OSError as error:  # the folder went away while the episode played
        return fail(f"cannot write the video: {error}", 1)
    print(f"video {written} ({len(kept)} frames, every {skip}. of {recorder.seen})")
    return 0
