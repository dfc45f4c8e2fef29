"""Evaluators: turn a population's network parameters into fitness, serially or in parallel.

All of them run the same :class:`~hyper_trainers.core.rollout.Rollout` on chunks of the population
and follow its seeding contract, so for one seed they return identical fitness:

* ``auto`` (the CLI's default): ``serial`` unless a short probe of the env at the population's
  size predicts ``process`` faster on the cores at hand (see :class:`AutoEvaluator`).
* ``serial``: the whole population in one vector env in this process (native vector mode when
  the env has a batch-independent one, else Gymnasium's sync vector env).
* ``process``: chunks on a spawn-context ``ProcessPoolExecutor``; a worker that dies (even by
  SIGKILL) breaks the pool, which is rebuilt and the unfinished chunks resubmitted.
* ``ray``: chunks as Ray tasks with retries, on a local Ray or a cluster (``ray_address``).
"""

from __future__ import annotations

import logging
import math
import multiprocessing
import os
import pickle
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, replace
from typing import Any, Protocol

import numpy as np

from hyper_trainers.core.envs import resolve_spec
from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.ray_session import import_ray, start_ray
from hyper_trainers.core.rollout import Evaluation, Rollout, RolloutSpec, run_chunk
from hyper_trainers.core.typed_config import ConfigError

log = logging.getLogger(__name__)


class EvaluationError(RuntimeError):
    """Evaluation failed for good (workers kept dying, or the env raised)."""


@dataclass(frozen=True)
class EvaluatorOptions:
    """Options shared by the evaluators (each ignores what it does not use).

    Attributes:
        workers: parallel workers; None means every core this process may use
            (:func:`available_cores`).
        chunk_size: individuals per task; None splits the population into one chunk per worker.
        ray_address: address of a running Ray cluster (``"auto"``, ``"ray://host:10001"``);
            None starts a local Ray.
        max_retries: how many times a lost chunk is resubmitted before giving up.
    """

    workers: int | None = None
    chunk_size: int | None = None
    ray_address: str | None = None
    max_retries: int = 3


class Evaluator(Protocol):
    """``evaluate(params, seed)`` → fitness and per-episode stats for every individual."""

    def evaluate(self, params: NetworkParams, seed: int) -> Evaluation: ...

    def close(self) -> None: ...


def chunk_bounds(pop: int, chunk_size: int) -> list[tuple[int, int]]:
    """[(start, stop), …] covering range(pop) in chunks of at most ``chunk_size``."""
    return [(a, min(a + chunk_size, pop)) for a in range(0, pop, max(1, chunk_size))]


#: Environment variable capping the cores an evaluator counts on (a study's Ray tasks set it
#: to 1: each run is one task on one CPU, as in the local pool).
CORES_VARIABLE = "HYPER_TRAIN_CORES"


def available_cores() -> int:
    """Cores this process may run on: ``$HYPER_TRAIN_CORES`` if set, else its CPU affinity
    where the OS has one (a container or ``taskset`` may allow fewer than ``os.cpu_count()``)."""
    override = os.environ.get(CORES_VARIABLE)
    if override is not None:
        if not override.strip().isdigit() or int(override) < 1:
            raise ConfigError(f"{CORES_VARIABLE} must be a positive integer, got {override!r}")
        return int(override)
    count = getattr(os, "process_cpu_count", None)  # Python >= 3.13
    if count is not None:
        return max(1, count() or 1)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # macOS, Windows
        return max(1, os.cpu_count() or 1)


def _workers(options: EvaluatorOptions) -> int:
    return max(1, options.workers or available_cores())


def _chunk_size(options: EvaluatorOptions, pop: int, workers: int) -> int:
    return options.chunk_size or max(1, math.ceil(pop / workers))


class SerialEvaluator:
    """The whole population as one batch in this process."""

    def __init__(self, spec: RolloutSpec, options: EvaluatorOptions | None = None) -> None:
        self.spec = spec
        self.options = options or EvaluatorOptions()
        self._rollout = Rollout()

    def evaluate(self, params: NetworkParams, seed: int) -> Evaluation:
        if self.options.chunk_size is None:
            return self._rollout.run(self.spec, params, seed, 0)
        parts = [
            self._rollout.run(self.spec, params[a:b], seed, a)
            for a, b in chunk_bounds(len(params), self.options.chunk_size)
        ]
        return Evaluation.concatenate(parts)

    def close(self) -> None:
        self._rollout.close()

    def __enter__(self) -> SerialEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ProcessEvaluator:
    """Chunks of the population on worker processes that survive a killed worker."""

    def __init__(self, spec: RolloutSpec, options: EvaluatorOptions | None = None) -> None:
        self.spec = spec
        self.options = options or EvaluatorOptions()
        self.workers = _workers(self.options)
        self._pool: ProcessPoolExecutor | None = None
        self.restarts = 0  # pools rebuilt after a worker died, over the evaluator's life

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            # spawn: workers start clean (no forked pymunk/pygame state, works on every OS).
            context = multiprocessing.get_context("spawn")
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=context)
        return self._pool

    def worker_pids(self) -> list[int]:
        """PIDs of the live worker processes (for monitoring; empty before the first call)."""
        processes = getattr(self._pool, "_processes", None) or {}
        return [p.pid for p in processes.values() if p.pid is not None]

    def evaluate(self, params: NetworkParams, seed: int) -> Evaluation:
        bounds = chunk_bounds(len(params), _chunk_size(self.options, len(params), self.workers))
        results: dict[int, Evaluation] = {}
        failures = 0
        while len(results) < len(bounds):
            pool = self._get_pool()
            futures: dict[Future[Evaluation], int] = {}
            try:
                for i, (a, b) in enumerate(bounds):
                    if i not in results:
                        futures[pool.submit(run_chunk, self.spec, params[a:b], seed, a)] = i
                for future in as_completed(futures):
                    results[futures[future]] = future.result()
            except BrokenProcessPool:
                for future, i in futures.items():  # keep chunks that finished before the break
                    if future.done() and not future.cancelled() and future.exception() is None:
                        results[i] = future.result()
                failures += 1
                self.restarts += 1
                self._shutdown()
                missing = len(bounds) - len(results)
                log.warning("a worker died; resubmitting %d chunk(s) on a new pool", missing)
                if failures > self.options.max_retries:
                    raise EvaluationError(
                        f"worker processes died {failures} times in one generation; giving up"
                    ) from None
        return Evaluation.concatenate([results[i] for i in range(len(bounds))])

    def _shutdown(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def close(self) -> None:
        self._shutdown()

    def __enter__(self) -> ProcessEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class RayEvaluator:
    """Chunks of the population as Ray tasks; Ray re-runs a task whose worker died."""

    def __init__(self, spec: RolloutSpec, options: EvaluatorOptions | None = None) -> None:
        self.spec = spec
        self.options = options or EvaluatorOptions()
        self._ray = ray = import_ray("the 'ray' evaluator")
        self._owns_ray = start_ray(self.options.ray_address, _workers(self.options))
        self.workers = int(ray.cluster_resources().get("CPU", 1))
        if self.options.workers:
            self.workers = min(self.workers, self.options.workers)
        self._task = ray.remote(max_retries=self.options.max_retries)(run_chunk)
        self._spec_ref = ray.put(spec)

    def evaluate(self, params: NetworkParams, seed: int) -> Evaluation:
        bounds = chunk_bounds(len(params), _chunk_size(self.options, len(params), self.workers))
        refs = [self._task.remote(self._spec_ref, params[a:b], seed, a) for a, b in bounds]
        try:
            return Evaluation.concatenate(self._ray.get(refs))
        except self._ray.exceptions.RayError as error:
            first = str(error).strip().splitlines()[0]
            raise EvaluationError(f"Ray evaluation failed: {first}") from None

    def close(self) -> None:
        if self._owns_ray and self._ray.is_initialized():
            self._ray.shutdown()
        self._owns_ray = False

    def __enter__(self) -> RayEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# The model's constants, measured on the 2-core CI machine type (docs/benchmarks.md).
#: Per generation, the process evaluator's own cost beyond its chunks: submitting them, waking
#: the workers, collecting the results (a one-step generation of 2 individuals: 2-3 ms).
ROUND_TRIP_SECONDS = 0.002
#: Starting a worker: a fresh Python importing the package and the env's module (its env build
#: is measured by the probe and added).
SPAWN_SECONDS = 1.5
#: A chunk in a worker, next to the other workers, against the same chunk alone in this process:
#: cores share caches and memory bandwidth, and the slowest worker sets the pace.
CONTENTION = 1.15
#: Under load, each other runnable task slows a process generation by this much more than its
#: fair share of the cores says: the generation waits for whichever worker was kept waiting
#: longest (fitted on 8 runs of the benchmark at 1 to 6 other runnable tasks on 2 cores).
STRAGGLER = 0.05
#: ``auto`` picks the process evaluator only if it is predicted at least this much faster.
MIN_SPEEDUP = 1.05
#: Wall-time budget of the probe's timed steps (env builds come on top), spent once a run of
#: S steps costs at least :data:`STEPS_DOMINATE` times a run of one (reset, network, a step).
PROBE_SECONDS = 1.0
STEPS_DOMINATE = 3.0
#: At most this much dearer a step late in the probe than on average over it counts (a bound
#: on one noisy sample's effect).
MAX_GROWTH = 4.0


@dataclass(frozen=True)
class BatchCost:
    """Seconds one rollout of a batch costs in this process: ``first`` is a generation's setup
    (network, reset) plus its first step, ``step`` each further step."""

    first: float
    step: float

    def generation(self, steps: int) -> float:
        """Seconds of a generation whose longest episode lasts ``steps``."""
        return self.first + max(0, steps - 1) * self.step


@dataclass(frozen=True)
class Costs:
    """What the choice between serial and process rests on, measured by :func:`probe_costs`.

    Attributes:
        serial: a rollout of the serial evaluator's batch (the population, or ``chunk_size``).
        chunk: a rollout of one process worker's chunk.
        steps: loop steps per generation: the probe's, if its episodes all ended, else the
            episode cap (``max_steps``, the env's time limit).
        transfer: pickling and unpickling the population's parameters (sent every generation).
        build: building a chunk's vector env (every worker does it once, at its first chunk).
        others: tasks runnable besides the probe, on average while it ran (other processes'
            load: the workers share the cores with them).
        probed: the steps the probe timed from an episode's start (what ``steps`` extrapolates
            from, at the cost of its later half's steps: where an env's step keeps getting
            dearer after them, the prediction is low by as much, for both paths alike).
    """

    serial: BatchCost
    chunk: BatchCost
    steps: int
    transfer: float = 0.0
    build: float = 0.0
    others: float = 0.0
    probed: int = 0


@dataclass(frozen=True)
class Choice:
    """What ``auto`` chose and why (recorded in a run's ``config.json``)."""

    name: str
    reason: str
    cores: int
    workers: int
    population: int
    serial_seconds: float | None = None  # predicted per generation
    process_seconds: float | None = None

    def as_dict(self) -> dict[str, Any]:
        data = asdict(self)
        return {"name": "auto", "chose": data.pop("name"), **data}


def predict(
    costs: Costs, population: int, cores: int, workers: int, options: EvaluatorOptions
) -> tuple[float, float]:
    """Predicted seconds per generation, (serial, process), from measured costs.

    A serial generation runs its batches one after another; a process generation runs its
    chunks in waves of ``workers`` (each wave as long as a chunk, times :data:`CONTENTION`),
    plus the parameters' transfer and :data:`ROUND_TRIP_SECONDS`. Each path gets its fair share
    of the ``cores`` next to the ``costs.others`` runnable tasks (at most one core per process),
    and the process path waits for its slowest worker (:data:`STRAGGLER`).
    """
    chunk = _chunk_size(options, population, workers)
    serial_batches = math.ceil(population / options.chunk_size) if options.chunk_size else 1
    waves = math.ceil(math.ceil(population / chunk) / workers)
    serial_share = min(1.0, cores / (costs.others + 1))
    worker_share = min(1.0, cores / (costs.others + workers))
    serial = serial_batches * costs.serial.generation(costs.steps) / serial_share
    process = (
        waves
        * costs.chunk.generation(costs.steps)
        * CONTENTION
        / worker_share
        * (1 + STRAGGLER * costs.others)
        + costs.transfer
        + ROUND_TRIP_SECONDS
    )
    return serial, process


def decide(
    costs: Costs | None,
    population: int,
    cores: int,
    options: EvaluatorOptions,
    generations: int | None = None,
) -> Choice:
    """Serial or process for ``population`` on ``cores`` (``costs`` None: not measured, which
    only a single worker allows). ``generations``, when known, charges the workers' start-up
    (:data:`SPAWN_SECONDS` plus the env build) to the process evaluator."""
    workers = min(options.workers or cores, cores, population)
    base = {"cores": cores, "workers": workers, "population": population}
    if workers < 2:
        why = "1 core" if cores < 2 else "1 worker"
        return Choice("serial", f"{why}: nothing to run in parallel", **base)
    if costs is None:
        return Choice("serial", "no measurement", **base)
    serial, process = predict(costs, population, cores, workers, options)
    startup = SPAWN_SECONDS + costs.build
    total_s = serial * (generations or 1)
    total_p = process * (generations or 1) + (startup if generations else 0.0)
    speedup = total_s / total_p if total_p > 0 else math.inf
    probed = f" (from its first {costs.probed} steps)" if 0 < costs.probed < costs.steps else ""
    figures = (
        f"a generation of {population} predicted{probed} {serial:.3g} s serially, "
        f"{process:.3g} s on {workers} workers"
    )
    if generations:
        figures += f" (+{startup:.2g} s to start them, over {generations} generations)"
    if costs.others >= 0.5:
        figures += f", next to {costs.others:.1f} other runnable tasks"
    name = "process" if speedup >= MIN_SPEEDUP else "serial"
    verdict = f"{speedup:.2f}x " + ("faster" if name == "process" else f"< {MIN_SPEEDUP}x")
    return Choice(
        name, f"{figures}: {verdict}", **base, serial_seconds=serial, process_seconds=process
    )


def unpreempted_clock() -> float:
    """Seconds, not counting the time this thread waited for a core (Linux's schedstat: wall
    time minus run-queue wait), so that other processes' load is not mistaken for the env's
    cost, while an env that sleeps or waits for I/O is still timed; the wall clock elsewhere."""
    try:
        with open("/proc/thread-self/schedstat", "rb") as f:
            waited = int(f.read().split()[1]) / 1e9
    except (OSError, IndexError, ValueError):
        waited = 0.0
    return time.perf_counter() - waited


def _horizon(spec: RolloutSpec) -> int | None:
    """The longest episode the env allows: ``max_steps`` or its time limit (None: unbounded)."""
    caps = [spec.max_steps, spec.env_kwargs.get("max_episode_steps")]
    try:
        caps.append(resolve_spec(spec.env_id).max_episode_steps)
    except Exception:  # an unknown id fails later, where the env is built
        pass
    caps = [int(c) for c in caps if isinstance(c, int) and c > 0]
    return min(caps) if caps else None


def _runnable_others() -> float | None:
    """Tasks runnable on the machine right now besides this one (Linux's /proc/loadavg)."""
    try:
        with open("/proc/loadavg", "rb") as f:
            return max(0.0, float(f.read().split()[3].split(b"/")[0]) - 1.0)
    except (OSError, IndexError, ValueError):
        return None


def probe_costs(
    spec: RolloutSpec,
    population: int,
    chunk: int,
    serial_batch: int | None = None,
    rollout: Rollout | None = None,
    budget: float = PROBE_SECONDS,
) -> Costs:
    """Measure :class:`Costs` by running the env at the batch sizes both evaluators would use
    with random networks (a seeded Generator of its own: the run's draws are untouched, and every
    generation resets its envs, so the results do not depend on the probe).

    Each size is timed for one step (best of two) and for S steps (best of three), the sizes in
    turns so that a moment of load hits both alike, on :func:`unpreempted_clock`; S doubles
    while the measurement stays within ``budget`` (a step's cost changes along an episode:
    ViVAE's robots start bunched), up to the episode cap, or until the probe's episodes all end
    (a run is then a whole generation). ``rollout`` (the serial
    evaluator's) keeps the serial batch's env for the run; the chunk's env is built here, timed,
    and closed. The load (other runnable tasks) is sampled at every run.
    """
    serial_batch = serial_batch or population
    substrate = spec.adapter.substrate
    rng = np.random.default_rng(0)
    params = substrate.assemble(rng.normal(size=(max(serial_batch, chunk), substrate.n_parameters)))
    probe = replace(spec, fitness="return")  # an info-key fitness may be reported only at the end
    own = Rollout()
    rollouts = {serial_batch: rollout or own}
    if chunk != serial_batch:
        rollouts[chunk] = own
    horizon = _horizon(spec)
    cap = min(horizon or 4096, 4096)
    others: list[float] = []
    spent = [0.0]

    def run(size: int, steps: int) -> tuple[float, int]:
        load = _runnable_others()
        t = unpreempted_clock()
        result = rollouts[size].run(replace(probe, max_steps=steps), params[:size], 0)
        seconds = unpreempted_clock() - t
        spent[0] += seconds
        if load is not None:
            others.append(load)
        return seconds, int(result.episode_lengths.max())

    try:
        t = time.perf_counter()
        run(chunk, 1)  # builds the chunk's env
        build = time.perf_counter() - t
        if serial_batch != chunk:
            run(serial_batch, 1)
        spent[0] = 0.0
        first = {size: math.inf for size in rollouts}
        for _ in range(2):  # in turns, so that a moment of load hits both sizes alike
            for size in rollouts:
                first[size] = min(first[size], run(size, 1)[0])
        steps, longest, seconds = 1, 1, first[serial_batch]
        half = (1, seconds)  # the search's run before the last: (steps, seconds)
        samples: dict[int, list[float]] = {size: [] for size in rollouts}
        ran = {size: 1 for size in rollouts}
        while steps < cap and longest == steps:
            # Stop once the steps, not the reset, dominate a run (a step's cost is a difference
            # of two runs: buried in the reset's noise, it came out 0 and predicted a 1000-robot
            # ViVAE generation 30x too fast) and the budget is spent: at 2S, this search run
            # and three turns of both sizes, about 11 runs at S.
            dominated = seconds >= STEPS_DOMINATE * first[serial_batch]
            if steps > 1 and dominated and spent[0] + 11 * seconds > budget:
                break
            half = (steps, seconds)
            steps = min(2 * steps, cap)
            seconds, longest = run(serial_batch, steps)
            samples[serial_batch] = [seconds]
            ran[serial_batch] = longest
        for turn in range(3):
            for size in rollouts:
                if len(samples[size]) <= turn:
                    seconds, ran[size] = run(size, steps)
                    samples[size].append(seconds)
        average = {
            size: max(0.0, min(samples[size]) - first[size]) / max(1, ran[size] - 1)
            for size in rollouts
        }
        # A step's cost can grow along an episode (ViVAE's robots spread out and meet walls):
        # the serial batch's steps from S/2 to S, against its average over S, scale both sizes.
        growth = 1.0
        if half[0] > 1 and ran[serial_batch] == steps and average[serial_batch] > 0:
            late = (min(samples[serial_batch]) - half[1]) / (steps - half[0])
            growth = min(max(late / average[serial_batch], 1.0), MAX_GROWTH)
        timed = {size: BatchCost(first[size], average[size] * growth) for size in rollouts}
    finally:
        own.close()
    # every probe episode ended: a generation is about this long; else until the cap
    gen_steps = longest if longest < steps else (horizon or steps)
    t = time.perf_counter()
    pickle.loads(pickle.dumps(params[:population], protocol=pickle.HIGHEST_PROTOCOL))
    transfer = time.perf_counter() - t
    load = float(np.mean(others)) if others else 0.0
    return Costs(timed[serial_batch], timed[chunk], gen_steps, transfer, build, load, steps)


class AutoEvaluator:
    """The serial evaluator, or the process evaluator where a probe predicts it faster.

    The choice is made once, by :meth:`choose` (the CLI calls it before the run starts, to print
    and record it) or at the first :meth:`evaluate`, for that batch's size. Both evaluators give
    identical fitness, so the choice changes only the speed. With one core (or ``workers=1``)
    nothing is probed: serial; so too in a process that multiprocessing started (the study's
    runs), as its parent already spreads the work over the cores.

    Args:
        cores: cores at hand (None: :func:`available_cores`).
        probe: ``(spec, population, chunk, serial_batch, rollout) -> Costs`` (tests inject one).
    """

    def __init__(
        self,
        spec: RolloutSpec,
        options: EvaluatorOptions | None = None,
        *,
        cores: int | None = None,
        probe: Callable[..., Costs] | None = None,
    ) -> None:
        self.spec = spec
        self.options = options or EvaluatorOptions()
        # A process that multiprocessing started (a study's run pool) shares the cores with its
        # siblings: its parent already spreads the work over them.
        self._nested = cores is None and multiprocessing.parent_process() is not None
        self.cores = 1 if self._nested else cores or available_cores()
        self._probe = probe or probe_costs
        self.choice: Choice | None = None
        self.costs: Costs | None = None
        self._serial = SerialEvaluator(spec, self.options)
        self._chosen: Evaluator | None = None

    def choose(self, population: int, generations: int | None = None) -> Choice:
        """Decide for batches of ``population`` (once; later calls return the first choice)."""
        if self.choice is not None:
            return self.choice
        workers = min(self.options.workers or self.cores, self.cores, population)
        failed = None
        if workers >= 2:
            chunk = _chunk_size(self.options, population, workers)
            serial_batch = min(self.options.chunk_size or population, population)
            try:
                self.costs = self._probe(
                    self.spec, population, chunk, serial_batch, self._serial._rollout
                )
            except Exception as error:  # the env's own failure: the first generation reports it
                failed = f"the probe failed ({type(error).__name__}: {error})"
        self.choice = decide(self.costs, population, self.cores, self.options, generations)
        if failed or self._nested:
            nested = "a worker of a process pool, whose parent spreads the work over the cores"
            self.choice = replace(self.choice, reason=failed or nested)
        log.info("evaluator auto chose %s: %s", self.choice.name, self.choice.reason)
        if self.choice.name == "process":
            self._serial.close()
            options = replace(self.options, workers=self.choice.workers)
            self._chosen = ProcessEvaluator(self.spec, options)
        else:
            self._chosen = self._serial
        return self.choice

    @property
    def chosen(self) -> Evaluator | None:
        """The evaluator doing the work (None before the choice)."""
        return self._chosen

    def evaluate(self, params: NetworkParams, seed: int) -> Evaluation:
        self.choose(len(params))
        assert self._chosen is not None
        return self._chosen.evaluate(params, seed)

    def close(self) -> None:
        self._serial.close()
        if self._chosen is not None:
            self._chosen.close()

    def __enter__(self) -> AutoEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


EvaluatorFactory = Callable[[RolloutSpec, EvaluatorOptions], Any]

#: Name → evaluator class; the CLI's ``--evaluator`` choices and the tests come from here.
EVALUATORS: dict[str, EvaluatorFactory] = {
    "auto": AutoEvaluator,
    "serial": SerialEvaluator,
    "process": ProcessEvaluator,
    "ray": RayEvaluator,
}


def make_evaluator(name: str, spec: RolloutSpec, options: EvaluatorOptions) -> Evaluator:
    """The evaluator registered as ``name`` (see :data:`EVALUATORS`), built for ``spec``."""
    try:
        factory = EVALUATORS[name]
    except KeyError:
        raise ValueError(
            f"unknown evaluator '{name}'; choose one of {', '.join(EVALUATORS)}"
        ) from None
    return factory(spec, options)
