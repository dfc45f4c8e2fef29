"""Drive ViVAE-Road-v0 with a HyperGP individual and save a picture of its path (as Fig. 1b).

``python examples/hypergp_trajectory.py RUN/best.json --out path.png`` reads a run folder's
``best.json``; ``--setting "mutation only" --seed 3`` picks a run from the paper benchmark's
``best.json`` instead. Prints the fitness (average speed / max speed), the distance driven and
the share of steps spent on road.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium
import numpy as np

import vivae_gym  # noqa: F401 (registers the env)
from hyper_trainers.core.adapter import SubstrateAdapter
from hyper_trainers.core.network import BatchedNetwork
from hyper_trainers.gp import CPPFEncoding, Individual
from vivae_gym.rendering import render_trajectory, save_png


def drive(individual: Individual, env_id: str = "ViVAE-Road-v0", seed: int = 0) -> dict:
    """One episode: positions (T, 2) px, the fitness and the share of steps on road."""
    env = gymnasium.make(env_id)
    adapter = SubstrateAdapter.from_env(env)
    params = CPPFEncoding().decode([individual], adapter.substrate)
    net = BatchedNetwork(params, 1, "bipolar_sigmoid", adapter.substrate.activation_steps)
    obs, info = env.reset(seed=seed)
    positions, on_road = [(info["x"], info["y"])], []
    done = False
    while not done:
        state = net.step(adapter.observation(obs[None]).reshape(1, 1, -1))
        action = adapter.action(state[..., adapter.substrate.output_indices].reshape(1, -1))[0]
        obs, _, terminated, truncated, info = env.step(action)
        positions.append((info["x"], info["y"]))
        # the sensor straight ahead on the nearest ring reads 0 on road
        grid = obs.reshape(env.unwrapped.observation_grid)
        on_road.append(float(grid[0, grid.shape[1] // 2]) < 0.5)
        done = terminated or truncated
    scenario = env.unwrapped.scenario
    env.close()
    return {
        "positions": np.array(positions),
        "fitness": float(info["average_speed"]),
        "odometer": float(info["odometer"]),
        "on_road": float(np.mean(on_road)),
        "scenario": scenario,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("best", type=Path, help="a run's best.json or the benchmark's best.json")
    p.add_argument("--setting", help="benchmark setting name (with --seed)")
    p.add_argument("--seed", type=int, default=0, help="benchmark run seed")
    p.add_argument("--out", type=Path, default=Path("trajectory.png"))
    args = p.parse_args()
    data = json.loads(args.best.read_text())
    genotype = (
        data["genotype"] if args.setting is None else data[args.setting][args.seed]["genotype"]
    )
    individual = Individual.from_json(genotype)
    run = drive(individual)
    save_png(render_trajectory(run["scenario"], run["positions"]), args.out)
    print(
        f"fitness {run['fitness']:.4f}, odometer {run['odometer']:.0f} px, "
        f"{100 * run['on_road']:.0f}% of steps with road just ahead; picture {args.out}"
    )
    for group, text in individual.formulas().items():
        print(f"  f_{group} = {text}")


if __name__ == "__main__":
    main()
