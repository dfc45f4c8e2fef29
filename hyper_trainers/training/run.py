"""One experiment from a typed config, the same from Python, the CLI and the study.

:func:`train` runs a new run to its budget and :func:`resume` continues a stopped one; both
return a :class:`~hyper_trainers.runs.kind.RunResult`. :func:`open_run` and
:func:`open_resumed` stop short of training: the run is checked, its folder claimed and its
workers started, and the caller decides when to :meth:`~hyper_trainers.runs.kind.Run.train`
(the CLI reports in between). Bad input raises before anything is written: ConfigError,
EnvError, MemoryLimitError (a ConfigError), FolderError, RunFolderError, CheckpointError.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from hyper_trainers.core.envs import EnvError
from hyper_trainers.core.evaluators.base import EvaluationError
from hyper_trainers.core.evaluators.process import refuse_in_reimported_main
from hyper_trainers.core.typed_config import ConfigError, load_file
from hyper_trainers.runs.claim import FolderError
from hyper_trainers.runs.kind import Run, RunKind, RunResult, Say, quiet
from hyper_trainers.runs.saved import RunFolderError
from hyper_trainers.training.kinds import RUN_KINDS, config_from_dict, run_kind_of
from hyper_trainers.version import PACKAGE

#: the errors of bad input (a config, an env, a folder): one-line messages, nothing written
BAD_INPUT: tuple[type[Exception], ...] = (
    ConfigError,
    EnvError,
    EvaluationError,
    ValueError,
    FolderError,
    RunFolderError,
)

#: a run's config: typed (TrainConfig, PPORunConfig), plain data, or a YAML/JSON file
ConfigLike = Any


def config_data(source: str | Path | Mapping[str, Any]) -> dict[str, Any]:
    """A run config as plain data, from a mapping or a YAML/JSON file; a run folder's
    ``config.json`` gives the config of that run, to run it again."""
    data = dict(load_file(source) if isinstance(source, (str, Path)) else source)
    if data.get("package") == PACKAGE and isinstance(data.get("config"), dict):
        data = dict(data["config"])
    return data


def load_config(source: ConfigLike) -> Any:
    """A typed run config from a typed one (returned as is), plain data, or a YAML/JSON file
    (see :func:`config_data`)."""
    if isinstance(source, (str, Path, Mapping)):
        return config_from_dict(config_data(source))
    kind_of_config(source)  # a typed config: refuse anything else here
    return source


def kind_of_config(config: Any) -> RunKind:
    """The kind whose typed config ``config`` is."""
    for kind in RUN_KINDS.values():
        if isinstance(config, kind.config_type):
            return kind
    raise ConfigError(
        f"not a run config: {type(config).__name__} (expected a mapping or one of "
        f"{', '.join(kind.config_type.__name__ for kind in RUN_KINDS.values())})"
    )


def _with_out(config: Any, out: str | Path | None) -> Any:
    return config if out is None else replace(config, out=str(out))


def check(config: ConfigLike, *, out: str | Path | None = None) -> Any:
    """Validate a run as :func:`train` would, writing nothing (a study checks every setting
    so before its first run); returns its typed config with every default the run resolves
    filled in, as its ``config.json`` will record it."""
    typed = _with_out(load_config(config), out)
    return kind_of_config(typed).check(typed)


def open_run(
    config: ConfigLike,
    *,
    out: str | Path | None = None,
    checkpoint_every: int | None = None,
    say: Say = quiet,
) -> Run:
    """A new run, checked, its folder (``out``, else ``config.out``, else a fresh name under
    ``runs/``) claimed; close it when done (it is a context manager too)."""
    refuse_in_reimported_main()  # a worker re-running a script's top level: no run
    typed = _with_out(load_config(config), out)
    kind = kind_of_config(typed)
    return kind.open(typed, checkpoint_every=checkpoint_every, say=say)


def open_resumed(
    folder: str | Path,
    *,
    generations: int | None = None,
    target: float | None = None,
    log: Sequence[str] | None = None,
    checkpoint_every: int | None = None,
    say: Say = quiet,
) -> Run:
    """The stopped run in ``folder``, restored from its checkpoint, with a new budget if given
    (``generations``, ``target``) and other loggers (``log``, None: those it had); nothing else
    of a run may change when it resumes."""
    refuse_in_reimported_main()
    folder = Path(folder)
    path = folder / "config.json"
    if not path.exists():
        raise RunFolderError(f"nothing to resume: '{path}' does not exist")
    kind = run_kind_of(folder)
    if not kind.resumable:
        raise RunFolderError(
            f"'{folder}' is a {kind.title} run; {kind.title} runs cannot be resumed"
        )
    changes = {"generations": generations, "target": target, "log": log}
    budget = {key: value for key, value in changes.items() if value is not None}
    return kind.resume(folder, budget=budget, checkpoint_every=checkpoint_every, say=say)


def train(
    config: ConfigLike,
    *,
    out: str | Path | None = None,
    callbacks: Sequence[Any] = (),
    checkpoint_every: int | None = None,
    say: Say = quiet,
) -> RunResult:
    """Run one experiment to its budget and return its result; the run folder holds it all.

    ``callbacks`` see every generation (``on_generation(trainer, record, evaluation)``, False
    stops the run; PPO calls ``on_generation(None, record, None)`` after each evaluation).
    ``say`` hears what the CLI prints (the run folder, notices). Ctrl-C propagates; an
    evolution run's folder then holds its checkpoint, to :func:`resume` from.
    """
    run = open_run(config, out=out, checkpoint_every=checkpoint_every, say=say)
    try:
        return run.train(callbacks)
    finally:
        run.close()


def resume(
    folder: str | Path,
    *,
    generations: int | None = None,
    target: float | None = None,
    log: Sequence[str] | None = None,
    callbacks: Sequence[Any] = (),
    checkpoint_every: int | None = None,
    say: Say = quiet,
) -> RunResult:
    """Continue the run in ``folder`` from its checkpoint to its (new) budget; a resumed run
    equals the run left uninterrupted."""
    run = open_resumed(
        folder,
        generations=generations,
        target=target,
        log=log,
        checkpoint_every=checkpoint_every,
        say=say,
    )
    try:
        return run.train(callbacks)
    finally:
        run.close()


def summary(result: RunResult, kind: RunKind, prog: str = "hyper-train") -> tuple[str, str]:
    """A finished run in words: the result line (the CLI's stdout) and the details (stderr):
    what ran, wall time, where the files are and what to run next."""
    out = result.out
    fitness = "n/a"
    if result.best_fitness is not None:
        fitness = f"{result.best_fitness:.6g} ({result.best_at})"
    rows = len(result.records)
    done = f"{rows} evaluations"
    if kind.counts_generations:
        done = f"{rows} generations, {result.evaluations} evaluations"
    tools = ("replay", "plot", "show") if kind.has_genotype else ("replay", "plot")
    details = [
        f"{prog}: {done}, {result.env_steps} env steps, {result.wall_time_s:.1f} s wall time",
        f"{prog}: files: {', '.join(str(out / name) for name in result.files)}",
        f"{prog}: next: {' | '.join(f'hyper-train {tool} {out}' for tool in tools)}",
    ]
    return f"best fitness {fitness}; stopped by {result.stop_reason}; run folder {out}", "\n".join(
        details
    )
