"""The kinds of run, by name, and which kind runs which algorithm.

Every tool that starts or reads a run (the train API, the CLI, the study, replay) asks here
instead of testing an algorithm's name: a new kind of run (another baseline) is one entry.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from hyper_trainers.baselines.ppo import PPOKind
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.evolution.kind import EvolutionKind
from hyper_trainers.runs.kind import RunKind
from hyper_trainers.runs.saved import run_config

#: kind name → kind
RUN_KINDS: dict[str, RunKind] = {kind.name: kind for kind in (EvolutionKind(), PPOKind())}


def algorithm_names() -> tuple[str, ...]:
    """Every ``algorithm.name`` some kind runs, evolution's first."""
    return tuple(name for kind in RUN_KINDS.values() for name in kind.algorithms)


def kind_for(algorithm: Any) -> RunKind:
    """The kind that runs ``algorithm`` (an ``algorithm.name``); ConfigError for none."""
    for kind in RUN_KINDS.values():
        if algorithm in kind.algorithms:
            return kind
    raise ConfigError(
        f"algorithm.name: unknown '{algorithm}'; choose one of {', '.join(algorithm_names())}"
    )


def kind_of(data: Mapping[str, Any]) -> RunKind:
    """The kind of a run config given as plain data (its ``algorithm.name``; default cmaes)."""
    algorithm = data.get("algorithm") or {}
    if not isinstance(algorithm, Mapping):
        raise ConfigError(f"algorithm: expected a mapping, got {algorithm!r}")
    return kind_for(algorithm.get("name", "cmaes"))


def run_kind_of(folder: Path) -> RunKind:
    """The kind of the run in ``folder``, from its ``config.json`` (RunFolderError)."""
    return kind_for(run_config(folder)["algorithm"]["name"])


def config_from_dict(data: Mapping[str, Any]) -> Any:
    """The typed config of a run given as plain data, of the kind its algorithm names."""
    return kind_of(data).config_from_dict(data)
