"""``hyper-train [flags]``: train a controller on any Gymnasium env.

Settings are resolved in this order, later winning: built-in defaults, ``--config FILE`` (YAML or
JSON), the flags, then ``--set KEY=VALUE`` overrides. Any bad input exits with status 2 and a
one-line message before the run folder is created. ``hyper-train --resume DIR`` continues a run
from its checkpoint.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from hyper_trainers.algorithms import ALGORITHMS
from hyper_trainers.cli.parser import (
    PROG,
    Parser,
    UsageError,
    fail,
    interrupted_by,
    interrupted_status,
    sigterm_interrupts,
)
from hyper_trainers.core import untrusted
from hyper_trainers.core.envs import EnvError
from hyper_trainers.core.evaluators import EVALUATORS
from hyper_trainers.core.evaluators.base import EvaluationError
from hyper_trainers.core.rollout import Evaluation
from hyper_trainers.core.trainer import GenerationRecord, Trainer
from hyper_trainers.core.typed_config import ConfigError, load_file, merge, nest, parse_override
from hyper_trainers.runs.checkpoint import CheckpointError, has_checkpoint, read_checkpoint
from hyper_trainers.runs.claim import FolderError, claim_folder
from hyper_trainers.runs.config import (
    EnvConfig,
    EvaluatorConfig,
    SubstrateConfig,
    TrainConfig,
    check_evaluator_options,
    run_identity,
)
from hyper_trainers.runs.experiment import prepare
from hyper_trainers.runs.folder import RunFolder, occupied
from hyper_trainers.version import __version__

#: flag destination → config key path
FLAG_KEYS: dict[str, list[str]] = {
    "env": ["env", "id"],
    "algo": ["algorithm", "name"],
    "generations": ["generations"],
    "pop_size": ["algorithm", "pop_size"],
    "seed": ["seed"],
    "episodes": ["env", "episodes"],
    "evaluator": ["evaluator", "name"],
    "workers": ["evaluator", "workers"],
    "ray_address": ["evaluator", "ray_address"],
    "target": ["target"],
    "out": ["out"],
}


def _config_keys() -> str:
    """The help epilog's key list, generated from the config dataclasses and the registries."""
    sections = {"env": EnvConfig, "substrate": SubstrateConfig, "evaluator": EvaluatorConfig}
    lines = ["config keys (for --config files and --set; see docs/cli.md):"]
    for name, cls in sections.items():
        lines.append(f"  {name}.{{{','.join(f.name for f in dataclasses.fields(cls))}}}")
    lines.append("  algorithm.{name,pop_size}")
    for name, entry in ALGORITHMS.items():
        options = ",".join(f.name for f in dataclasses.fields(entry.config))
        lines.append(f"  algorithm.{{{options}}}  (--algo {name})")
    skip = {*sections, "algorithm"}
    lines.append(
        "  " + ", ".join(f.name for f in dataclasses.fields(TrainConfig) if f.name not in skip)
    )
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    algos = "; ".join(f"{name}: {entry.summary}" for name, entry in ALGORITHMS.items())
    parser = Parser(
        prog=PROG,
        description="Evolve neural controllers for a Gymnasium env (HyperNEAT-style substrates). "
        "Look at runs with: hyper-train replay|plot|show DIR (each has --help); continue one "
        "with --resume DIR; run a whole study with: hyper-train study CONFIG.",
        epilog=_config_keys(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--env",
        metavar="ID",
        help="Gymnasium id, e.g. ViVAE-Road-v0, "
        "CartPole-v1 or module:EnvId (default: ViVAE-Road-v0)",
    )
    parser.add_argument(
        "--algo",
        choices=[*ALGORITHMS, "ppo"],
        help=f"algorithm ({algos}; ppo: stable-baselines3's PPO baseline, needs --timesteps)",
    )
    parser.add_argument("--generations", type=int, metavar="N", help="generation budget (50)")
    parser.add_argument(
        "--pop-size", type=int, metavar="N", help="population size (default: the algorithm's)"
    )
    parser.add_argument("--seed", type=int, metavar="S", help="run seed (0)")
    parser.add_argument(
        "--episodes", type=int, metavar="K", help="episodes per individual, averaged (1)"
    )
    parser.add_argument(
        "--evaluator",
        choices=list(EVALUATORS),
        help="how to evaluate (auto: serial unless a probe predicts process faster)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="parallel workers for process/ray (default: all cores)",
    )
    parser.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="Ray cluster address for --evaluator ray (default: local Ray)",
    )
    parser.add_argument(
        "--target", type=float, metavar="F", help="stop once the best fitness reaches F"
    )
    parser.add_argument("--config", metavar="FILE", help="YAML or JSON config file")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key, e.g. --set algorithm.sigma0=0.3 (repeatable)",
    )
    parser.add_argument(
        "--out", metavar="DIR", help="run folder (default: runs/<algo>-<env>-s<seed>-<time>)"
    )
    parser.add_argument(
        "--resume",
        metavar="DIR",
        help="continue the run in DIR from its checkpoint (with --generations/--target: "
        "a new budget)",
    )
    parser.add_argument(
        "--checkpoint-every",
        type=int,
        metavar="N",
        help="checkpoint every N generations (default 1; 0 = only at the end)",
    )
    parser.add_argument("--timesteps", type=int, metavar="N", help="env-step budget of --algo ppo")
    parser.add_argument(
        "--tensorboard",
        action="store_true",
        help="also log scalars for TensorBoard to DIR/tensorboard (needs tensorboard)",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    return parser


def resolve_config(args: argparse.Namespace) -> TrainConfig:
    """Merge defaults, the config file, flags and --set overrides into one TrainConfig."""
    data: dict[str, Any] = load_file(args.config) if args.config else {}
    if data.get("package") == "vivae-hyper" and isinstance(data.get("config"), dict):
        data = data["config"]  # a run folder's config.json: re-run it
    for dest, path in FLAG_KEYS.items():
        value = getattr(args, dest)
        if value is not None:
            data = merge(data, nest(path, value))
    for item in args.set:
        path, value = parse_override(item)
        data = merge(data, nest(path, value))
    config = TrainConfig.from_dict(data)
    check_evaluator_options(config.evaluator)
    return config


def _resume_config(args: argparse.Namespace) -> tuple[TrainConfig, dict[str, Any], Path]:
    """The config of the run in ``--resume DIR``, with a new budget if given."""
    allowed = {"resume", "generations", "target", "set", "tensorboard", "checkpoint_every"}
    defaults = vars(build_parser().parse_args([]))
    given = [k for k, v in vars(args).items() if v != defaults.get(k) and k not in allowed]
    if given or args.set:
        flag = "--" + (given[0] if given else "set").replace("_", "-")
        raise UsageError(f"{flag} cannot be changed when resuming; only --generations and --target")
    folder = Path(args.resume)
    path = folder / "config.json"
    try:
        saved = untrusted.load_path(path)
    except FileNotFoundError:
        raise UsageError(f"nothing to resume: '{path}' does not exist") from None
    except (OSError, untrusted.UntrustedInputError) as error:
        raise UsageError(f"cannot read '{path}': {error}") from None
    if not isinstance(saved, dict):
        saved = {}
    if saved.get("package") != "vivae-hyper" or not isinstance(saved.get("config"), dict):
        raise UsageError(f"'{path}' is not a hyper-train run's config.json")
    algorithm = saved["config"].get("algorithm", {})
    if not isinstance(algorithm, dict):
        raise UsageError(f"'{path}': field 'config.algorithm' must be a mapping, got {algorithm!r}")
    if algorithm.get("name") == "ppo":
        raise UsageError(f"'{folder}' is a PPO run; PPO runs cannot be resumed")
    data = dict(saved["config"], out=str(folder))
    if args.generations is not None:
        data["generations"] = args.generations
    if args.target is not None:
        data["target"] = args.target
    try:
        return TrainConfig.from_dict(data), saved, folder
    except ConfigError as error:  # config.json is untrusted too: name it
        raise UsageError(f"'{path}': {error}") from None


def _saved_checkpoint_every(saved: dict[str, Any], path: Path) -> int:
    """config.json's ``run.checkpoint_every`` (1 if absent), type- and range-checked."""
    run = saved.get("run", {})
    if not isinstance(run, dict):
        raise UsageError(f"'{path}': field 'run' must be a mapping, got {run!r}")
    every = run.get("checkpoint_every", 1)
    if isinstance(every, bool) or not isinstance(every, int) or every < 0:
        raise UsageError(
            f"'{path}': field 'run.checkpoint_every' must be an integer >= 0, got {every!r}"
        )
    return every


def check(argv: Sequence[str]) -> str | None:
    """Resolve a command line as :func:`main` would, running nothing: its error, or None."""
    try:
        args = build_parser().parse_args(list(argv))
        if args.algo == "ppo":
            from hyper_trainers.baselines.ppo import require_sb3
            from hyper_trainers.cli.ppo import resolve

            resolve(args)
            require_sb3()  # fail now, not after the evolution runs
        else:
            prepare(resolve_config(args))
    except (UsageError, ConfigError, EnvError, ValueError) as error:
        return str(error)
    return None


class ProgressBar:
    """A tqdm bar over generations showing the generation's best and mean and the best so far."""

    def __init__(self, total: int | None, initial: int = 0) -> None:
        self._bar = tqdm(
            total=total,
            initial=initial,
            desc=PROG,
            unit="gen",
            file=sys.stderr,
            dynamic_ncols=True,
        )

    def on_generation(self, trainer: Trainer, record: GenerationRecord, _: Evaluation) -> None:
        postfix = {
            "gen": record.generation,
            "best": f"{record.best_fitness:.4g}",
            "mean": f"{record.mean_fitness:.4g}",
            "best_so_far": f"{record.best_so_far:.4g}",
        }
        self._bar.set_postfix(postfix, refresh=False)
        self._bar.update(1)

    def close(self) -> None:
        self._bar.close()


def summary(result: Any, trainer: Trainer, out: Path) -> tuple[str, str]:
    """The end-of-run summary: the result line (stdout) and the details (stderr): generations,
    env steps, wall time, where the files are and what to run next."""
    best = result.best
    fitness = "n/a" if best is None else f"{best.fitness:.6g} (generation {best.generation})"
    return f"best fitness {fitness}; stopped by {result.stop_reason}; run folder {out}", "\n".join(
        [
            f"{PROG}: {len(trainer.records)} generations, {trainer.evaluations} evaluations, "
            f"{trainer.env_steps} env steps, {trainer.wall_time_s:.1f} s wall time",
            f"{PROG}: files: {out / 'metrics.csv'}, {out / 'best.json'}, {out / 'checkpoint.json'}",
            f"{PROG}: next: hyper-train replay {out} | hyper-train plot {out} | "
            f"hyper-train show {out}",
        ]
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Train; returns the exit status (0 done, 1 failed while training, 2 bad input or a folder
    in use, 130 Ctrl-C, 143 SIGTERM)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    where: list[Path] = []  # the run folder, once known (for the interrupt message)
    with contextlib.ExitStack() as stack:
        try:
            stack.enter_context(sigterm_interrupts())
            return _train(argv, stack, where)
        except KeyboardInterrupt as interrupt:  # before or after the run's own handler
            print(_interrupt_line(interrupt, where[0] if where else None), file=sys.stderr)
            return interrupted_status(interrupt)


def _interrupt_line(interrupt: BaseException, out: Path | None) -> str:
    if out is not None and (out / "config.json").exists():
        return (
            f"{PROG}: {interrupted_by(interrupt)}; run folder {out} holds the finished "
            f"generations; continue with: {PROG} --resume {out}"
        )
    return f"{PROG}: {interrupted_by(interrupt)} before the run started; nothing was written"


def _train(argv: list[str], stack: contextlib.ExitStack, where: list[Path]) -> int:
    checkpoint = None
    try:
        args = build_parser().parse_args(argv)
        if args.algo == "ppo":
            from hyper_trainers.cli import ppo

            return ppo.main_from_args(args, stack)
        if args.timesteps is not None:
            raise UsageError("--timesteps is the budget of --algo ppo; use --generations")
        if args.checkpoint_every is not None and args.checkpoint_every < 0:
            raise UsageError(f"--checkpoint-every must be >= 0, got {args.checkpoint_every}")
        if args.resume:
            where.append(Path(args.resume))
            if Path(args.resume).is_dir():  # claimed first: nobody else runs it meanwhile
                stack.enter_context(claim_folder(Path(args.resume), create=False))
            config, saved, _ = _resume_config(args)
            every = _saved_checkpoint_every(saved, Path(args.resume) / "config.json")
            if args.checkpoint_every is not None:
                every = args.checkpoint_every
        else:
            config = resolve_config(args)
            every = 1 if args.checkpoint_every is None else args.checkpoint_every
        prepared = prepare(config)
        out = prepared.out
        if args.resume:
            if has_checkpoint(out):
                checkpoint = read_checkpoint(out)
                theirs = checkpoint[0].get("run")
                if theirs != run_identity(prepared.config):
                    raise CheckpointError(
                        f"{out / 'checkpoint.json'}: belongs to another run "
                        f"(run {theirs}, config.json is run {run_identity(prepared.config)})"
                    )
        else:
            # claim, then look: a run starting at the same moment is refused by one or the other
            stack.enter_context(claim_folder(out))
            if occupied(out):
                raise UsageError(
                    f"run folder '{out}' already exists and is not empty; choose --out"
                )
            where.append(out)
        tensorboard = None
        if args.tensorboard:
            from hyper_trainers.core.callbacks import TensorBoardCallback

            tensorboard = TensorBoardCallback.check()
        evaluator = prepared.make_evaluator()
        stack.callback(evaluator.close)
        for notice in prepared.notices:
            print(f"{PROG}: {notice}", file=sys.stderr)
        choose = getattr(evaluator, "choose", None)  # auto: probe now, to print and record
        choice = choose(prepared.config.algorithm.pop_size, config.generations) if choose else None
    except (UsageError, ConfigError, EnvError, EvaluationError, ValueError, FolderError) as error:
        return fail(str(error), 2)
    except CheckpointError as error:
        return fail(f"cannot resume: {error}", 2)

    config = prepared.config
    try:
        config_json = {**prepared.config_json(), "run": {"checkpoint_every": every}}
        if choice is not None:
            config_json["evaluator"] = choice.as_dict()
        folder = RunFolder(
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
        return fail(f"cannot create run folder '{out}': {error.strerror or error}", 2)
    callbacks: list[Any] = [folder]
    if tensorboard is not None:
        callbacks.append(tensorboard(out / "tensorboard"))
    trainer = Trainer(
        prepared.algorithm,
        evaluator,
        prepared.adapter.substrate,
        prepared.budget,
        config.seed,
        callbacks=callbacks,
    )
    if args.resume:
        try:
            if checkpoint is not None:
                trainer.restore(*checkpoint)
            folder.resume(trainer)
        except CheckpointError as error:
            return fail(f"cannot resume: {error}", 2)
        except Exception as error:  # untrusted state that passed the checks yet does not fit
            return fail(
                f"cannot resume: {out / 'checkpoint.json'}: the saved state does not fit this "
                f"run ({type(error).__name__}: {error})",
                2,
            )
        print(
            f"{PROG}: resuming {out} at generation {trainer.algorithm.generation}",
            file=sys.stderr,
        )
    else:
        print(f"{PROG}: run folder {out}", file=sys.stderr)
    if choice is not None:
        print(f"{PROG}: evaluator auto chose {choice.name}: {choice.reason}", file=sys.stderr)
    progress = ProgressBar(config.generations, initial=len(trainer.records))
    trainer.callbacks.append(progress)
    try:
        result = trainer.run()
        folder.close(trainer)
    except KeyboardInterrupt as interrupt:  # Ctrl-C or SIGTERM: the checkpoint is intact
        progress.close()
        print(_interrupt_line(interrupt, out), file=sys.stderr)
        return interrupted_status(interrupt)
    except Exception as error:  # an env or worker failure mid-run: report it in one line
        progress.close()
        return fail(f"training failed: {type(error).__name__}: {error}", 1)
    finally:
        for cb in trainer.callbacks:
            close = getattr(cb, "close", None)
            if close is not None and cb is not folder and cb is not progress:
                close()
    progress.close()
    headline, details = summary(result, trainer, out)
    print(details, file=sys.stderr)
    print(headline)
    best = result.best
    describe = getattr(prepared.algorithm.encoding, "describe", None)
    if best is not None and describe is not None:  # an encoding's readable form (HyperGP's CPPFs)
        print(describe(best.genotype))
    return 0
