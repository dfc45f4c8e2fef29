"""An episode's fitness from what the episode gathered: the one definition every scorer uses.

The rollout (training), replay's ``play``, the study's behaviour measures and PPO's evaluation
all score episodes here, so that a number is the same bits whichever of them produced it. A
measure (``env.fitness``) is one of :data:`FITNESS_BUILTINS` or an ``info`` key:

* ``return``: the undiscounted return;
* ``mean_reward``: return / length (at least one step);
* an info key: the key's value at the episode's last step (ViVAE: ``average_speed``).

A team's episode (R robots in one arena) is scored per robot, then averaged over its robots.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from hyper_trainers.core.traits import env_traits
from hyper_trainers.core.typed_config import ConfigError

#: the measures computed from the rewards; any other is an ``info`` key
FITNESS_BUILTINS = ("return", "mean_reward")


def info_key(measure: str) -> str | None:
    """The ``info`` key ``measure`` reads, or None for a built-in measure."""
    return None if measure in FITNESS_BUILTINS else measure


def episode_fitness(
    measure: str,
    returns: np.ndarray,
    lengths: np.ndarray,
    info_values: np.ndarray | None = None,
) -> np.ndarray:
    """Per-episode fitness of episodes of R robots each (R = 1: one robot).

    Args:
        measure: ``return``, ``mean_reward`` or an info key.
        returns: ``(..., R)`` each robot's undiscounted return, the last axis an episode's
            robots.
        lengths: ``(..., R)`` each robot's steps.
        info_values: ``(..., R)`` each robot's value of the info key at its last step (needed
            for an info-key measure only).

    Returns:
        ``(...)`` each episode's fitness: the mean over its robots of each robot's measure.

    Raises:
        KeyError: an info-key measure without ``info_values``.
    """
    if measure == "return":
        per_robot = np.asarray(returns)
    elif measure == "mean_reward":
        per_robot = np.asarray(returns) / np.maximum(lengths, 1)
    elif info_values is None:
        raise KeyError(f"fitness info key '{measure}' has no values")
    else:
        per_robot = np.asarray(info_values)
    if per_robot.shape[-1] == 1:  # one robot: its own measure (a mean would turn -0.0 into 0.0)
        return per_robot[..., 0]
    return per_robot.mean(axis=-1)


def played_fitness(measure: str, returns: Any, length: int, info: Mapping[str, Any]) -> float:
    """The fitness of one played episode: its robots' returns (a number, or one per robot of a
    team), its length and its last step's ``info`` (a value, or one per robot, per key), scored
    by :func:`episode_fitness`.

    Raises:
        KeyError: an info-key measure the info does not hold.
    """
    returns = np.asarray(returns, dtype=np.float64).reshape(1, -1)
    lengths = np.full(returns.shape, length, dtype=np.int64)
    key = info_key(measure)
    values = None
    if key is not None:
        if key not in info:
            raise KeyError(f"fitness info key '{key}' is not in the episode's info")
        values = np.asarray(info[key], dtype=np.float64).reshape(1, -1)
    return float(episode_fitness(measure, returns, lengths, values)[0])


__all__ = [
    "FITNESS_BUILTINS",
    "check_fitness",
    "episode_fitness",
    "info_key",
    "played_fitness",
    "reported_keys",
    "resolve_measures",
]


def reported_keys(env: Any) -> set[str]:
    """The info keys ``env`` reports at its reset (seed 0) or after one step."""
    _, info = env.reset(seed=0)
    _, _, _, _, step_info = env.step(env.action_space.sample())
    return {*map(str, info), *map(str, step_info)}


def check_fitness(env: Any, fitness: str, keys: set[str] | None = None) -> None:
    """An info-key fitness must be reported by the env (checked after one step, before a run
    starts; ``keys``: its :func:`reported_keys` if known): ConfigError naming why, when the env
    says (its ``absent_info`` trait), else the keys it reports."""
    if fitness in FITNESS_BUILTINS:
        return
    reason = env_traits(env).absent_info.get(fitness)
    if reason is not None:
        raise ConfigError(f"env.fitness '{fitness}' is not reported by this env: {reason}")
    keys = reported_keys(env) if keys is None else keys
    if fitness not in keys:
        shown = ", ".join(sorted(keys)) or "none"
        raise ConfigError(
            f"env.fitness '{fitness}' is neither {' nor '.join(FITNESS_BUILTINS)} nor an info key "
            f"of the env (its info keys: {shown})"
        )


def resolve_measures(
    env: Any,
    measures: tuple[str, ...] | None,
    defaults: tuple[str, ...],
    keys: set[str] | None = None,
) -> tuple[str, ...]:
    """The measures a run reports: ``measures`` if given, each reported by ``env`` (else a
    ConfigError naming it and the keys it reports), or those of ``defaults`` that it reports
    (``keys``: its :func:`reported_keys` if known)."""
    wanted = defaults if measures is None else measures
    if all(m in FITNESS_BUILTINS for m in wanted):
        return tuple(wanted)
    keys = reported_keys(env) if keys is None else keys
    if measures is None:
        return tuple(m for m in defaults if m in FITNESS_BUILTINS or m in keys)
    missing = [m for m in measures if m not in FITNESS_BUILTINS and m not in keys]
    if missing:
        shown = ", ".join(sorted(keys)) or "none"
        raise ConfigError(
            f"env.measures: '{missing[0]}' is neither {' nor '.join(FITNESS_BUILTINS)} nor an "
            f"info key of the env (its info keys: {shown})"
        )
    return measures
