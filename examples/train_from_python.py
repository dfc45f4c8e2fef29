"""Train HyperGP on ViVAE-Road-v0 from Python instead of the CLI, into a normal run folder.

``python examples/train_from_python.py --out runs/from-python --generations 5`` builds the same
parts ``hyper-train`` does (``prepare``), runs the Trainer with a run folder and a callback of
our own, then resumes the run for more generations, as ``hyper-train --resume`` would.
Afterwards ``hyper-train replay/plot/show runs/from-python`` work on it.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from hyper_trainers.core.trainer import Budget, Trainer
from hyper_trainers.runs.checkpoint import read_checkpoint
from hyper_trainers.runs.config import TrainConfig, run_identity
from hyper_trainers.runs.experiment import prepare
from hyper_trainers.runs.folder import RunFolder


class PrintBest:
    """A callback: print each generation's best; returning False would stop the run."""

    def on_generation(self, trainer, record, evaluation):
        print(f"generation {record.generation}: best {record.best_fitness:.4f}")
        return True


def build(config: TrainConfig, budget: Budget):
    prepared = prepare(config)
    folder = RunFolder(
        prepared.out,
        prepared.config_json(),
        extra={"env": config.env.id, "algorithm": config.algorithm.name, "seed": config.seed},
        run_id=run_identity(prepared.config),
    )
    evaluator = prepared.make_evaluator()
    trainer = Trainer(
        prepared.algorithm,
        evaluator,
        prepared.adapter.substrate,
        budget,
        config.seed,
        callbacks=[folder, PrintBest()],
    )
    return trainer, folder, evaluator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/from-python")
    parser.add_argument("--generations", type=int, default=4)
    args = parser.parse_args()
    config = TrainConfig.from_dict(
        {
            "env": {"id": "ViVAE-Road-v0"},
            "algorithm": {"name": "hypergp", "pop_size": 10, "offspring": 10},
            "generations": args.generations,
            "seed": 1,
            "out": args.out,
        }
    )
    trainer, folder, evaluator = build(config, Budget(generations=args.generations))
    try:
        result = trainer.run()
        folder.close(trainer)
    finally:
        evaluator.close()
    print(f"best {result.best.fitness:.4f} in generation {result.best.generation}")

    # Resume: a fresh trainer restored from the checkpoint, with a bigger budget.
    more = args.generations + 2
    trainer, folder, evaluator = build(replace(config, generations=more), Budget(generations=more))
    try:
        trainer.restore(*read_checkpoint(Path(args.out)))
        folder.resume(trainer)
        result = trainer.run()
        folder.close(trainer)
    finally:
        evaluator.close()
    print(f"after resuming: best {result.best.fitness:.4f}; run folder {args.out}")


if __name__ == "__main__":
    main()
