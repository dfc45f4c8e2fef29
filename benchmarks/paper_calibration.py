"""Calibrate the paper's task: which scenario, episode length, fitness scale and sensor radii make
this simulator's numbers mean what the paper's meant (docs/results.md, "The paper's task").

The paper gives three statements about its task that a setting can be held against without
looking at its generation counts (those are the results to be tested): "0.65 is very common in
the initial population" (Fig. 3b), 0.83 "is enough for the robot to follow the road", and about
0.88 is the best. For every setting of the sweep (scenario ``road``/``paper`` × episode length
1000/2000 × sensor ring radii × fitness scale ``top_speed``/``road_speed``) this prints:

* the random generation 0 (``--gen0-seeds`` × ``--gen0-size`` HyperGP individuals): its mode
  (the most common fitness, to 0.01), the share in 0.60–0.70 and the share ≥ 0.83;
* constant actions: a tie (1, 1), which the ViVAE control law turns left every step, and a
  right-turner (0.99, 1);
* a scripted controller that drives the loop: waypoints round the road (and round the blocks on
  ``paper``), steered from the env's privileged x, y and heading, slowing down to turn — an
  oracle for what following the road scores, not a learned controller;
* HyperGP mutation only (population 50, ``offspring`` 50 or 100 per generation): the first
  generation whose best reaches 0.83, per seed (``--seeds``), capped at ``--generations``.

A fitness scale only changes the unit (``road_speed`` = ``top_speed`` × 50/48, exactly), and
HyperGP's tournaments and survivor selection depend only on the order of fitness values, so one
simulation serves both scales: each run's curve is read at 0.83 on both.

Run: ``python benchmarks/paper_calibration.py [--quick] [--out DIR]`` (about 15 min on 2 cores;
``--quick`` a minute). Writes ``DIR/calibration.csv``, ``DIR/calibration.md`` and
``DIR/runs.csv`` (default ``benchmarks/results/paper_calibration``).
"""

from __future__ import annotations

import argparse
import csv
import itertools
import math
import os
import statistics
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import vivae_gym  # noqa: F401  (registers ViVAE-Road-v0)
from hyper_trainers.core.rollout import generation_seed
from hyper_trainers.core.trainer import Budget, Trainer
from hyper_trainers.evolution.config import TrainConfig
from hyper_trainers.evolution.prepare import prepare

TARGET = 0.83
#: road_speed fitness = top_speed fitness × this (top speed 50 px/s, cruising on road 48 px/s)
ROAD_SCALE = 50.0 / 48.0
RADII = ((15.0, 45.0), (10.0, 30.0), (20.0, 60.0))
SCENARIOS = ("road", "paper")
STEPS = (1000, 2000)
OFFSPRING = (50, 100)

#: waypoints round each loop, in driving order from the start pose (px)
LOOPS: dict[str, list[tuple[float, float]]] = {
    "road": [
        (280, 70), (370, 70), (560, 66), (576, 100), (576, 400), (540, 416), (420, 416),
        (320, 300), (240, 416), (90, 416), (64, 380), (64, 90), (100, 64),
    ],
    "paper": [
        (570, 70), (140, 70), (182, 122), (204, 165), (208, 200), (208, 238), (150, 264),
        (140, 340), (570, 340),
    ],
}  # fmt: skip


@dataclass(frozen=True)
class Setting:
    scenario: str
    steps: int
    radii: tuple[float, float]

    def env_kwargs(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "sensor_radii": list(self.radii),
            "max_episode_steps": self.steps,
        }

    @property
    def label(self) -> str:
        return f"{self.scenario} {self.steps} r{self.radii[0]:g}-{self.radii[1]:g}"


def config(setting: Setting, seed: int, pop_size: int, offspring: int) -> TrainConfig:
    return TrainConfig.from_dict(
        {
            "env": {"id": "ViVAE-Road-v0", "kwargs": setting.env_kwargs()},
            "algorithm": {
                "name": "hypergp",
                "pop_size": pop_size,
                "offspring": offspring,
                "mutation_probability": 1.0,
                "recombination_probability": 0.0,
            },
            "seed": seed,
            "out": "unused",
        }
    )


def generation_zero(setting: Setting, seeds: int, size: int) -> np.ndarray:
    """The fitness (top_speed scale) of ``seeds`` × ``size`` random HyperGP individuals."""
    fitness = []
    for seed in range(seeds):
        prepared = prepare(config(setting, 1000 + seed, size, 1))
        evaluator = prepared.make_evaluator()
        try:
            algorithm = prepared.algorithm
            params = algorithm.encoding.decode(algorithm.ask(), prepared.adapter.substrate)
            fitness.append(evaluator.evaluate(params, generation_seed(1000 + seed, 0)).fitness)
        finally:
            evaluator.close()
    return np.concatenate(fitness)


def constant(setting: Setting, action: Sequence[float]) -> float:
    env = gym.make("ViVAE-Road-v0", **setting.env_kwargs())
    env.reset(seed=0)
    a = np.asarray(action, np.float32)
    for _ in range(setting.steps):
        _, _, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            break
    env.close()
    return float(info["average_speed"])


def waypoint_drive(setting: Setting, gain: float, reach: float, slowest: float) -> float:
    """The scripted loop driver: full thrust towards the next waypoint, less the more it must
    turn (the ViVAE law turns faster the slower the robot goes)."""
    env = gym.make("ViVAE-Road-v0", **setting.env_kwargs())
    _, info = env.reset(seed=0)
    points, i = LOOPS[setting.scenario], 0
    for _ in range(setting.steps):
        x, y, heading = info["x"], info["y"], info["heading"]
        tx, ty = points[i % len(points)]
        if math.hypot(tx - x, ty - y) < reach:
            i += 1
            tx, ty = points[i % len(points)]
        error = (math.atan2(tx - x, y - ty) - heading + math.pi) % (2 * math.pi) - math.pi
        thrust = max(slowest, 1.0 - gain * abs(error))
        action = np.array([thrust * (0.98 if error > 0 else 1.0), thrust], np.float32)
        _, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    env.close()
    return float(info["average_speed"])


def loop_driver(setting: Setting) -> float:
    """The best scripted loop driver over a small grid of its three gains."""
    grid = itertools.product((0.6, 1.0, 1.5, 2.5, 4.0), (10, 15, 25, 40), (0.05, 0.1, 0.25))
    return max(waypoint_drive(setting, *g) for g in grid)


def evolve(job: tuple[Setting, int, int, int]) -> dict[str, Any]:
    """One HyperGP mutation-only run until its best reaches 0.83 (top speed) or the cap."""
    setting, offspring, seed, generations = job
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    prepared = prepare(config(setting, seed, 50, offspring))
    evaluator = prepared.make_evaluator()
    try:
        budget = Budget(generations=generations, target_fitness=TARGET)
        trainer = Trainer(prepared.algorithm, evaluator, prepared.adapter.substrate, budget, seed)
        start = time.perf_counter()
        result = trainer.run()
        seconds = time.perf_counter() - start
    finally:
        evaluator.close()
    curve = [r.best_so_far for r in result.records]
    return {
        "setting": setting.label,
        "offspring": offspring,
        "seed": seed,
        "top_speed": first(curve, TARGET),
        "road_speed": first(curve, TARGET / ROAD_SCALE),
        "final_best": curve[-1],
        "generations": len(curve),
        "seconds": round(seconds, 2),
    }


def first(curve: Sequence[float], level: float) -> int | None:
    return next((g for g, f in enumerate(curve) if f >= level), None)


def distribution(fitness: np.ndarray) -> tuple[float, float, float]:
    """(mode to 0.01, share in [0.60, 0.70], share >= 0.83)."""
    values, counts = np.unique(np.round(fitness, 2), return_counts=True)
    mode = float(values[np.argmax(counts)])
    share = float(np.mean((fitness >= 0.60) & (fitness <= 0.70)))
    return mode, share, float(np.mean(fitness >= TARGET))


def hits_text(hits: Sequence[int | None], cap: int) -> str:
    return ", ".join(f">{cap - 1}" if h is None else str(h) for h in hits)


def median_text(hits: Sequence[int | None]) -> str:
    values = [math.inf if h is None else h for h in hits]
    median = statistics.median(values)
    return "never" if median == math.inf else f"{median:g}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=5, help="HyperGP runs per setting (5)")
    parser.add_argument("--generations", type=int, default=60, help="cap per run (60)")
    parser.add_argument("--gen0-seeds", type=int, default=4)
    parser.add_argument("--gen0-size", type=int, default=200)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--quick", action="store_true", help="2 seeds, 10 generations, road 1000")
    parser.add_argument(
        "--out", type=Path, default=Path("benchmarks/results/paper_calibration"), metavar="DIR"
    )
    args = parser.parse_args()
    settings = [Setting(s, n, r) for s, n, r in itertools.product(SCENARIOS, STEPS, RADII)]
    if args.quick:
        args.seeds, args.generations, args.gen0_seeds, args.gen0_size = 2, 10, 1, 50
        settings = [Setting("paper", 1000, RADII[0]), Setting("road", 1000, RADII[0])]
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()

    jobs = [
        (s, o, seed, args.generations)
        for s in settings
        for o in OFFSPRING
        for seed in range(args.seeds)
    ]
    jobs.sort(key=lambda j: -j[0].steps * j[1])  # the longest first
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        future_runs = pool.map(evolve, jobs)
        static: dict[str, dict[str, Any]] = {}
        for s in settings:  # the cheap measurements, in this process, while the pool runs
            gen0 = generation_zero(s, args.gen0_seeds, args.gen0_size)
            static[s.label] = {
                "gen0": gen0,
                "tie": constant(s, (1.0, 1.0)),
                "right": constant(s, (0.99, 1.0)),
                "loop": loop_driver(s),
            }
            print(f"{s.label}: measured generation 0 and the fixed controllers", flush=True)
        runs = list(future_runs)

    with (args.out / "runs.csv").open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(runs[0]))
        writer.writeheader()
        writer.writerows(runs)
    rows = []
    for s in settings:
        m = static[s.label]
        for scale, factor in (("top_speed", 1.0), ("road_speed", ROAD_SCALE)):
            mode, share, reach = distribution(m["gen0"] * factor)
            row: dict[str, Any] = {
                "scenario": s.scenario,
                "steps": s.steps,
                "radii": f"{s.radii[0]:g}-{s.radii[1]:g}",
                "scale": scale,
                "gen0_mode": round(mode, 2),
                "gen0_share_0.60-0.70": round(share, 3),
                "gen0_share_>=0.83": round(reach, 3),
                "tie": round(m["tie"] * factor, 3),
                "right_turner": round(m["right"] * factor, 3),
                "loop_driver": round(m["loop"] * factor, 3),
            }
            for o in OFFSPRING:
                hits = [r[scale] for r in runs if r["setting"] == s.label and r["offspring"] == o]
                row[f"first_0.83_offspring{o}"] = hits_text(hits, args.generations)
                row[f"median_offspring{o}"] = median_text(hits)
            rows.append(row)
    with (args.out / "calibration.csv").open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    header = (
        "| scenario | steps | radii (px) | scale | gen 0 mode | gen 0 in 0.60–0.70 | "
        "gen 0 ≥ 0.83 | tie | right-turner | loop driver | first gen ≥ 0.83, "
        "offspring 50 (median) | offspring 100 (median) |"
    )
    lines = [header, "|" + "---|" * 12]
    for r in rows:
        lines.append(
            f"| {r['scenario']} | {r['steps']} | {r['radii']} | {r['scale']} | "
            f"{r['gen0_mode']:.2f} | {r['gen0_share_0.60-0.70']:.0%} | "
            f"{r['gen0_share_>=0.83']:.1%} | {r['tie']:.3f} | {r['right_turner']:.3f} | "
            f"{r['loop_driver']:.3f} | {r['first_0.83_offspring50']} "
            f"({r['median_offspring50']}) | {r['first_0.83_offspring100']} "
            f"({r['median_offspring100']}) |"
        )
    minutes = (time.perf_counter() - start) / 60
    lines.append(
        f"\n{args.seeds} seeds per cell, capped at {args.generations} generations (>"
        f"{args.generations - 1}: not reached); generation 0: {args.gen0_seeds} × "
        f"{args.gen0_size} individuals; {minutes:.1f} min on {args.workers} workers."
    )
    (args.out / "calibration.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))
    print(f"wrote {args.out / 'calibration.md'}, calibration.csv and runs.csv")


if __name__ == "__main__":
    main()
