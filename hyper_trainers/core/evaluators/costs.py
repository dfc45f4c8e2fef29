"""What ``auto``'s choice between serial and process rests on: the cost model's constants,
the :class:`Costs` a probe of the env measures (:func:`probe_costs`), and the prediction and
verdict drawn from them (:func:`predict`, :func:`decide`, which returns a :class:`Choice`)."""

from __future__ import annotations

import math
import pickle
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, replace

import numpy as np

from hyper_trainers.core.envs import resolve_spec
from hyper_trainers.core.evaluators.base import (
    Choice,
    EvaluatorOptions,
    available_cores,
    chunk_size_for,
)
from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.rollout import Rollout, RolloutSpec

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
#: longest (fitted on 8 runs of the benchmark at 1 to 6 other runnable tasks on 2 cores). Used
#: only where the cores' ceiling could not be measured (:func:`cores_ceiling` measures it all).
STRAGGLER = 0.05
#: Iterations of the pure-Python loop :func:`cores_ceiling` times (about 0.03 s alone on the CI
#: machine type), in :data:`CEILING_TURNS` turns alone and split over the workers.
CEILING_WORK = 300_000
CEILING_TURNS = 7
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
        ceiling: how many times faster CPU-bound work ran split over the workers' processes
            than in one, on the wall clock, at the probe (:func:`cores_ceiling`): other tasks'
            load, cores shared with other guests and straggling in one number; None: not
            measured (it is then modelled from ``others``).
    """

    serial: BatchCost
    chunk: BatchCost
    steps: int
    transfer: float = 0.0
    build: float = 0.0
    others: float = 0.0
    probed: int = 0
    ceiling: float | None = None


def predict(
    costs: Costs, population: int, cores: int, workers: int, options: EvaluatorOptions
) -> tuple[float, float]:
    """Predicted seconds per generation, (serial, process), from measured costs.

    A serial generation runs its batches one after another; a process generation runs its
    chunks in waves of ``workers``, each wave as long as a chunk times :data:`CONTENTION`
    divided by what the cores give a worker, ``ceiling / workers``, plus the parameters'
    transfer and :data:`ROUND_TRIP_SECONDS`. Both paths are then slowed by the serial path's
    share of the ``cores`` beside the ``costs.others`` runnable tasks (at most one core per
    process). The ceiling is the measured one (``costs.ceiling``); where there is none, each
    worker's fair share of the cores beside those tasks against the serial path's, less
    :data:`STRAGGLER` per task (a generation waits for its slowest worker).
    """
    chunk = chunk_size_for(options, population, workers)
    serial_batches = math.ceil(population / options.chunk_size) if options.chunk_size else 1
    waves = math.ceil(math.ceil(population / chunk) / workers)
    serial_share = min(1.0, cores / (costs.others + 1))
    ceiling = costs.ceiling or modelled_ceiling(costs.others, cores, workers)
    serial = serial_batches * costs.serial.generation(costs.steps) / serial_share
    wave = costs.chunk.generation(costs.steps) * CONTENTION * workers / ceiling
    process = waves * wave / serial_share + costs.transfer + ROUND_TRIP_SECONDS
    return serial, process


def modelled_ceiling(others: float, cores: int, workers: int) -> float:
    """The ceiling :func:`cores_ceiling` would measure, modelled from the load: ``workers``
    processes' fair share of the ``cores`` beside ``others`` runnable tasks against one
    process's, less :data:`STRAGGLER` per task."""
    serial_share = min(1.0, cores / (others + 1))
    worker_share = min(1.0, cores / (others + workers))
    return workers * worker_share / serial_share / (1 + STRAGGLER * others)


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
    if costs.ceiling is not None:
        figures += f" (the cores' ceiling {costs.ceiling:.2f}x)"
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


#: The ceiling's loop in a bare interpreter, for :func:`cores_ceiling`: burns the number of
#: iterations each line of its input says and answers the seconds it took, until its input ends.
_BURNER = """import sys, time
for line in sys.stdin:
    t = time.perf_counter()
    x = 0.0
    for i in range(int(line)):
        x = (x * 0.5 + i) % 7.0
    sys.stdout.write("%r\\n" % (time.perf_counter() - t))
    sys.stdout.flush()
"""


def _burn(n: int) -> float:
    x = 0.0
    for i in range(n):
        x = (x * 0.5 + i) % 7.0
    return x


def cores_ceiling(
    workers: int, work: int = CEILING_WORK, turns: int = CEILING_TURNS
) -> float | None:
    """The cores' ceiling right now: how many times faster ``work`` iterations of a pure-Python
    loop finish split over ``workers`` processes (this one and ``workers - 1`` copies started
    here) than in this process alone, on the wall clock, the two in turns (ratio of the
    medians). What it takes in: other tasks' load, "cores" that share a physical core or a
    host with other guests (on the measured VM two busy processes ran 1.3-1.9 times as fast
    as one, and it moved by the minute) and the split waiting for its slowest part. Each part
    is timed where it runs, so that the pipes' latency, which a generation pays once (and
    the model as :data:`ROUND_TRIP_SECONDS`), is not counted in every turn: under heavy load
    it made the split slower than one process. None if the copies cannot be started."""
    if workers < 2:
        return None
    share = -(-work // workers)
    command = [sys.executable, "-I", "-S", "-c", _BURNER]
    copies: list[subprocess.Popen[bytes]] = []
    alone: list[float] = []
    split: list[float] = []
    try:
        for _ in range(workers - 1):
            copies.append(subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE))
        pipes = [(copy.stdin, copy.stdout) for copy in copies if copy.stdin and copy.stdout]
        for _ in range(turns + 1):  # the first split is not timed: the copies start up
            t = time.perf_counter()
            _burn(work)
            alone.append(time.perf_counter() - t)
            for to_copy, _ in pipes:
                to_copy.write(b"%d\n" % share)
                to_copy.flush()
            t = time.perf_counter()
            _burn(share)
            mine = time.perf_counter() - t
            split.append(max([mine] + [float(from_copy.readline()) for _, from_copy in pipes]))
    except (OSError, ValueError):  # a copy that could not start or died answers b""
        return None
    finally:
        for copy in copies:
            copy.kill()
            copy.wait()
    return min(float(workers), statistics.median(alone[1:]) / statistics.median(split[1:]))


def _horizon(spec: RolloutSpec) -> int | None:
    """The longest episode the env allows: ``max_steps`` or its time limit (None: unbounded)."""
    caps = [spec.max_steps, spec.env_kwargs.get("max_episode_steps")]
    try:
        caps.append(resolve_spec(spec.env_id).max_episode_steps)
    except Exception:  # an unknown id fails later, where the env is built
        pass
    bounded = [int(c) for c in caps if isinstance(c, int) and c > 0]
    return min(bounded) if bounded else None


def _runnable_others() -> float | None:
    """Tasks runnable on the machine right now besides this one (Linux's /proc/loadavg)."""
    try:
        with open("/proc/loadavg", "rb") as f:
            return max(0.0, float(f.read().split()[3].split(b"/")[0]) - 1.0)
    except (OSError, IndexError, ValueError):
        return None


@dataclass(frozen=True)
class _Search:
    """Where the probe's search for S stopped: ``steps`` (S), the ``longest`` episode of its last
    run, ``half`` (the run before the last: its steps and seconds) and ``last``, that last run's
    seconds (None: the episode cap allowed no run beyond one step)."""

    steps: int
    longest: int
    half: tuple[int, float]
    last: float | None


class _ProbeRuns:
    """The probe's rollouts of random networks, timed on :func:`unpreempted_clock`: the seconds
    they took in all (``spent``) and the load sampled at each (``others``); its stages, in
    order: :meth:`first_steps`, :meth:`search`, :meth:`batch_costs`."""

    def __init__(
        self, spec: RolloutSpec, params: NetworkParams, rollouts: dict[int, Rollout]
    ) -> None:
        self.spec = replace(spec, fitness="return")  # an info key may be reported only at the end
        self.params = params
        self.rollouts = rollouts  # batch size → the rollout holding its env
        self.spent = 0.0
        self.others: list[float] = []

    def run(self, size: int, steps: int) -> tuple[float, int]:
        """A run of ``size`` networks for ``steps``: (seconds, its longest episode's steps)."""
        load = _runnable_others()
        t = unpreempted_clock()
        spec = replace(self.spec, max_steps=steps)
        result = self.rollouts[size].run(spec, self.params[:size], 0)
        seconds = unpreempted_clock() - t
        self.spent += seconds
        if load is not None:
            self.others.append(load)
        return seconds, int(result.episode_lengths.max())

    def first_steps(self, chunk: int, serial_batch: int) -> tuple[float, dict[int, float]]:
        """Build both sizes' envs (the chunk's timed: the seconds returned first), then time
        each size's one-step run, best of two turns (so that a moment of load hits both alike);
        the builds are not counted in ``spent``."""
        t = time.perf_counter()
        self.run(chunk, 1)  # builds the chunk's env
        build = time.perf_counter() - t
        if serial_batch != chunk:
            self.run(serial_batch, 1)
        self.spent = 0.0
        first = {size: math.inf for size in self.rollouts}
        for _ in range(2):  # in turns, so that a moment of load hits both sizes alike
            for size in self.rollouts:
                first[size] = min(first[size], self.run(size, 1)[0])
        return build, first

    def search(self, size: int, first: float, cap: int, budget: float) -> _Search:
        """S for batches of ``size`` (whose one-step run took ``first`` seconds): doubling up to
        ``cap`` while every episode lasts the whole run and the budget allows."""
        steps, longest, seconds = 1, 1, first
        half = (1, seconds)  # the search's run before the last: (steps, seconds)
        last = None
        while steps < cap and longest == steps:
            # Stop once the steps, not the reset, dominate a run (a step's cost is a difference
            # of two runs: buried in the reset's noise, it came out 0 and predicted a 1000-robot
            # ViVAE generation 30x too fast) and the budget is spent: at 2S, this search run
            # and three turns of both sizes, about 11 runs at S.
            dominated = seconds >= STEPS_DOMINATE * first
            if steps > 1 and dominated and self.spent + 11 * seconds > budget:
                break
            half = (steps, seconds)
            steps = min(2 * steps, cap)
            seconds, longest = self.run(size, steps)
            last = seconds
        return _Search(steps, longest, half, last)

    def batch_costs(
        self, serial_batch: int, first: dict[int, float], search: _Search
    ) -> dict[int, BatchCost]:
        """Each size's :class:`BatchCost`: three turns of runs at S (the search's last run
        counting as the serial batch's first), a step's cost their best less the one-step run's
        over the steps beyond the first, scaled by how much dearer the serial batch's steps got
        along the episode."""
        steps, half = search.steps, search.half
        samples: dict[int, list[float]] = {size: [] for size in self.rollouts}
        ran = {size: 1 for size in self.rollouts}
        if search.last is not None:
            samples[serial_batch] = [search.last]
            ran[serial_batch] = search.longest
        for turn in range(3):
            for size in self.rollouts:
                if len(samples[size]) <= turn:
                    seconds, ran[size] = self.run(size, steps)
                    samples[size].append(seconds)
        average = {
            size: max(0.0, min(samples[size]) - first[size]) / max(1, ran[size] - 1)
            for size in self.rollouts
        }
        # A step's cost can grow along an episode (ViVAE's robots spread out and meet walls):
        # the serial batch's steps from S/2 to S, against its average over S, scale both sizes.
        growth = 1.0
        if half[0] > 1 and ran[serial_batch] == steps and average[serial_batch] > 0:
            late = (min(samples[serial_batch]) - half[1]) / (steps - half[0])
            growth = min(max(late / average[serial_batch], 1.0), MAX_GROWTH)
        return {size: BatchCost(first[size], average[size] * growth) for size in self.rollouts}


def _transfer_seconds(params: NetworkParams) -> float:
    """Seconds to pickle and unpickle ``params`` (what a generation sends its workers)."""
    t = time.perf_counter()
    pickle.loads(pickle.dumps(params, protocol=pickle.HIGHEST_PROTOCOL))
    return time.perf_counter() - t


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
    own = Rollout()
    rollouts = {serial_batch: rollout or own}
    if chunk != serial_batch:
        rollouts[chunk] = own
    horizon = _horizon(spec)
    runs = _ProbeRuns(spec, params, rollouts)
    try:
        build, first = runs.first_steps(chunk, serial_batch)
        search = runs.search(serial_batch, first[serial_batch], min(horizon or 4096, 4096), budget)
        timed = runs.batch_costs(serial_batch, first, search)
    finally:
        own.close()
    steps, longest = search.steps, search.longest
    # every probe episode ended: a generation is about this long; else until the cap
    gen_steps = longest if longest < steps else (horizon or steps)
    transfer = _transfer_seconds(params[:population])
    load = float(np.mean(runs.others)) if runs.others else 0.0
    ceiling = cores_ceiling(min(math.ceil(population / chunk), available_cores()))
    return Costs(
        timed[serial_batch], timed[chunk], gen_steps, transfer, build, load, steps, ceiling
    )
