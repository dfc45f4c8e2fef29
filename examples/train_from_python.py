"""Train HyperGP on ViVAE-Road-v0 from Python instead of the CLI, into a normal run folder.

``python examples/train_from_python.py --out runs/from-python --generations 5`` runs the same
experiment ``hyper-train`` would (:func:`hyper_trainers.train`, from a typed config), with a
callback of our own, then resumes it for two more generations, as ``hyper-train --resume``
would. Afterwards ``hyper-train replay/plot/show runs/from-python`` work on it.
"""

from __future__ import annotations

import argparse

from hyper_trainers import TrainConfig, resume, train


class PrintBest:
    """A callback: print each generation's best; returning False would stop the run."""

    def on_generation(self, trainer, record, evaluation):
        print(f"generation {record.generation}: best {record.best_fitness:.4f}")
        return True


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
        }
    )
    result = train(config, out=args.out, callbacks=[PrintBest()], say=print)
    print(f"best {result.best_fitness:.4f} in {result.best_at}")
    print(result.description)  # the best's three CPPFs, as formulas

    # Resume: restored from the checkpoint, with a bigger budget.
    result = resume(args.out, generations=args.generations + 2, callbacks=[PrintBest()])
    print(f"after resuming: best {result.best_fitness:.4f}; run folder {result.out}")


if __name__ == "__main__":
    main()
