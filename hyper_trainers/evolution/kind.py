"""An evolution run, opened from its config or resumed from its folder, then trained.

:class:`EvolutionKind` is the evolution algorithms' :class:`~hyper_trainers.runs.kind.RunKind`.
Opening does every check and claims the folder before anything is written (the CLI's exit
status 2); :meth:`EvolutionRun.train` runs the generations. A resumed run continues from its
checkpoint bit for bit: it equals the run left uninterrupted.
"""

from __future__ import annotations

import contextlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from hyper_trainers.algorithms import ALGORITHMS
from hyper_trainers.core.callbacks import check_loggers, make_loggers
from hyper_trainers.core.trainer import Trainer
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.evolution.config import TrainConfig, check_evaluator_options, run_identity
from hyper_trainers.evolution.prepare import Prepared, prepare
from hyper_trainers.evolution.replay import evolution_replay
from hyper_trainers.runs.checkpoint import (
    CHECKPOINT_JSON,
    CheckpointError,
    has_checkpoint,
    read_checkpoint,
)
from hyper_trainers.runs.claim import FolderError, claim_folder
from hyper_trainers.runs.config import HeldoutSet
from hyper_trainers.runs.folder import RunFolder, claim_new_folder
from hyper_trainers.runs.kind import ClosesOnExit, RunResult, Say, quiet
from hyper_trainers.runs.replay import ReplayParts
from hyper_trainers.runs.saved import RunFolderError, read_config

#: the files a summary of an evolution run points at
FILES = ("metrics.csv", "best.json", "checkpoint.json")


class EvolutionRun(ClosesOnExit):
    """A validated evolution run with its folder claimed and its trainer built (restored from the
    checkpoint when resuming). Build it with :meth:`EvolutionKind.open` or ``.resume``.

    ``stack`` holds the claim; the run adds its evaluator and callbacks, and :meth:`close`
    releases them all. ``say`` hears the run folder, the env's notices and the evaluator that
    ``auto`` chose, each when it is known.
    """

    def __init__(
        self,
        prepared: Prepared,
        stack: contextlib.ExitStack,
        checkpoint_every: int,
        *,
        say: Say = quiet,
        checkpoint: tuple[dict[str, Any], dict[str, Any]] | None = None,
        resuming: bool = False,
    ) -> None:
        self.config: TrainConfig = prepared.config
        self.out: Path = prepared.out
        self._prepared = prepared
        self._stack = stack
        try:
            self._build(checkpoint_every, say, checkpoint, resuming)
        except BaseException:
            stack.close()
            raise

    def _build(
        self,
        every: int,
        say: Say,
        checkpoint: tuple[dict[str, Any], dict[str, Any]] | None,
        resuming: bool,
    ) -> None:
        prepared, config, out = self._prepared, self.config, self.out
        evaluator = prepared.make_evaluator()
        self._stack.callback(evaluator.close)
        for notice in prepared.notices:
            say(notice)
        population = config.algorithm.pop_size
        assert population is not None, "prepare resolves the population size"
        choice = evaluator.choose(population, config.generations)  # auto: probes, to record
        config_json = {**prepared.config_json(), "run": {"checkpoint_every": every}}
        if choice is not None:
            config_json["evaluator"] = choice.as_dict()
        try:
            self._folder = RunFolder(
                out,
                config_json,
                extra={
                    "env": config.env.id,
                    "algorithm": config.algorithm.name,
                    "fitness_measure": config.env.fitness,
                    "seed": config.seed,
                },
                checkpoint_every=every,
                run_id=run_identity(config),
            )
        except OSError as error:
            raise FolderError(
                f"cannot create run folder '{out}': {error.strerror or error}"
            ) from None
        callbacks: list[Any] = [self._folder]
        for logger in make_loggers(config.log, out, config_json):
            self._stack.callback(logger.close)
            callbacks.append(logger)
        heldout = prepared.make_heldout()
        if heldout is not None:
            self._stack.callback(heldout.close)
        self.trainer = Trainer(
            prepared.algorithm,
            evaluator,
            prepared.adapter.substrate,
            prepared.budget,
            config.seed,
            callbacks=callbacks,
            heldout=heldout,
        )
        if resuming:
            self._restore(checkpoint)
            say(f"resuming {out} at generation {self.trainer.algorithm.generation}")
        else:
            say(f"run folder {out}")
        if choice is not None:
            say(f"evaluator auto chose {choice.name}: {choice.reason}")

    def _restore(self, checkpoint: tuple[dict[str, Any], dict[str, Any]] | None) -> None:
        try:
            if checkpoint is not None:
                self.trainer.restore(*checkpoint)
            self._folder.resume(self.trainer)
        except CheckpointError:
            raise
        except Exception as error:  # untrusted state that passed the checks yet does not fit
            raise CheckpointError(
                f"{self.out / 'checkpoint.json'}: the saved state does not fit this run "
                f"({type(error).__name__}: {error})"
            ) from None

    @property
    def generation(self) -> int:
        """Generations done (a resumed run's; 0 when new)."""
        return len(self.trainer.records)

    def train(self, callbacks: Sequence[Any] = ()) -> RunResult:
        trainer = self.trainer
        trainer.callbacks.extend(callbacks)
        result = trainer.run()
        self._folder.close(trainer)
        best = result.best
        return RunResult(
            out=self.out,
            best_fitness=None if best is None else best.fitness,
            best_at="" if best is None else f"generation {best.generation}",
            stop_reason=result.stop_reason,
            records=tuple(trainer.records),
            evaluations=trainer.evaluations,
            env_steps=trainer.env_steps,
            wall_time_s=trainer.wall_time_s,
            files=FILES,
            best=best,
            description=None if best is None else self._prepared.algorithm.describe(best.genotype),
        )

    def close(self) -> None:
        self._stack.close()


def saved_checkpoint_every(saved: Mapping[str, Any], path: Path) -> int:
    """config.json's ``run.checkpoint_every`` (1 if absent), type- and range-checked."""
    run = saved.get("run", {})
    if not isinstance(run, dict):
        raise RunFolderError(f"'{path}': field 'run' must be a mapping, got {run!r}")
    every = run.get("checkpoint_every", 1)
    if isinstance(every, bool) or not isinstance(every, int) or every < 0:
        raise RunFolderError(
            f"'{path}': field 'run.checkpoint_every' must be an integer >= 0, got {every!r}"
        )
    return every


def resumed_config(
    folder: Path, saved: Mapping[str, Any], budget: Mapping[str, Any]
) -> TrainConfig:
    """The config of the run in ``folder`` (its ``config.json`` is ``saved``), with the new
    values in ``budget`` (``generations``, ``target``; ``log``, which is no part of the run)."""
    path = folder / "config.json"
    algorithm = saved["config"].get("algorithm", {})
    if not isinstance(algorithm, dict):
        raise RunFolderError(
            f"'{path}': field 'config.algorithm' must be a mapping, got {algorithm!r}"
        )
    data = {**saved["config"], "out": str(folder), **budget}
    env = data.get("env")
    if isinstance(env, dict) and "measures" not in env:  # a run from before measures:
        data["env"] = {**env, "measures": []}  # its rows go on without them
    try:
        return TrainConfig.from_dict(data)
    except ConfigError as error:  # config.json is untrusted too: name it
        raise RunFolderError(f"'{path}': {error}") from None


def saved_checkpoint(
    prepared: Prepared, every: int, new_budget: bool
) -> tuple[dict[str, Any], dict[str, Any]] | None:
    """The checkpoint that the run in ``prepared.out`` continues from, checked to be this run's
    and within its generation budget (``new_budget``: one given now, not config.json's); None
    when the run stopped before its first checkpoint. CheckpointError before anything is
    rewritten."""
    out, config = prepared.out, prepared.config
    if not has_checkpoint(out):
        check_never_checkpointed(out, every)
        return None
    checkpoint = read_checkpoint(out)
    theirs, ours = checkpoint[0].get("run"), run_identity(config)
    if theirs != ours:
        raise CheckpointError(
            f"{out / CHECKPOINT_JSON}: belongs to another run (run {theirs}, config.json is "
            f"run {ours})"
        )
    done = checkpoint[0]["generation"]
    if config.generations is not None and config.generations < done:
        source = "--generations, generations= in Python" if new_budget else "its config.json"
        raise CheckpointError(
            f"'{out}' has done {done} generations, more than the budget of "
            f"{config.generations} ({source}); give it {done} or more"
        )
    return checkpoint


def check_never_checkpointed(out: Path, every: int) -> None:
    """A run without ``checkpoint.json`` starts again at generation 0, which loses nothing only
    if it never finished a checkpoint: then it did at most ``every`` generations and holds at
    most its first checkpoint's arrays (killed before their ``checkpoint.json``). A folder that
    shows more lost its ``checkpoint.json``: CheckpointError, and nothing of it is wiped."""
    if every == 0:  # a run that never checkpoints can only start again
        return
    done = [int(p.stem) for p in (out / "generations").glob("*.json") if p.stem.isdigit()]
    arrays = sorted(p.name for p in out.glob("checkpoint-*.npz"))
    numbers = [name.removeprefix("checkpoint-").removesuffix(".npz") for name in arrays]
    if max(done, default=-1) >= every or any(n.isdigit() and int(n) > every for n in numbers):
        held = [f"generations/ up to {max(done):06d}.json"] if done else []
        raise CheckpointError(
            f"{out / CHECKPOINT_JSON}: missing, yet the run was checkpointed (it holds "
            f"{', '.join(held + arrays)}); resuming would start it again at generation 0: "
            "restore checkpoint.json, or train anew in another folder"
        )


class EvolutionKind:
    """The evolution algorithms' runs (``ALGORITHMS``): generations, checkpoints, genotypes."""

    name = "evolution"
    title = "evolution"
    config_type = TrainConfig
    resumable = True
    counts_generations = True
    has_genotype = True

    @property
    def algorithms(self) -> tuple[str, ...]:
        """The registry's names, read when asked: an algorithm registered at run time
        (``ALGORITHMS["mine"] = Mine``) runs too."""
        return tuple(ALGORITHMS)

    @property
    def summaries(self) -> dict[str, str]:
        return {name: algorithm.summary for name, algorithm in ALGORITHMS.items()}

    def options(self, algorithm: str) -> type:
        return ALGORITHMS[algorithm].Config

    def budget(self, generations: int | None, env_steps: int | None) -> dict[str, Any]:
        if generations is not None:
            return {"generations": generations}
        return {"generations": None, "max_env_steps": env_steps}

    def config_from_dict(self, data: Mapping[str, Any]) -> TrainConfig:
        return TrainConfig.from_dict(dict(data))

    def check(self, config: TrainConfig) -> TrainConfig:
        check_evaluator_options(config.evaluator)
        check_loggers(config.log)
        return prepare(config).config

    def open(
        self,
        config: TrainConfig,
        *,
        checkpoint_every: int | None = None,
        say: Say = quiet,
    ) -> EvolutionRun:
        check_evaluator_options(config.evaluator)
        check_loggers(config.log)
        prepared = prepare(config)
        stack = claim_new_folder(prepared.out)
        every = 1 if checkpoint_every is None else checkpoint_every
        return EvolutionRun(prepared, stack, every, say=say)

    def resume(
        self,
        folder: Path,
        *,
        budget: Mapping[str, Any],
        checkpoint_every: int | None = None,
        say: Say = quiet,
    ) -> EvolutionRun:
        folder = Path(folder)
        stack = contextlib.ExitStack()
        try:
            if folder.is_dir():  # claimed first: nobody else runs it meanwhile
                stack.enter_context(claim_folder(folder, create=False))
            path = folder / "config.json"
            saved = read_config(path)
            config = resumed_config(folder, saved, budget)
            check_loggers(config.log)  # before anything is rewritten
            saved_every = saved_checkpoint_every(saved, path)
            every = saved_every if checkpoint_every is None else checkpoint_every
            prepared = prepare(config)
            checkpoint = saved_checkpoint(prepared, saved_every, "generations" in budget)
        except BaseException:
            stack.close()
            raise
        return EvolutionRun(
            prepared,
            stack,
            every,
            say=say,
            checkpoint=checkpoint,
            resuming=True,
        )

    def replay(
        self, folder: Path, generation: int | None = None, episodes: HeldoutSet | None = None
    ) -> ReplayParts:
        return evolution_replay(folder, generation, episodes)
