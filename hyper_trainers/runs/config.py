"""The config every kind of run shares: its env section and its loggers (the evolution run's
whole config is :mod:`hyper_trainers.evolution.config`, PPO's :mod:`hyper_trainers.baselines.ppo`).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from hyper_trainers.core.bounds import MAX_EPISODE_STEPS, MAX_EPISODES, at_most
from hyper_trainers.core.callbacks import LOGGERS
from hyper_trainers.core.typed_config import ConfigError


def check_logger_names(names: tuple[str, ...]) -> None:
    """``log``: known logger names, each once (their packages are checked when a run opens)."""
    unknown = [name for name in names if name not in LOGGERS]
    if unknown:
        raise ConfigError(f"log: unknown logger '{unknown[0]}'; choose from {', '.join(LOGGERS)}")
    if len(set(names)) != len(names):
        raise ConfigError(f"log: a logger named twice in {list(names)}")


def at_least(key: str, value: int | None, low: int) -> None:
    if value is not None and value < low:
        raise ConfigError(f"{key} must be at least {low}, got {value}")


@dataclass(frozen=True)
class EnvConfig:
    """Attributes:
    id: Gymnasium id; ``module:EnvId`` imports ``module`` first.
    kwargs: keyword arguments for ``gymnasium.make``.
    episodes: episodes per individual, averaged.
    fitness: ``return``, ``mean_reward`` or an info key; None = the env's default (ViVAE:
        ``average_speed``, others ``return``; ViVAE's ``progress`` scores the net progress
        along the road's centre line).
    vectorization: ``auto`` (native vector env when batch-independent), ``native`` or ``sync``.
    max_steps: cap on episode length (for envs without a time limit).
    robots: ``first`` drives the scenario's first robot (one per episode); ``all`` drives every
        robot of the scenario at once, each with its own copy of the controller (its own
        recurrent state), and scores the episode with the robots' mean fitness (a team; needs
        a native vector env with teams, as ViVAE's).
    measures: what is reported beside the fitness, each a fitness measure (``return``,
        ``mean_reward`` or an info key read at the episode's end): the generation's best's
        mean as ``best_<measure>`` in metrics.csv. None = the env's own (its ``measures``
        trait; ViVAE: ``average_speed`` and ``progress``), those it does not report skipped;
        one named here that it does not report is refused.
    descriptors: the behaviour descriptors collected beside the fitness (info keys the env
        declares in its ``descriptors`` trait, each with its range; ViVAE: ``tile_x``,
        ``tile_y``, ``road_share``, ``progress``): each individual's mean over its episodes,
        for quality-diversity search, and the generation's best's as ``best_desc_<name>`` in
        metrics.csv. None (the default) or []: none collected.
    """

    id: str = "ViVAE-Road-v0"
    kwargs: dict[str, Any] = field(default_factory=dict)
    episodes: int = 1
    fitness: str | None = None
    vectorization: Literal["auto", "native", "sync"] = "auto"
    max_steps: int | None = None
    robots: Literal["first", "all"] = "first"
    measures: tuple[str, ...] | None = None
    descriptors: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if not self.id.strip():
            raise ConfigError("env.id must not be empty")
        check_measures("env.measures", self.measures)
        check_measures("env.descriptors", self.descriptors, "descriptor", "best_desc_")
        at_least("env.episodes", self.episodes, 1)
        at_most("env.episodes", self.episodes, MAX_EPISODES)
        at_least("env.max_steps", self.max_steps, 1)
        at_most("env.max_steps", self.max_steps, MAX_EPISODE_STEPS)
        if "render_mode" in self.kwargs:  # a window in every worker, or frames nobody reads
            raise ConfigError(
                "env.kwargs.render_mode: training envs are not rendered; watch a run's "
                "controller with hyper-train replay DIR --render human (or --video FILE.gif)"
            )


#: a name that makes a metrics.csv column (a held-out set's, a measure's): letters, digits, _
COLUMN_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,39}")
#: measures whose ``best_<measure>`` column is one metrics.csv has already
TAKEN_MEASURES = ("fitness", "so_far")
#: the most measures reported, and the most held-out sets of a run
MAX_MEASURES = 16
MAX_HELDOUT_SETS = 16
#: the largest episode seed: the rollout's seeds are 31-bit (envs may store them in an int32)
MAX_SEED = 2**31 - 1


def check_measures(
    key: str, measures: tuple[str, ...] | None, what: str = "measure", prefix: str = "best_"
) -> None:
    """Measures (or descriptors, ``what``, whose columns are ``prefix`` + name): distinct
    column-safe names, none whose column exists already, a few."""
    if measures is None:
        return
    if len(measures) > MAX_MEASURES:
        raise ConfigError(f"{key} lists {len(measures)} {what}s; at most {MAX_MEASURES}")
    for measure in measures:
        if not COLUMN_NAME.fullmatch(measure):
            raise ConfigError(
                f"{key}: '{measure:.60}' is not a {what} name (a letter, then letters, "
                "digits or _, at most 40)"
            )
        if prefix == "best_" and measure in TAKEN_MEASURES:
            raise ConfigError(f"{key}: '{measure}' would make best_{measure}, a column already")
    if len(set(measures)) != len(measures):
        raise ConfigError(f"{key}: a {what} named twice in {list(measures)}")


@dataclass(frozen=True)
class HeldoutSet:
    """Episodes selection never sees (``heldout.NAME``): the generation's best controllers are
    scored on them, never trained on them.

    Attributes:
        env_kwargs: what differs from ``env.kwargs`` in these episodes (the others stay), e.g.
            ``{start: [1, 2, 3]}`` (ViVAE: episode seeded s starts from ``start[s % 3]``).
        episodes: how many; episode k is reset with seed ``seed + k``, the same for every
            controller scored and in every generation, so that their numbers compare.
        seed: the first episode's seed.
    """

    env_kwargs: dict[str, Any] = field(default_factory=dict)
    episodes: int = 1
    seed: int = 0

    def seeds(self) -> tuple[int, ...]:
        """Its episodes' seeds."""
        return tuple(range(self.seed, self.seed + self.episodes))


def check_heldout(sets: Mapping[str, HeldoutSet], top: int) -> None:
    """``heldout``: a few sets with column-safe names; ``heldout_top``: at least 1."""
    if len(sets) > MAX_HELDOUT_SETS:
        raise ConfigError(f"heldout lists {len(sets)} sets; at most {MAX_HELDOUT_SETS}")
    for name in sets:
        if not COLUMN_NAME.fullmatch(name):
            raise ConfigError(
                f"heldout: '{name:.60}' is not a held-out set's name (a letter, then letters, "
                "digits or _, at most 40): it names metrics.csv columns"
            )
        where = f"heldout.{name}"
        held = sets[name]
        at_least(f"{where}.episodes", held.episodes, 1)
        at_most(f"{where}.episodes", held.episodes, MAX_EPISODES)
        at_least(f"{where}.seed", held.seed, 0)
        if held.seed + held.episodes - 1 > MAX_SEED:
            raise ConfigError(
                f"{where}: seed {held.seed} + episodes {held.episodes}: the last episode seed "
                f"would be above {MAX_SEED}"
            )
        if "render_mode" in held.env_kwargs:
            raise ConfigError(f"{where}.env_kwargs.render_mode: held-out episodes are not rendered")
    at_least("heldout_top", top, 1)
    at_most("heldout_top", top, MAX_HELDOUT_TOP)


#: the most controllers of a generation scored on the held-out episodes
MAX_HELDOUT_TOP = 1000
