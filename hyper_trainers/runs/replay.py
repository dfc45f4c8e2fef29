"""What replaying a run's controller needs, whatever kind of run made it, and one played episode
(behind ``hyper-train replay``; an evolution run's parts are :mod:`hyper_trainers.evolution.replay`,
PPO's :mod:`hyper_trainers.baselines.ppo.replay`).

By default the controller replays the very episodes it was scored on, so the printed fitness
equals the logged one.
``--seed S`` plays fresh episodes S, S+1, … instead. ``--video FILE.gif`` (or ``.mp4`` when an
ffmpeg encoder is installed) records the first episode from the env's ``rgb_array`` rendering;
``--render human`` shows it in a window. PPO runs (``model.zip``) replay the same way.
A team run (``env.robots=all``) replays in its team vector env of one arena, every robot driven
by its own copy of the network, and its video or window shows every robot (the first in red).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from hyper_trainers.core.fitness import FITNESS_BUILTINS, played_fitness
from hyper_trainers.core.network import NetworkParams
from hyper_trainers.runs.saved import (
    ReplayError,
)
from hyper_trainers.runs.video import FrameRecorder

PROG = "hyper-train replay"

#: An action function: one observation → one action (the policy's state lives in the closure).
Policy = Callable[[Any], Any]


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


@dataclass(frozen=True)
class ReplayParts:
    """What replaying a run's controller needs, whatever kind of run made it.

    Attributes:
        controller: the controller as the run folder records it.
        make_env: a render mode (or None) → the env to play an episode in.
        make_policy: → a fresh policy and its reset.
        measure: the run's fitness measure.
        max_steps: the run's episode cap.
        scored: episode seeds → their fitness through the training code path (the logged
            numbers, bit for bit), if the run kind has one (None: PPO plays its episodes).
        make_batch_policy: n → a fresh policy for n envs of a vector env (a batch of n
            observations → n actions; a team run's: n arenas of its robots) and its reset.
    """

    controller: Controller
    make_env: Callable[[str | None], gym.Env | gym.vector.VectorEnv]
    make_policy: Callable[[], tuple[Policy, Callable[[], None]]]
    measure: str
    max_steps: int | None
    scored: Callable[[Sequence[int]], np.ndarray] | None = None
    make_batch_policy: Callable[[int], tuple[Policy, Callable[[], None]]] | None = None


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
    recorder: FrameRecorder | None = None,
) -> tuple[float, int, list[np.ndarray]]:
    """One episode: (fitness, length, frames if ``record``: every one, or those ``recorder``
    keeps). ``env`` may be a team's vector env of one arena (its robots end together)."""
    # a recorder exactly when recording (one that keeps every frame unless given)
    recorder = (FrameRecorder(1) if recorder is None else recorder) if record else None
    obs, info = env.reset(seed=int(seed))
    if recorder is not None:
        recorder.add(_frame(env))
    returns: Any = 0.0  # summed step by step, as the rollout sums (a team's: per robot)
    steps, done = 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(act(obs))
        returns = returns + np.asarray(reward, dtype=np.float64)
        steps += 1
        if recorder is not None:
            recorder.add(_frame(env))
        done = bool(np.any(terminated) or np.any(truncated))
        done = done or (max_steps is not None and steps >= max_steps)
    frames = recorder.frames()[0] if recorder is not None else []
    return played_fitness(measure, returns, steps, info), steps, frames


__all__ = [
    "Controller",
    "FITNESS_BUILTINS",
    "Policy",
    "ReplayError",
    "ReplayParts",
    "play",
]
