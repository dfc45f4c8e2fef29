"""Run a run's best (or a chosen generation's) controller again (behind ``hyper-train replay``).

By default the controller replays the very episodes it was scored on (episode seeds derived from
the run seed, its generation and its index in that generation, see
:mod:`hyper_trainers.core.rollout`), through the same rollout code as training, so the printed
fitness equals the logged one.
``--seed S`` plays fresh episodes S, S+1, … instead. ``--video FILE.gif`` (or ``.mp4`` when an
ffmpeg encoder is installed) records the first episode from the env's ``rgb_array`` rendering;
``--render human`` shows it in a window. PPO runs (``model.zip``) replay the same way.
A team run (``env.robots=all``) replays in its team vector env of one arena, every robot driven
by its own copy of the network, and its video or window shows every robot (the first in red).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hyper_trainers.core import untrusted
from hyper_trainers.core.network import BatchedNetwork, NetworkParams
from hyper_trainers.core.rollout import FITNESS_BUILTINS, RolloutSpec, generation_seed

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
        data = untrusted.load_path(path)
    except FileNotFoundError:
        raise ReplayError(f"'{path}' does not exist (is this a hyper-train run folder?)") from None
    except (OSError, untrusted.UntrustedInputError) as error:
        raise ReplayError(f"cannot read '{path}': {error}") from None
    if not isinstance(data, dict):
        raise ReplayError(f"'{path}' does not hold a JSON object")
    return data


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
    from hyper_trainers.runs.config import TrainConfig
    from hyper_trainers.runs.experiment import prepare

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
    """A single-env policy for one network, and its reset; for a team (``spec.team_size = R >
    1``) a policy for the R robots of one arena (R observations → R actions), one recurrent
    state per robot."""
    team = spec.team_size
    net = BatchedNetwork(params, team, spec.activation, spec.adapter.substrate.activation_steps)
    outputs = spec.adapter.substrate.output_selector

    def act(obs: Any) -> Any:
        batch = np.asarray(obs) if team > 1 else np.asarray(obs)[None]
        state = net.step(spec.adapter.observation(batch).reshape(1, team, -1))
        actions = spec.adapter.action(state[..., outputs].reshape(team, -1), spec.activation)
        return actions if team > 1 else actions[0]

    return act, net.reset


def episode_fitness(measure: str, rewards: list[Any], info: dict[str, Any]) -> float:
    """An episode's fitness as the run measures it (``return``, ``mean_reward`` or info key);
    a team's (rewards and info values per robot) is the mean over its robots."""
    total = float(np.mean(np.sum(rewards, axis=0)))
    if measure == "return":
        return total
    if measure == "mean_reward":
        return total / max(len(rewards), 1)
    return float(np.mean(info[measure]))


def _frame(env: gym.Env | gym.vector.VectorEnv) -> Any:
    """The env's frame; a (team) vector env's first sub-env's, which shows its whole arena."""
    frame = env.render()
    return frame[0] if isinstance(frame, tuple) else frame


def play(
    env: gym.Env | gym.vector.VectorEnv,
    act: Policy,
    seed: int,
    measure: str,
    record: bool = False,
    max_steps: int | None = None,
) -> tuple[float, int, list[np.ndarray]]:
    """One episode: (fitness, length, frames if ``record``). ``env`` may be a team's vector env
    of one arena (its robots end together)."""
    obs, info = env.reset(seed=int(seed))
    frames = [_frame(env)] if record else []
    rewards: list[Any] = []
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(act(obs))
        rewards.append(np.asarray(reward, dtype=float))
        if record:
            frames.append(_frame(env))
        done = bool(np.any(terminated) or np.any(truncated))
        done = done or (max_steps is not None and len(rewards) >= max_steps)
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


__all__ = [
    "Controller",
    "FITNESS_BUILTINS",
    "ReplayError",
    "load_controller",
    "load_prepared",
    "network_policy",
    "play",
    "write_video",
]
