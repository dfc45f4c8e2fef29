"""``hyper-train replay DIR``: run a run's best (or a chosen generation's) controller again.

By default the controller replays the very episodes it was scored on (episode seeds derived from
the run seed, its generation and its index in that generation, see :mod:`hyper_trainers.rollout`),
through the same rollout code as training, so the printed fitness equals the logged one.
``--seed S`` plays fresh episodes S, S+1, … instead. ``--video FILE.gif`` (or ``.mp4`` when an
ffmpeg encoder is installed) records the first episode from the env's ``rgb_array`` rendering;
``--render human`` shows it in a window. PPO runs (``model.zip``) replay the same way.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hyper_trainers.envs import resolve_spec
from hyper_trainers.network import BatchedNetwork, NetworkParams
from hyper_trainers.rollout import FITNESS_BUILTINS, Rollout, RolloutSpec, generation_seed

PROG = "hyper-train replay"

#: An action function: one observation → one action (the policy's state lives in the closure).
Policy = Callable[[Any], Any]


class ReplayError(Exception):
    """Bad input to replay, reported in one line with exit status 2."""


@dataclass(frozen=True)
class Controller:
    """What a run folder says about one controller.

    Attributes:
        fitness: the logged fitness (None if not finite).
        generation: the generation (PPO: the evaluation index) it was scored in.
        seeds: the episode seeds of its logged score.
        params: its network (None for PPO).
    """

    fitness: float | None
    generation: int
    seeds: tuple[int, ...]
    params: NetworkParams | None = None


def read_json(path: Path) -> dict[str, Any]:
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ReplayError(f"'{path}' does not exist (is this a hyper-train run folder?)") from None
    except (OSError, json.JSONDecodeError) as error:
        raise ReplayError(f"cannot read '{path}': {error}") from None


def run_config(folder: Path) -> dict[str, Any]:
    """The resolved config of a run (``config.json``'s ``config``)."""
    saved = read_json(Path(folder) / "config.json")
    if saved.get("package") != "vivae-hyper" or not isinstance(saved.get("config"), dict):
        raise ReplayError(f"'{Path(folder) / 'config.json'}' is not a hyper-train run's config")
    return saved["config"]


def is_ppo(config: dict[str, Any]) -> bool:
    return config.get("algorithm", {}).get("name") == "ppo"


def load_prepared(folder: Path) -> Any:
    """The run's parts rebuilt from ``config.json`` (env spec, adapter, algorithm)."""
    from hyper_trainers.experiment import prepare
    from hyper_trainers.train_config import TrainConfig

    config = run_config(folder)
    return prepare(TrainConfig.from_dict({**config, "out": str(folder)}))


def load_controller(folder: Path, prepared: Any, generation: int | None = None) -> Controller:
    """The best controller so far, or generation ``generation``'s best."""
    folder = Path(folder)
    config = prepared.config
    episodes = config.env.episodes
    if generation is None:
        best = read_json(folder / "best.json")
        net = best["network"]
        params = NetworkParams(
            np.array(net["w_in"], float), np.array(net["w_rec"], float), np.array(net["bias"])
        )
    else:
        best = read_json(folder / "generations" / f"{generation:06d}.json")
        algorithm = prepared.algorithm
        try:
            genotype = algorithm.genotype_from_json(best["genotype"])
        except NotImplementedError as error:
            raise ReplayError(f"--generation: {error}") from None
        params = algorithm.encoding.decode([genotype], prepared.adapter.substrate)
    g, index = int(best["generation"]), int(best.get("index", 0))
    base = generation_seed(config.seed, g) + index * episodes
    return Controller(best["fitness"], g, tuple(range(base, base + episodes)), params)


def network_policy(params: NetworkParams, spec: RolloutSpec) -> tuple[Policy, Callable[[], None]]:
    """A single-env policy for one network, and its reset."""
    net = BatchedNetwork(params, 1, spec.activation, spec.adapter.substrate.activation_steps)
    outputs = spec.adapter.substrate.output_selector

    def act(obs: Any) -> Any:
        inputs = spec.adapter.observation(np.asarray(obs)[None]).reshape(1, 1, -1)
        state = net.step(inputs)
        return spec.adapter.action(state[..., outputs].reshape(1, -1), spec.activation)[0]

    return act, net.reset


def episode_fitness(measure: str, rewards: list[float], info: dict[str, Any]) -> float:
    """An episode's fitness as the run measures it (``return``, ``mean_reward`` or info key)."""
    total = float(np.sum(rewards))
    if measure == "return":
        return total
    if measure == "mean_reward":
        return total / max(len(rewards), 1)
    return float(info[measure])


def play(
    env: gym.Env,
    act: Policy,
    seed: int,
    measure: str,
    record: bool = False,
    max_steps: int | None = None,
) -> tuple[float, int, list[np.ndarray]]:
    """One episode: (fitness, length, frames if ``record``)."""
    obs, info = env.reset(seed=int(seed))
    frames = [env.render()] if record else []
    rewards: list[float] = []
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(act(obs))
        rewards.append(float(reward))
        if record:
            frames.append(env.render())
        done = terminated or truncated or (max_steps is not None and len(rewards) >= max_steps)
    return episode_fitness(measure, rewards, info), len(rewards), frames


def check_video(path: Path) -> None:
    """Refuse a video file this machine cannot write, before any episode is played."""
    suffix = Path(path).suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ReplayError(f"--video: unknown format '{suffix}'; use .gif or .mp4")
    if suffix == ".mp4":
        try:
            import imageio.v2  # noqa: F401
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise ReplayError(
                "MP4 needs an ffmpeg encoder: pip install imageio imageio-ffmpeg (or write .gif)"
            ) from None


def write_video(path: Path, frames: Sequence[np.ndarray], fps: float) -> Path:
    """A GIF (Pillow) or an MP4 (imageio with its ffmpeg plugin) of ``frames`` (H, W, 3)."""
    path = Path(path)
    check_video(path)
    suffix = path.suffix.lower()
    if suffix == ".gif":
        from PIL import Image

        images = [Image.fromarray(np.asarray(f, np.uint8)) for f in frames]
        images[0].save(
            path,
            save_all=True,
            append_images=images[1:],
            duration=max(20, round(1000 / fps)),
            loop=0,
            optimize=False,
        )
        return path
    import imageio.v2 as imageio

    imageio.mimsave(path, list(frames), fps=fps, macro_block_size=1)
    return path


def build_parser() -> argparse.ArgumentParser:
    from hyper_trainers.cli import _Parser

    parser = _Parser(
        prog=PROG,
        description="Replay a run's best controller (or a generation's): print its fitness, "
        "optionally render it or record a video.",
    )
    parser.add_argument("folder", metavar="DIR", help="a hyper-train run folder")
    parser.add_argument(
        "--generation", type=int, metavar="G", help="replay generation G's best instead"
    )
    parser.add_argument(
        "--episodes", type=int, metavar="K", help="episodes (default: those it was scored on)"
    )
    parser.add_argument(
        "--seed", type=int, metavar="S", help="play fresh episodes with seeds S, S+1, …"
    )
    parser.add_argument("--render", choices=["human"], help="show the first episode in a window")
    parser.add_argument(
        "--video", metavar="FILE", help="record the first episode as .gif (or .mp4 with ffmpeg)"
    )
    parser.add_argument(
        "--frame-skip",
        type=int,
        default=0,
        metavar="N",
        help="keep every N-th frame in the video (default: at most 300 frames)",
    )
    parser.add_argument("--fps", type=float, default=30.0, help="video frame rate (30)")
    return parser


def _seeds(args: argparse.Namespace, logged: tuple[int, ...]) -> tuple[int, ...]:
    if args.episodes is not None and args.episodes < 1:
        raise ReplayError(f"--episodes must be at least 1, got {args.episodes}")
    if args.seed is None:
        k = len(logged) if args.episodes is None else args.episodes
        if k > len(logged):  # more than it was scored on: continue the same seed sequence
            return tuple(range(logged[0], logged[0] + k))
        return logged[:k]
    return tuple(range(args.seed, args.seed + (args.episodes or 1)))


def main(argv: Sequence[str]) -> int:
    from hyper_trainers.cli import UsageError, _fail
    from hyper_trainers.envs import EnvError
    from hyper_trainers.typed_config import ConfigError

    try:
        args = build_parser().parse_args(list(argv))
        if args.video is not None:
            check_video(Path(args.video))
        folder = Path(args.folder)
        config = run_config(folder)
        if is_ppo(config):
            from hyper_trainers import ppo

            if args.generation is not None:
                raise ReplayError("--generation: a PPO run keeps its best and final model only")
            controller, make_env, make_policy, measure, max_steps = ppo.replay_parts(folder)
            seeds = _seeds(args, controller.seeds)
            env_fitness = None
        else:
            prepared = load_prepared(folder)
            controller = load_controller(folder, prepared, args.generation)
            spec: RolloutSpec = prepared.spec
            measure, max_steps = spec.fitness, spec.max_steps
            seeds = _seeds(args, controller.seeds)
            env_id, kwargs = spec.env_id, dict(spec.env_kwargs)

            def make_env(render_mode: str | None) -> gym.Env:
                return gym.make(resolve_spec(env_id).id, render_mode=render_mode, **kwargs)

            def make_policy() -> tuple[Policy, Callable[[], None]]:
                return network_policy(controller.params, spec)

            # the training code path: the logged fitness, bit for bit
            rollout = Rollout()
            try:
                one = replace(spec, episodes=1)
                env_fitness = np.array(
                    [rollout.run(one, controller.params, s).fitness[0] for s in seeds]
                )
            finally:
                rollout.close()
        if args.render and args.video:
            raise ReplayError("choose --render human or --video, not both")
        if args.frame_skip < 0 or not args.fps > 0:
            raise ReplayError("--frame-skip must be >= 0 and --fps positive")
    except (ReplayError, UsageError, ConfigError, EnvError, ValueError) as error:
        return _fail(str(error), 2)

    per_episode: list[float] = []
    frames: list[np.ndarray] = []
    for i, seed in enumerate(seeds):
        record = i == 0 and (args.video is not None or args.render is not None)
        if env_fitness is not None and not record:
            per_episode.append(float(env_fitness[i]))
            continue
        mode = args.render if args.render else ("rgb_array" if args.video else None)
        env = make_env(mode)
        try:
            act, reset = make_policy()
            reset()
            fitness, _, episode_frames = play(
                env, act, seed, measure, record=args.video is not None, max_steps=max_steps
            )
        finally:
            env.close()
        if env_fitness is not None and not np.isclose(fitness, env_fitness[i], 1e-9, 1e-12):
            print(
                f"{PROG}: note: the rendered episode scored {fitness:.6g}, the vector env "
                f"{env_fitness[i]:.6g}",
                file=sys.stderr,
            )
            fitness = float(env_fitness[i])
        per_episode.append(fitness)
        frames = episode_frames
    mean = float(np.mean(per_episode))
    which = "best" if args.generation is None else f"generation {args.generation}'s best"
    # full precision (repr): the replay reproduces the logged number exactly, so show all of it
    logged = "n/a" if controller.fitness is None else repr(float(controller.fitness))
    seeds_text = ", ".join(map(str, seeds)) if len(seeds) <= 5 else f"{seeds[0]}…{seeds[-1]}"
    print(
        f"{which} controller (generation {controller.generation}): fitness {mean!r} over "
        f"{len(seeds)} episode(s) (seeds {seeds_text}); logged {logged}"
    )
    if len(per_episode) > 1:
        print("  per episode: " + ", ".join(repr(f) for f in per_episode))
    if args.video is not None:
        if not frames or frames[0] is None:
            return _fail("the env rendered no rgb_array frames", 1)
        skip = args.frame_skip or max(1, int(np.ceil(len(frames) / 300)))
        kept = frames[::skip]
        if len(frames) > 1 and kept[-1] is not frames[-1]:
            kept.append(frames[-1])  # always show where the episode ended
        try:
            path = write_video(Path(args.video), kept, args.fps)
        except ReplayError as error:
            return _fail(str(error), 2)
        print(f"video {path} ({len(kept)} frames, every {skip}. of {len(frames)})")
    return 0


__all__ = ["Controller", "FITNESS_BUILTINS", "load_controller", "main", "play", "write_video"]
