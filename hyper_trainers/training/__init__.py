"""Running experiments: the train API that the CLI, the study and users share, and the
registry of run kinds (evolution, PPO) behind it, and a trained controller acting from Python
(load_policy)."""

from hyper_trainers.runs.kind import Run, RunKind, RunResult
from hyper_trainers.training.kinds import (
    RUN_KINDS,
    algorithm_names,
    config_from_dict,
    kind_for,
    run_kind_of,
)
from hyper_trainers.training.policy import LoadedPolicy, load_policy
from hyper_trainers.training.run import (
    BAD_INPUT,
    check,
    kind_of_config,
    load_config,
    open_resumed,
    open_run,
    resume,
    summary,
    train,
)

__all__ = [
    "BAD_INPUT",
    "RUN_KINDS",
    "Run",
    "RunKind",
    "RunResult",
    "algorithm_names",
    "check",
    "config_from_dict",
    "kind_for",
    "kind_of_config",
    "load_config",
    "load_policy",
    "LoadedPolicy",
    "open_resumed",
    "open_run",
    "resume",
    "run_kind_of",
    "summary",
    "train",
]
