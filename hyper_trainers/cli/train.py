"""``hyper-train [flags]``: train a controller on any Gymnasium env.

Settings are resolved in this order, later winning: built-in defaults, ``--config FILE`` (YAML or
JSON), the flags, then ``--set KEY=VALUE`` overrides. Any bad input exits with status 2 and a
one-line message before the run folder is created. ``hyper-train --resume DIR`` continues a run
from its checkpoint. The run itself is :func:`hyper_trainers.training.train`'s: this module only
parses and prints.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys
import typing
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from hyper_trainers import training
from hyper_trainers.cli.parser import PROG, Parser, UsageError, fail
from hyper_trainers.core.callbacks import LOGGERS
from hyper_trainers.core.evaluators import EVALUATORS
from hyper_trainers.core.interrupts import interrupted_by, interrupted_status, sigterm_interrupts
from hyper_trainers.core.rollout import Evaluation
from hyper_trainers.core.trainer import GenerationRecord, Trainer
from hyper_trainers.core.typed_config import merge, nest, parse_override
from hyper_trainers.evolution.config import EvaluatorConfig, SubstrateConfig, TrainConfig
from hyper_trainers.runs.checkpoint import CheckpointError
from hyper_trainers.runs.config import EnvConfig
from hyper_trainers.runs.kind import Run, RunKind
from hyper_trainers.training import (
    RUN_KINDS,
    algorithm_names,
    kind_of_config,
    open_resumed,
    open_run,
    summary,
)
from hyper_trainers.training.kinds import kind_of
from hyper_trainers.training.run import config_data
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
    "timesteps": ["timesteps"],
    "log": ["log"],
}
#: the errors of bad input, reported in one line with exit status 2
BAD_INPUT: tuple[type[Exception], ...] = (UsageError, *training.BAD_INPUT)


def _config_keys() -> str:
    """The help epilog's key list, generated from the config dataclasses and the registries."""
    sections = {"env": EnvConfig, "substrate": SubstrateConfig, "evaluator": EvaluatorConfig}
    lines = ["config keys (for --config files and --set; see docs/cli.md):"]
    for name, cls in sections.items():
        lines.append(f"  {name}.{{{','.join(f.name for f in dataclasses.fields(cls))}}}")
    lines.append("  algorithm.{name,pop_size}")
    for kind in RUN_KINDS.values():
        for name in kind.algorithms:
            options = ",".join(f.name for f in dataclasses.fields(kind.options(name)))
            lines.append(f"  algorithm.{{{options}}}  (--algo {name})")
    skip = {*sections, "algorithm"}
    lines.append(
        "  " + ", ".join(f.name for f in dataclasses.fields(TrainConfig) if f.name not in skip)
    )
    lines.append(
        "ViVAE's scenarios: --set env.kwargs.scenario=NAME, a bundled name (road, arena, ...;\n"
        "  python -c 'import vivae_gym; print(vivae_gym.list_scenarios())' lists them) or an "
        "SVG path"
    )
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog=PROG,
        description="Evolve neural controllers for a Gymnasium env (HyperNEAT-style substrates). "
        "Look at runs with: hyper-train replay|plot|show DIR (each has --help); continue one "
        "with --resume DIR; run a whole study with: hyper-train study CONFIG.",
        epilog=_config_keys(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_experiment_flags(parser)
    _add_evaluator_flags(parser)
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
        "--log",
        action="append",
        choices=list(LOGGERS),
        metavar="NAME",
        help="also log each generation to tensorboard (DIR/tensorboard) or wandb "
        "(repeatable; config key log)",
    )
    parser.add_argument(
        "--tensorboard",
        action="store_true",
        help="the same as --log tensorboard",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    return parser


def _add_experiment_flags(parser: argparse.ArgumentParser) -> None:
    """What is trained: the env, the algorithm (its help lists every run kind's), the budget,
    the seed and the episodes an individual is scored on."""
    summaries = {name: text for kind in RUN_KINDS.values() for name, text in kind.summaries.items()}
    algos = "; ".join(f"{name}: {text}" for name, text in summaries.items())
    parser.add_argument(
        "--env",
        metavar="ID",
        help="Gymnasium id, e.g. ViVAE-Road-v0, "
        "CartPole-v1 or module:EnvId (default: ViVAE-Road-v0)",
    )
    parser.add_argument(
        "--algo",
        choices=algorithm_names(),
        help=f"algorithm ({algos})",
    )
    parser.add_argument("--generations", type=int, metavar="N", help="generation budget (50)")
    parser.add_argument(
        "--pop-size", type=int, metavar="N", help="population size (default: the algorithm's)"
    )
    parser.add_argument("--seed", type=int, metavar="S", help="run seed (0)")
    parser.add_argument(
        "--episodes", type=int, metavar="K", help="episodes per individual, averaged (1)"
    )


def _add_evaluator_flags(parser: argparse.ArgumentParser) -> None:
    """How the population is evaluated: the evaluator and its workers or Ray cluster."""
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


def _accepts(cls: Any, path: Sequence[str]) -> bool:
    """Whether the typed config ``cls`` has the key ``path`` (through nested dataclasses)."""
    hints = typing.get_type_hints(cls)
    if path[0] not in hints:
        return False
    inner = hints[path[0]]
    return len(path) == 1 or not dataclasses.is_dataclass(inner) or _accepts(inner, path[1:])


def _refuse_unused_flags(args: argparse.Namespace, kind: RunKind, algorithm: Any) -> None:
    """A flag whose key the run's kind does not have, named (``--generations`` for PPO)."""
    for dest, path in FLAG_KEYS.items():
        if dest == "algo" or getattr(args, dest) is None or _accepts(kind.config_type, path):
            continue
        users = [
            n for k in RUN_KINDS.values() if _accepts(k.config_type, path) for n in k.algorithms
        ]
        flag = "--" + dest.replace("_", "-")
        raise UsageError(
            f"{flag} is not used by --algo {algorithm} (it is for --algo {'/'.join(users)})"
        )


def resolve_config(args: argparse.Namespace) -> Any:
    """Merge defaults, the config file, flags and --set overrides into the run's typed config
    (a TrainConfig, or the config of another kind of run: PPO's)."""
    data: dict[str, Any] = config_data(args.config) if args.config else {}
    for dest, path in FLAG_KEYS.items():
        value = _loggers(args) or None if dest == "log" else getattr(args, dest)
        if value is not None:
            data = merge(data, nest(path, value))
    for item in args.set:
        path, value = parse_override(item)
        data = merge(data, nest(path, value))
    kind = kind_of(data)
    _refuse_unused_flags(args, kind, (data.get("algorithm") or {}).get("name", "cmaes"))
    return kind.config_from_dict(data)


def _loggers(args: argparse.Namespace) -> list[str]:
    """``--log`` names and ``--tensorboard``, each once, in order."""
    names = [*(args.log or []), *(["tensorboard"] if args.tensorboard else [])]
    return list(dict.fromkeys(names))


def _check_resume_flags(args: argparse.Namespace) -> None:
    """Only the budget may change when a run resumes."""
    allowed = {"resume", "generations", "target", "set", "log", "tensorboard", "checkpoint_every"}
    defaults = vars(build_parser().parse_args([]))
    given = [k for k, v in vars(args).items() if v != defaults.get(k) and k not in allowed]
    if given or args.set:
        flag = "--" + (given[0] if given else "set").replace("_", "-")
        raise UsageError(
            f"{flag} cannot be changed when resuming; only --generations, --target and --log"
        )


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


def say(message: str) -> None:
    print(f"{PROG}: {message}", file=sys.stderr)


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


def _interrupt_line(interrupt: BaseException, out: Path | None, kind: RunKind | None = None) -> str:
    if out is not None and (out / "config.json").exists():
        if kind is not None and not kind.resumable:
            return (
                f"{PROG}: {interrupted_by(interrupt)}; {out} holds the evaluations so far "
                f"({kind.title} runs cannot be resumed)"
            )
        return (
            f"{PROG}: {interrupted_by(interrupt)}; run folder {out} holds the finished "
            f"generations; continue with: {PROG} --resume {out}"
        )
    return f"{PROG}: {interrupted_by(interrupt)} before the run started; nothing was written"


def _open(args: argparse.Namespace, stack: contextlib.ExitStack, where: list[Path]) -> Run:
    """The run the command line asks for, opened (checked, its folder claimed) on ``stack``."""
    if args.checkpoint_every is not None and args.checkpoint_every < 0:
        raise UsageError(f"--checkpoint-every must be >= 0, got {args.checkpoint_every}")
    if args.resume:
        _check_resume_flags(args)
        where.append(Path(args.resume))
        run = open_resumed(
            args.resume,
            generations=args.generations,
            target=args.target,
            log=_loggers(args) or None,
            checkpoint_every=args.checkpoint_every,
            say=say,
        )
    else:
        run = open_run(resolve_config(args), checkpoint_every=args.checkpoint_every, say=say)
        where.append(run.out)
    stack.callback(run.close)
    return run


def _train(argv: list[str], stack: contextlib.ExitStack, where: list[Path]) -> int:
    try:
        run = _open(build_parser().parse_args(argv), stack, where)
    except BAD_INPUT as error:
        return fail(str(error), 2)
    except CheckpointError as error:
        return fail(f"cannot resume: {error}", 2)
    kind = kind_of_config(run.config)
    progress = (
        ProgressBar(run.config.generations, run.generation) if kind.counts_generations else None
    )
    try:
        result = run.train([] if progress is None else [progress])
    except KeyboardInterrupt as interrupt:  # Ctrl-C or SIGTERM: the checkpoint is intact
        if progress is not None:
            progress.close()
        print(_interrupt_line(interrupt, run.out, kind), file=sys.stderr)
        return interrupted_status(interrupt)
    except Exception as error:  # an env or worker failure mid-run: report it in one line
        if progress is not None:
            progress.close()
        return fail(f"training failed: {type(error).__name__}: {error}", 1)
    if progress is not None:
        progress.close()
    headline, details = summary(result, kind)
    print(details, file=sys.stderr)
    print(headline)
    if result.description is not None:  # an encoding's readable form (HyperGP's CPPFs)
        print(result.description)
    return 0
