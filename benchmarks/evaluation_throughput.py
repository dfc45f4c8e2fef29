"""How fast is one generation? Our batched evaluators against what a neat-python user writes.

One generation = 100 recurrent controllers (the paper's substrate: 3×5 sensor inputs, a 3×3
fully recurrent polar layer) × one 1000-step ViVAE episode, evaluated by

  (a) our serial evaluator: the whole population in one native vector env, one batched network;
  (b) our process evaluator on all cores (chunks of the population per worker);
  (c) a per-individual loop of ``env.step`` + neat-python's ``RecurrentNetwork.activate`` with
      the same weights (the neat-python idiom),

and prints the times and ratios against the issue's targets: (a) ≤ 0.5 s per generation on one
core and ≥ 15× faster than (c); (b) ≥ 1.6× faster than (a) on 2 cores. (c) also cross-checks
correctness: its fitness must equal (a)'s. (a) and (b) are timed in turns, so that a change of
machine load hits both alike. It also prints the CPU times of the whole population and of one
worker's chunk in one process: their ratio bounds (a)/(b), since every step of a chunk pays
the step's fixed cost in full (see docs/benchmarks.md).

Run: ``python benchmarks/evaluation_throughput.py`` (``--help`` for options; ``--env`` runs the
same measurement on another env with a fixed episode length, e.g. Pendulum-v1).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

import numpy as np


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="ViVAE-Road-v0", help="env id (default: ViVAE-Road-v0)")
    p.add_argument("--pop", type=int, default=100, help="controllers per generation (100)")
    p.add_argument("--repeats", type=int, default=21, help="timed generations per path (21)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="process workers")
    p.add_argument(
        "--baseline-individuals",
        type=int,
        default=None,
        help="run (c) on this many individuals and scale to --pop (default: all)",
    )
    p.add_argument("--seed", type=int, default=0)
    return p.parse_args()


def neat_python_generation(env_id, kwargs, adapter, params, seed, count):
    """(c): what a neat-python user writes; returns per-individual fitness and seconds."""
    import gymnasium as gym
    from neat.nn import RecurrentNetwork

    def bipolar(z: float) -> float:
        return 2.0 / (1.0 + np.exp(-z)) - 1.0 if z > -60 else -1.0

    substrate = adapter.substrate
    n_in, n = substrate.n_inputs, substrate.n_neurons
    input_keys = [-(j + 1) for j in range(n_in)]
    outputs = [int(i) for i in substrate.output_indices]
    fitness_key = "average_speed" if env_id.startswith("ViVAE") else None
    env = gym.make(env_id, **kwargs)
    scores = []
    start = time.perf_counter()
    for p in range(count):
        w_in, w_rec, b = params.w_in[p], params.w_rec[p], params.bias[p]
        node_evals = []
        for i in range(n):
            links = [(input_keys[j], float(w_in[i, j])) for j in range(n_in) if w_in[i, j]]
            links += [(j, float(w_rec[i, j])) for j in range(n) if w_rec[i, j]]
            node_evals.append((i, bipolar, sum, float(b[i]), 1.0, links))
        net = RecurrentNetwork(input_keys, outputs, node_evals)
        obs, info = env.reset(seed=seed + p)
        total, done = 0.0, False
        while not done:
            out = net.activate(adapter.observation(obs[None])[0].tolist())
            action = adapter.action(np.asarray([out]))[0]
            obs, reward, terminated, truncated, info = env.step(
                action.item() if action.ndim == 0 else action
            )
            total += float(reward)
            done = terminated or truncated
        scores.append(info[fitness_key] if fitness_key else total)
    return np.asarray(scores), time.perf_counter() - start


def timed_interleaved(evaluators, params, seed, repeats):
    """Time each evaluator ``repeats`` times, taking turns (a, b, a, b, …) so that a change of
    machine load hits every path alike; returns their results and (median, best) seconds."""
    times = [[] for _ in evaluators]
    results = [None] * len(evaluators)
    for _ in range(repeats):
        for i, evaluate in enumerate(evaluators):
            t = time.perf_counter()
            results[i] = evaluate(params, seed)
            times[i].append(time.perf_counter() - t)
    return results, [(statistics.median(t), min(t)) for t in times]


def main() -> int:
    args = parse_args()
    from hyper_trainers.core.adapter import SubstrateAdapter
    from hyper_trainers.core.envs import EnvError, make_env, preset_for, resolve_vectorization
    from hyper_trainers.core.evaluators import EvaluatorOptions, ProcessEvaluator, SerialEvaluator
    from hyper_trainers.core.rollout import RolloutSpec

    kwargs = {"sensor_grid": (3, 5)} if args.env.startswith("ViVAE") else {}
    try:
        env = make_env(args.env, kwargs)
    except EnvError as error:
        print(f"cannot run the benchmark: {error}", file=sys.stderr)
        return 2
    adapter = SubstrateAdapter.from_env(env)
    env.close()
    mode = resolve_vectorization(args.env, kwargs, "auto")
    spec = RolloutSpec(
        args.env, adapter, kwargs, fitness=preset_for(args.env).fitness, vectorization=mode
    )
    s = adapter.substrate
    rng = np.random.default_rng(args.seed)
    params = s.assemble(rng.uniform(-3.0, 3.0, (args.pop, s.n_parameters)))
    seed = 1000

    print(
        f"env {args.env} ({mode} vector mode), {args.pop} controllers: {s.n_inputs} inputs, "
        f"{s.n_neurons} neurons, {s.n_parameters} weights; {os.cpu_count()} cores"
    )
    serial = SerialEvaluator(spec)
    t = time.perf_counter()
    serial.evaluate(params, seed)  # builds the vector env
    first = time.perf_counter() - t
    with ProcessEvaluator(spec, EvaluatorOptions(workers=args.workers)) as process:
        for _ in range(2):  # spawn the workers and let each build its env
            process.evaluate(params, seed)
        (result_a, result_b), ((time_a, best_a), (time_b, best_b)) = timed_interleaved(
            [serial.evaluate, process.evaluate], params, seed, args.repeats
        )
    steps = result_a.env_steps
    print(
        f"(a) serial batched      {time_a:8.3f} s/gen   (best {best_a:.3f}; "
        f"{steps / time_a:,.0f} env steps/s; first call incl. env build {first:.3f} s)"
    )
    same_b = np.array_equal(result_a.fitness, result_b.fitness)
    print(
        f"(b) process x{args.workers:<2}         {time_b:8.3f} s/gen   (best {best_b:.3f}; "
        f"fitness identical to (a): {same_b})"
    )

    # What bounds (a)/(b): a worker's chunk still costs a whole step's fixed part. CPU time of
    # the whole population and of one worker's chunk, in this process (best of the repeats).
    from hyper_trainers.core.rollout import Rollout

    chunk = -(-args.pop // args.workers)
    rollout = Rollout()
    cpu = {size: math.inf for size in (args.pop, chunk, 1)}  # 1: the per-step fixed cost
    steps = {}  # loop steps of each batch: its longest episode
    for size in cpu:
        steps[size] = int(rollout.run(spec, params[:size], seed).episode_lengths.max())
    for _ in range(args.repeats):  # in turns, as above
        for size in cpu:
            t = time.process_time()
            rollout.run(spec, params[:size], seed)
            cpu[size] = min(cpu[size], time.process_time() - t)
    rollout.close()
    per_step = {size: 1e6 * cpu[size] / steps[size] for size in cpu}
    print(
        f"    CPU time per step of {args.pop} controllers {per_step[args.pop]:.1f} us, of one "
        f"worker's {chunk} {per_step[chunk]:.1f} us, of 1 {per_step[1]:.1f} us (the fixed "
        f"cost): (a)/(b) <= {cpu[args.pop] / cpu[chunk]:.2f}"
    )

    count = min(args.baseline_individuals or args.pop, args.pop)
    scores_c, time_c_part = neat_python_generation(
        spec.env_id, kwargs, adapter, params, seed, count
    )
    time_c = time_c_part * args.pop / count
    diff = float(np.max(np.abs(scores_c - result_a.fitness[:count])))
    scaled = f" (measured on {count}, scaled)" if count < args.pop else ""
    print(
        f"(c) neat-python loop    {time_c:8.3f} s/gen{scaled}   (max |fitness - (a)| = {diff:.2e})"
    )

    print()
    checks = [
        ("(a) seconds per generation", time_a, "<=", 0.5),
        ("(c) / (a) speed-up", time_c / time_a, ">=", 15.0),
        ("(a) / (b) speed-up", time_a / time_b, ">=", 1.6),
    ]
    for name, value, op, target in checks:
        ok = value <= target if op == "<=" else value >= target
        print(f"{name:28s} {value:8.2f}   target {op} {target:<5}  {'PASS' if ok else 'MISS'}")
    print(
        f"(medians of {args.repeats} interleaved timings; (a)/(b) of the best timings: "
        f"{best_a / best_b:.2f})"
    )
    serial.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
