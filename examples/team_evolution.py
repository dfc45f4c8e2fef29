"""Evolve a team: one HyperNEAT controller on all four robots of the bundled ``convoy`` loop.

``python examples/team_evolution.py --out runs/convoy-team`` trains with ``hyper-train`` and
``--set env.robots=all``: every individual drives every robot of the scenario at once (each robot
with its own recurrent state), in one batch of population × robots, and scores the mean of the
robots' average speeds, as the ViVAE authors scored a shared controller. Then it drives the
best controller on the PettingZoo env (``vivae_gym.parallel_env``), prints each robot's average
speed and their mean (the logged fitness again) and saves the last frame, every robot drawn.
``--short`` is a few-second smoke run.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import vivae_gym
from hyper_trainers.cli import main as hyper_train
from hyper_trainers.evolution.replay import load_controller, load_prepared, network_policy
from vivae_gym.rendering import save_png


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/convoy-team")
    parser.add_argument("--generations", type=int, default=20)
    parser.add_argument("--short", action="store_true", help="a few-second smoke run")
    args = parser.parse_args()
    pop, steps, generations = (4, 60, 2) if args.short else (30, 1000, args.generations)
    out = Path(args.out)
    status = hyper_train(
        [
            "--algo", "hyperneat", "--pop-size", str(pop), "--generations", str(generations),
            "--seed", "1", "--evaluator", "serial", "--set", "env.robots=all",
            "--set", f"env.kwargs={{scenario: convoy, max_episode_steps: {steps}}}",
            "--out", str(out),
        ]
    )  # fmt: skip
    if status:
        raise SystemExit(status)

    # The best controller by hand on the PettingZoo env: one network copy per robot.
    prepared = load_prepared(out)
    controller = load_controller(out, prepared)
    act, reset = network_policy(controller.params, prepared.spec)
    env = vivae_gym.parallel_env(
        scenario="convoy", max_episode_steps=steps, render_mode="rgb_array"
    )
    agents = env.possible_agents
    observations, _ = env.reset(seed=controller.seeds[0])
    reset()
    while env.agents:
        actions = act(np.stack([observations[a] for a in agents]))
        observations, _, _, _, infos = env.step(dict(zip(agents, actions, strict=True)))
        frame = env.render()
    env.close()
    speeds = [infos[a]["average_speed"] for a in agents]
    for agent, speed in zip(agents, speeds, strict=True):
        print(f"{agent}: average speed {speed:.4f}")
    print(f"team of {len(agents)}: mean {np.mean(speeds):.6f}, logged {controller.fitness:.6f}")
    picture = save_png(frame, out / "team.png")
    print(f"last frame {picture}")


if __name__ == "__main__":
    main()
