"""Evaluate on a Ray cluster: here a local one, started by the script (``ray start`` elsewhere).

``python examples/ray_cluster.py --out runs/ray`` starts a local Ray with 2 CPUs, trains HyperGP
with ``--evaluator ray --ray-address <that cluster>``, and shows that the fitness equals a
serial run's (episodes are seeded by individual, not by worker). On a real cluster, start it
with ``ray start --head`` and pass ``--ray-address auto`` (or ``ray://host:10001``) instead.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import ray

from hyper_trainers.cli import main as hyper_train

ARGS = "--algo hypergp --pop-size 8 --set algorithm.offspring=8 --generations 2 --seed 4"


def best_column(folder: Path) -> list[str]:
    with open(folder / "metrics.csv", newline="") as handle:
        return [row["best_fitness"] for row in csv.DictReader(handle)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/ray")
    args = parser.parse_args()
    out = Path(args.out)
    context = ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        address = context.address_info["address"]
        status = hyper_train(
            [*ARGS.split(), "--evaluator", "ray", "--ray-address", address, "--out", str(out)]
        )
        assert status == 0
    finally:
        ray.shutdown()
    assert hyper_train([*ARGS.split(), "--out", str(out) + "-serial"]) == 0
    same = best_column(out) == best_column(Path(str(out) + "-serial"))
    print(f"ray and serial runs give the same metrics: {same}")
    raise SystemExit(0 if same else 1)


if __name__ == "__main__":
    main()
