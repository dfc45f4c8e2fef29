"""``hyper-train``: train a controller on any Gymnasium env from the command line.

Settings are resolved in this order, later winning: built-in defaults, ``--config FILE`` (YAML or
JSON), the flags, then ``--set KEY=VALUE`` overrides. Any bad input exits with status 2 and a
one-line message before the run folder is created.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from typing import Any

from tqdm import tqdm

from hyper_trainers import __version__
from hyper_trainers.algorithms import ALGORITHMS
from hyper_trainers.envs import EnvError
from hyper_trainers.evaluators import EVALUATORS, EvaluationError
from hyper_trainers.experiment import prepare
from hyper_trainers.rollout import Evaluation
from hyper_trainers.run_folder import RunFolder
from hyper_trainers.train_config import (
    EnvConfig,
    EvaluatorConfig,
    SubstrateConfig,
    TrainConfig,
)
from hyper_trainers.trainer import GenerationRecord, Trainer
from hyper_trainers.typed_config import ConfigError, load_file, merge, nest, parse_override

PROG = "hyper-train"


class UsageError(Exception):
    """Bad command-line input; reported in one line with exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(message)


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
    parser = _Parser(
        prog=PROG,
        description="Evolve neural controllers for a Gymnasium env (HyperNEAT-style substrates).",
        epilog=_config_keys(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--env",
        metavar="ID",
        help="Gymnasium id, e.g. ViVAE-Road-v0, "
        "CartPole-v1 or module:EnvId (default: ViVAE-Road-v0)",
    )
    parser.add_argument("--algo", choices=list(ALGORITHMS), help=f"algorithm ({algos})")
    parser.add_argument("--generations", type=int, metavar="N", help="generation budget (50)")
    parser.add_argument(
        "--pop-size", type=int, metavar="N", help="population size (default: the algorithm's)"
    )
    parser.add_argument("--seed", type=int, metavar="S", help="run seed (0)")
    parser.add_argument(
        "--episodes", type=int, metavar="K", help="episodes per individual, averaged (1)"
    )
    parser.add_argument("--evaluator", choices=list(EVALUATORS), help="how to evaluate (serial)")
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
    return TrainConfig.from_dict(data)


class ProgressBar:
    """A tqdm bar over generations showing the generation's best and mean and the best so far."""

    def __init__(self, total: int | None) -> None:
        self._bar = tqdm(total=total, desc=PROG, unit="gen", file=sys.stderr, dynamic_ncols=True)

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


def _fail(message: str, status: int) -> int:
    first = str(message).strip().splitlines()[0] if str(message).strip() else "failed"
    print(f"{PROG}: error: {first}", file=sys.stderr)
    return status


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 done, 1 failed while training, 2 bad input)."""
    try:
        args = build_parser().parse_args(argv)
        config = resolve_config(args)
        prepared = prepare(config)
        out = prepared.out
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise UsageError(f"run folder '{out}' already exists and is not empty; choose --out")
        evaluator = prepared.make_evaluator()
    except (UsageError, ConfigError, EnvError, EvaluationError, ValueError) as error:
        return _fail(str(error), 2)

    config = prepared.config
    try:
        folder = RunFolder(
            out,
            prepared.config_json(),
            extra={
                "env": config.env.id,
                "algorithm": config.algorithm.name,
                "fitness_measure": config.env.fitness,
            },
        )
    except OSError as error:
        evaluator.close()
        return _fail(f"cannot create run folder '{out}': {error.strerror}", 2)
    print(f"{PROG}: run folder {out}", file=sys.stderr)
    progress = ProgressBar(config.generations)
    trainer = Trainer(
        prepared.algorithm,
        evaluator,
        prepared.adapter.substrate,
        prepared.budget,
        config.seed,
        callbacks=[folder, progress],
    )
    try:
        result = trainer.run()
    except KeyboardInterrupt:
        progress.close()
        print(
            f"{PROG}: interrupted; run folder {out} holds the finished generations", file=sys.stderr
        )
        return 130
    except Exception as error:  # an env or worker failure mid-run: report it in one line
        progress.close()
        return _fail(f"training failed: {type(error).__name__}: {error}", 1)
    finally:
        evaluator.close()
    progress.close()
    best = result.best
    fitness = "n/a" if best is None else f"{best.fitness:.6g} (generation {best.generation})"
    print(f"best fitness {fitness}; stopped by {result.stop_reason}; run folder {out}")
    describe = getattr(prepared.algorithm.encoding, "describe", None)
    if best is not None and describe is not None:  # an encoding's readable form (HyperGP's CPPFs)
        print(describe(best.genotype))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
