"""How fast is one generation? Serial against process evaluation, what ``auto`` picks, and the
neat-python idiom.

Four cases, each timed on every path in turns (serial, process, auto, serial, …) so that a
change of machine load hits them alike; a turn is :data:`TURN` consecutive generations of which
the first is not timed (see :func:`timed_interleaved`):

* ``vivae-100``: 100 recurrent controllers (the paper's substrate: 3×5 sensor inputs, a 3×3
  fully recurrent polar layer) × one 1000-step ViVAE episode;
* ``vivae-20`` and ``vivae-1000``: the same with 20 and 1000 controllers;
* ``slow-step``: 20 controllers on ``BusyStep-v0``, an env defined here whose step does a fixed
  amount of Python arithmetic (about 1 ms), 50 steps an episode: an env whose own step dominates.

Paths: (a) our serial evaluator (the whole population in one vector env, one batched network);
(b) our process evaluator on all cores (one chunk of the population per worker); auto: what
``--evaluator auto`` chooses after its probe (the choice and the probe's prediction are printed).
For vivae-100 also (c): a per-individual loop of ``env.step`` + neat-python's
``RecurrentNetwork.activate`` with the same weights, which cross-checks the fitness; and (d):
that loop spread over the workers by neat-python's ``ParallelEvaluator`` (a job per individual,
each worker keeping its env), the parallel peer of (b).

Targets (issue 14, on 2 cores): (b)/(a) speed-up ≥ 1.6 for vivae-1000 and ≥ 1.8 for slow-step;
auto never more than 5 % slower than the better of (a) and (b). For vivae-100: (a) ≤ 0.5 s per
generation, (c)/(a) ≥ 100 (issue 31; issue 14 asked for 15). Run on a quiet machine: the load
(``os.getloadavg``) is printed at the start and the end, as other processes slow the process
evaluator more (it waits for the slower of its workers).

The machine's own ceiling, measured in the same turns as the paths of every case (issue 31):
a fixed amount of pure-Python arithmetic (:data:`CEILING_WORK` iterations of the loop that
BusyStep burns) done by this process, then split over ``workers`` spawned processes; its
speed-up is what the cores give a CPU-bound job at that moment (on the shared VM two
processes of such a loop run 1.4–1.9× faster than one, and it moves). Each case prints
(a)/(b) as a fraction of it; the issue's goal is ≥ 0.9 of the ceiling at population 1000.

All four cases are followed by auto's threshold: its probe's predictions for ViVAE at
populations 10 to 1000 (no timing of generations), and where it starts to pick process.

Run: ``python benchmarks/evaluation_throughput.py`` (about 4 min on 2 cores; ``--quick``: about
40 s; ``--case vivae-1000`` one case; ``--env ID --pop N`` a case of your own).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

import gymnasium as gym
import numpy as np
from gymnasium import spaces

#: Python arithmetic per BusyStep step: about 1 ms on the 2-core CI machine type.
BUSY_WORK = 8000


def _burn(n: int, x: float) -> float:
    for i in range(n):
        x = (x * 0.5 + i) % 7.0
    return x


class BusyStep(gym.Env):
    """A 4-dim sine observation; each step burns ``work`` iterations of Python arithmetic (a
    stand-in for an env with an expensive simulator step); reward 1 when the action matches
    the sign of the first observation."""

    metadata = {"render_modes": []}

    def __init__(self, work: int = BUSY_WORK):
        self.work = work
        self.observation_space = spaces.Box(-1.0, 1.0, (4,), np.float64)
        self.action_space = spaces.Discrete(2)
        self._t, self._phase, self._x = 0, 0.0, 0.0

    def _obs(self) -> np.ndarray:
        return np.sin(self._phase + 0.3 * self._t + np.arange(4))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t, self._phase = 0, float(self.np_random.uniform(0, 2 * np.pi))
        return self._obs(), {}

    def step(self, action):
        self._x = _burn(self.work, self._x)
        reward = float(int(action) == int(self._obs()[0] > 0))
        self._t += 1
        return self._obs(), reward, False, False, {}


# Registered on import: spawn workers import this module by the env id's ``module:`` part.
if "BusyStep-v0" not in gym.registry:
    gym.register("BusyStep-v0", entry_point="evaluation_throughput:BusyStep", max_episode_steps=50)

#: case name → (env id, population)
CASES = {
    "vivae-20": ("ViVAE-Road-v0", 20),
    "vivae-100": ("ViVAE-Road-v0", 100),
    "vivae-1000": ("ViVAE-Road-v0", 1000),
    "slow-step": ("evaluation_throughput:BusyStep-v0", 20),
}
#: case → the (b)/(a) speed-up the issue asks for on 2 cores
PROCESS_TARGETS = {"vivae-1000": 1.6, "slow-step": 1.8}
#: case → (a)/(b) as a fraction of the machine's ceiling that issue 31 asks for
CEILING_TARGETS = {"vivae-1000": 0.9}
#: loop iterations of the ceiling's work: 0.2–0.3 s in one process on the CI machine type
CEILING_WORK = 2_400_000
AUTO_TOLERANCE = 1.05
#: (c)/(a), a generation against the neat-python loop, that issue 31 asks for (issue 14: 15)
GENERATION_TARGET = 100.0


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--case", choices=list(CASES), action="append", help="(default: all three)")
    p.add_argument("--env", help="a case of your own: this env id (with --pop)")
    p.add_argument("--pop", type=int, default=100, help="population of --env (100)")
    p.add_argument("--repeats", type=int, default=9, help="timed generations per path (9)")
    p.add_argument("--quick", action="store_true", help="3 repeats, (c) on 5 individuals")
    p.add_argument("--workers", type=int, default=None, help="process workers (all cores)")
    p.add_argument(
        "--baseline-individuals",
        type=int,
        default=20,
        help="run (c) on this many individuals and scale to the population (20; 0: skip)",
    )
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    if args.quick:
        args.repeats = min(args.repeats, 3)
        args.baseline_individuals = min(args.baseline_individuals, 5)
    return args


def neat_python_network(adapter, params, p):
    """Individual ``p`` of ``params`` as neat-python's ``RecurrentNetwork`` (bipolar neurons)."""
    from neat.nn import RecurrentNetwork

    def bipolar(z: float) -> float:
        return 2.0 / (1.0 + np.exp(-z)) - 1.0 if z > -60 else -1.0

    substrate = adapter.substrate
    n_in, n = substrate.n_inputs, substrate.n_neurons
    input_keys = [-(j + 1) for j in range(n_in)]
    outputs = [int(i) for i in substrate.output_indices]
    w_in, w_rec, b = params.w_in[p], params.w_rec[p], params.bias[p]
    node_evals = []
    for i in range(n):
        links = [(input_keys[j], float(w_in[i, j])) for j in range(n_in) if w_in[i, j]]
        links += [(j, float(w_rec[i, j])) for j in range(n) if w_rec[i, j]]
        node_evals.append((i, bipolar, sum, float(b[i]), 1.0, links))
    return RecurrentNetwork(input_keys, outputs, node_evals)


def neat_python_episode(env, adapter, net, seed):
    """One episode of ``net`` in ``env``, stepped one ``env.step`` at a time: its fitness."""
    obs, info = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        out = net.activate(adapter.observation(obs[None])[0].tolist())
        action = adapter.action(np.asarray([out]))[0]
        obs, reward, terminated, truncated, info = env.step(
            action.item() if action.ndim == 0 else action
        )
        total += float(reward)
        done = terminated or truncated
    return info["average_speed"] if env.spec.id.startswith("ViVAE") else total


def neat_python_generation(env_id, kwargs, adapter, params, seed, count):
    """(c): what a neat-python user writes; returns per-individual fitness and seconds."""
    env = gym.make(env_id, **kwargs)
    start = time.perf_counter()
    scores = [
        neat_python_episode(env, adapter, neat_python_network(adapter, params, p), seed + p)
        for p in range(count)
    ]
    seconds = time.perf_counter() - start
    env.close()
    return np.asarray(scores), seconds


class NeatPythonTask:
    """What (d)'s every job carries as neat-python's ``config``: the env and the adapter."""

    def __init__(self, env_id, kwargs, adapter, seed):
        self.env_id, self.kwargs, self.adapter, self.seed = env_id, kwargs, adapter, seed


class NeatPythonIndividual:
    """(d)'s genome: individual ``key``'s weights; ParallelEvaluator sets its ``fitness``."""

    def __init__(self, key, params):
        self.key, self.params, self.fitness = key, params, None


#: (d)'s env in each worker process, built at its first job and reused, as (c) reuses its env
_WORKER_ENV: dict[str, gym.Env] = {}


def neat_python_fitness(genome, task):
    """(d)'s ``eval_function(genome, config)``: one individual's episode in a worker."""
    if task.env_id not in _WORKER_ENV:
        _WORKER_ENV[task.env_id] = gym.make(task.env_id, **task.kwargs)
    net = neat_python_network(task.adapter, genome.params, 0)
    return neat_python_episode(_WORKER_ENV[task.env_id], task.adapter, net, task.seed + genome.key)


def neat_python_parallel(env_id, kwargs, adapter, params, seed, count, workers, repeats):
    """(d): (c)'s loop over ``workers`` processes by neat-python's ``ParallelEvaluator`` (its
    Pool started and every worker's env built before the timing); returns per-individual
    fitness and the median seconds of ``repeats`` evaluations."""
    import neat

    task = NeatPythonTask(env_id, kwargs, adapter, seed)
    genomes = [(p, NeatPythonIndividual(p, params[p])) for p in range(count)]
    times = []
    with neat.ParallelEvaluator(workers, neat_python_fitness) as evaluator:
        evaluator.evaluate(genomes[:1] * (2 * workers), task)  # every worker builds its env
        for _ in range(repeats):
            start = time.perf_counter()
            evaluator.evaluate(genomes, task)
            times.append(time.perf_counter() - start)
    return np.asarray([g.fitness for _, g in genomes]), statistics.median(times)


#: Generations each path runs per turn; the first of each turn is not timed (see below).
TURN = 3


def timed_count(repeats):
    """Timed generations per path: ``repeats`` rounded up to whole turns."""
    return -(-repeats // (TURN - 1)) * (TURN - 1)


def timed_interleaved(evaluators, params, seed, repeats):
    """Time each evaluator ``repeats`` times, taking turns (a, b, a, b, …) so that a change of
    machine load hits every path alike; returns their results and (median, best) seconds.

    Each turn runs :data:`TURN` consecutive generations and times all but the first: while
    one path has its turn the other's worker processes sit idle for seconds, and on the
    measured VM the first ~0.1 s after such a pause run slow, which a run never sees (its
    workers wait between generations only for ask/tell, milliseconds).
    """
    times = [[] for _ in evaluators]
    results = [None] * len(evaluators)
    turns = timed_count(repeats) // (TURN - 1)
    for _ in range(turns):
        for i, evaluate in enumerate(evaluators):
            results[i] = evaluate(params, seed)  # the turn's warm-up generation
            for _ in range(TURN - 1):
                t = time.perf_counter()
                results[i] = evaluate(params, seed)
                times[i].append(time.perf_counter() - t)
    return results, [(statistics.median(t), min(t)) for t in times]


class Ceiling:
    """The machine's parallel ceiling: :data:`CEILING_WORK` iterations of pure-Python arithmetic
    in this process (``one``) or split over ``workers`` spawned processes (``split``), both
    callable as an evaluator is (their arguments unused), so that :func:`timed_interleaved`
    times them in the same turns as the paths."""

    def __init__(self, workers: int, work: int = CEILING_WORK):
        from concurrent.futures import ProcessPoolExecutor
        from multiprocessing import get_context

        self.workers, self.work = workers, work
        # spawn, as the process evaluator's pool: workers start clean and persist
        self._pool = ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"))

    def one(self, params=None, seed=None) -> float:
        return _burn(self.work, 0.0)

    def split(self, params=None, seed=None) -> float:
        share = -(-self.work // self.workers)
        return sum(self._pool.map(_burn, [share] * self.workers, [0.0] * self.workers))

    def __enter__(self) -> Ceiling:
        self.split()  # spawns the workers
        return self

    def __exit__(self, *exc) -> None:
        self._pool.shutdown()


def make_spec(env_id):
    from hyper_trainers.core.adapter import SubstrateAdapter
    from hyper_trainers.core.envs import make_env, resolve_vectorization
    from hyper_trainers.core.rollout import RolloutSpec
    from hyper_trainers.core.traits import env_traits

    kwargs = {"sensor_grid": (3, 5)} if env_id.startswith("ViVAE") else {}
    env = make_env(env_id, kwargs)
    adapter = SubstrateAdapter.from_env(env)
    fitness = env_traits(env).default_fitness  # the env's own measure, as a run resolves it
    env.close()
    mode = resolve_vectorization(env_id, kwargs, "auto")
    return RolloutSpec(env_id, adapter, kwargs, fitness=fitness, vectorization=mode)


def fixed_cost_line(spec, params, seed, pop, workers, repeats):
    """CPU time per step of the population, of one worker's chunk and of 1 controller (the
    step's fixed cost), in this process: their ratio bounds (a)/(b), since every step of a
    chunk pays the fixed cost in full (see docs/benchmarks.md)."""
    from hyper_trainers.core.rollout import Rollout

    chunk = -(-pop // workers)
    rollout = Rollout()
    cpu = {size: math.inf for size in (pop, chunk, 1)}
    steps = {
        size: int(rollout.run(spec, params[:size], seed).episode_lengths.max()) for size in cpu
    }
    for _ in range(repeats):  # in turns, as above
        for size in cpu:
            t = time.process_time()
            rollout.run(spec, params[:size], seed)
            cpu[size] = min(cpu[size], time.process_time() - t)
    rollout.close()
    per_step = {size: 1e6 * cpu[size] / steps[size] for size in cpu}
    return (
        f"    CPU time per step of {pop} controllers {per_step[pop]:.1f} us, of one worker's "
        f"{chunk} {per_step[chunk]:.1f} us, of 1 {per_step[1]:.1f} us (the fixed cost): "
        f"(a)/(b) <= {cpu[pop] / cpu[chunk]:.2f}"
    )


def run_case(name, env_id, pop, args, checks):
    from hyper_trainers.core.evaluators.auto import AutoEvaluator
    from hyper_trainers.core.evaluators.base import EvaluatorOptions, available_cores
    from hyper_trainers.core.evaluators.process import ProcessEvaluator
    from hyper_trainers.core.evaluators.serial import SerialEvaluator

    spec = make_spec(env_id)
    s = spec.adapter.substrate
    rng = np.random.default_rng(args.seed)
    params = s.assemble(rng.uniform(-3.0, 3.0, (pop, s.n_parameters)))
    seed = 1000
    options = EvaluatorOptions(workers=args.workers)
    workers = args.workers or available_cores()
    print(
        f"\n== {name}: {env_id} ({spec.vectorization} vector mode), {pop} controllers "
        f"({s.n_inputs} inputs, {s.n_neurons} neurons), {workers} workers"
    )
    serial = SerialEvaluator(spec, options)
    t = time.perf_counter()
    serial.evaluate(params, seed)  # builds the vector env
    first = time.perf_counter() - t
    auto = AutoEvaluator(spec, options)
    t = time.perf_counter()
    choice = auto.choose(pop)
    probe = time.perf_counter() - t
    with ProcessEvaluator(spec, options) as process, auto, Ceiling(workers) as ceiling:
        t = time.perf_counter()
        process.evaluate(params, seed)  # spawns the workers; each builds its env
        startup = time.perf_counter() - t
        process.evaluate(params, seed)
        auto.evaluate(params, seed)
        paths = [serial.evaluate, process.evaluate, auto.evaluate, ceiling.one, ceiling.split]
        results, times = timed_interleaved(paths, params, seed, args.repeats)
    serial.close()
    (result_a, result_b, result_auto, _, _) = results
    (time_a, best_a), (time_b, best_b), (time_auto, _), (one, _), (split, _) = times
    steps = result_a.env_steps
    same_b = np.array_equal(result_a.fitness, result_b.fitness)
    same_auto = np.array_equal(result_a.fitness, result_auto.fitness)
    print(
        f"(a) serial             {time_a:8.3f} s/gen   (best {best_a:.3f}; "
        f"{steps / time_a:,.0f} env steps/s; first call incl. env build {first:.2f} s)"
    )
    print(
        f"(b) process x{workers:<2}          {time_b:8.3f} s/gen   (best {best_b:.3f}; first "
        f"call incl. spawn {startup:.2f} s; fitness identical to (a): {same_b})"
    )
    print(
        f"    auto -> {choice.name:7s}      {time_auto:8.3f} s/gen   (the {choice.name} "
        f"evaluator, timed on its own; probe {probe:.2f} s; fitness identical to (a): {same_auto})"
    )
    print(f"    auto's reason: {choice.reason}")
    ratio = time_a / time_b
    print(f"    (a)/(b) = {ratio:.2f} (of the best timings {best_a / best_b:.2f})")
    if name in PROCESS_TARGETS:
        checks.append((f"{name}: (a) / (b) speed-up", ratio, ">=", PROCESS_TARGETS[name]))
    top = one / split
    print(
        f"    ceiling: pure-Python loop, 1 process {one:.3f} s, split over {workers} "
        f"{split:.3f} s: {top:.2f}x; (a)/(b) is {ratio / top:.2f} of it"
    )
    if name in CEILING_TARGETS:
        checks.append((f"{name}: (a)/(b) of the ceiling", ratio / top, ">=", CEILING_TARGETS[name]))
    # auto runs the very evaluator it picked (its own timing differs by the machine's noise):
    # what can cost time is the pick
    picked = time_b if choice.name == "process" else time_a
    checks.append(
        (
            f"{name}: auto's pick / best of (a),(b)",
            picked / min(time_a, time_b),
            "<=",
            AUTO_TOLERANCE,
        )
    )
    if not (same_b and same_auto):
        checks.append((f"{name}: fitness identical", 0.0, ">=", 1.0))
    if env_id.startswith("ViVAE"):
        print(fixed_cost_line(spec, params, seed, pop, workers, min(args.repeats, 5)))
    if name == "vivae-100":
        checks.append((f"{name}: (a) seconds per generation", time_a, "<=", 0.5))
        if args.baseline_individuals:
            peers = (spec, params, seed, pop, workers, args)
            neat_python_lines(name, peers, result_a.fitness, time_a, time_b, checks)


def neat_python_lines(name, peers, fitness_a, time_a, time_b, checks):
    """(c) and (d), neat-python's loops, on the first individuals of the population (scaled
    to all of it), against (a) and (b); their fitness checked against (a)'s."""
    spec, params, seed, pop, workers, args = peers
    env_id, kwargs = spec.env_id, dict(spec.env_kwargs)
    count = min(args.baseline_individuals, pop)
    scores_c, part = neat_python_generation(env_id, kwargs, spec.adapter, params, seed, count)
    time_c = part * pop / count
    diff = float(np.max(np.abs(scores_c - fitness_a[:count])))
    scaled = f" (measured on {count}, scaled)" if count < pop else ""
    print(
        f"(c) neat-python loop   {time_c:8.3f} s/gen{scaled}   (max |fitness - (a)| = {diff:.2e})"
    )
    checks.append((f"{name}: (c) / (a) speed-up", time_c / time_a, ">=", GENERATION_TARGET))
    # (d) on whole rounds of the workers, so that none idles at the end of a generation
    count_d = min(pop, -(-count // workers) * workers)
    repeats = max(1, min(args.repeats, 3))
    scores_d, part = neat_python_parallel(
        env_id, kwargs, spec.adapter, params, seed, count_d, workers, repeats
    )
    time_d = part * pop / count_d
    diff = float(np.max(np.abs(scores_d - fitness_a[:count_d])))
    scaled = f" (measured on {count_d}, scaled)" if count_d < pop else ""
    print(
        f"(d) neat-python ParallelEvaluator x{workers:<2} {time_d:8.3f} s/gen{scaled}   (median "
        f"of {repeats}; max |fitness - (a)| = {diff:.2e}; (c)/(d) = {time_c / time_d:.2f})"
    )
    print(f"    (d)/(b) = {time_d / time_b:.1f}: our process evaluator against neat-python's")


def threshold_sweep(env_id, populations, workers):
    """auto's predictions over populations: where the process evaluator starts to pay, as
    probed (next to the load seen) and on idle cores (the same costs, no other tasks)."""
    from dataclasses import replace

    from hyper_trainers.core.evaluators.auto import AutoEvaluator
    from hyper_trainers.core.evaluators.base import EvaluatorOptions, available_cores
    from hyper_trainers.core.evaluators.costs import MIN_SPEEDUP, predict

    spec = make_spec(env_id)
    options = EvaluatorOptions(workers=workers)
    cores = available_cores()
    print(f"\n== auto's threshold on {env_id}: predicted seconds per generation (probe only)")
    first = {"probed": None, "idle": None}
    for pop in populations:
        with AutoEvaluator(spec, options) as auto:
            choice = auto.choose(pop)
        if auto.costs is None:
            print(f"    {pop:5d}: {choice.name} ({choice.reason})")
            continue
        serial, process = predict(auto.costs, pop, cores, choice.workers, options)
        idle_s, idle_p = predict(
            replace(auto.costs, others=0.0, ceiling=None), pop, cores, choice.workers, options
        )
        print(
            f"    {pop:5d}: serial {serial:7.3f} s, process {process:7.3f} s, ratio "
            f"{serial / process:4.2f} -> {choice.name} (next to {auto.costs.others:.1f} other "
            f"tasks); on idle cores ratio {idle_s / idle_p:4.2f}"
        )
        for key, ratio in (("probed", serial / process), ("idle", idle_s / idle_p)):
            if first[key] is None and ratio >= MIN_SPEEDUP:
                first[key] = pop
    print(
        f"    process pays (>= {MIN_SPEEDUP}x) from population {first['probed']} as probed, "
        f"{first['idle']} on idle cores (of {list(populations)})"
    )


def main() -> int:
    args = parse_args()
    # neat-python's ParallelEvaluator draws a tqdm progress bar per generation where tqdm is
    # installed; tqdm reads this when it is imported (with neat)
    os.environ.setdefault("TQDM_DISABLE", "1")
    from hyper_trainers.core.envs import EnvError
    from hyper_trainers.core.evaluators.base import available_cores

    if args.env:
        cases = {f"{args.env}-{args.pop}": (args.env, args.pop)}
    else:
        cases = {name: CASES[name] for name in (args.case or CASES)}
    load = os.getloadavg()
    print(
        f"{available_cores()} cores at hand; load average {load[0]:.2f} {load[1]:.2f} "
        f"{load[2]:.2f}; medians of {timed_count(args.repeats)} timed generations per path, "
        f"in turns of {TURN} (the first of each not timed)"
    )
    checks: list[tuple[str, float, str, float]] = []
    for name, (env_id, pop) in cases.items():
        try:
            run_case(name, env_id, pop, args, checks)
        except EnvError as error:
            print(f"cannot run case {name}: {error}", file=sys.stderr)
            return 2
    if not args.env and not args.case:
        threshold_sweep("ViVAE-Road-v0", (10, 20, 50, 100, 200, 500, 1000), args.workers)
    print()
    for name, value, op, target in checks:
        ok = value <= target if op == "<=" else value >= target
        print(f"{name:40s} {value:8.2f}   target {op} {target:<5}  {'PASS' if ok else 'MISS'}")
    load = os.getloadavg()
    print(f"load average at the end {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
