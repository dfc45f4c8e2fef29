import csv
import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from hyper_testing import requires_vivae

from hyper_trainers.core.adapter import SubstrateAdapter
from hyper_trainers.core.evaluators import EVALUATORS, make_evaluator
from hyper_trainers.core.evaluators.auto import AutoEvaluator
from hyper_trainers.core.evaluators.base import (
    OPTION_NAMES,
    Evaluator,
    EvaluatorOptions,
    chunk_bounds,
)
from hyper_trainers.core.evaluators.costs import (
    CONTENTION,
    MIN_SPEEDUP,
    ROUND_TRIP_SECONDS,
    STRAGGLER,
    BatchCost,
    Costs,
    cores_ceiling,
    decide,
    modelled_ceiling,
    predict,
    probe_costs,
)
from hyper_trainers.core.evaluators.process import ProcessEvaluator
from hyper_trainers.core.evaluators.serial import SerialEvaluator
from hyper_trainers.core.interrupts import Terminated
from hyper_trainers.core.rollout import Evaluation, Rollout, RolloutSpec, run_chunk


def make_spec(env_id="CartPole-v1", kwargs=None, **kw) -> RolloutSpec:
    adapter = SubstrateAdapter.from_env(gym.make(env_id, **(kwargs or {})), hidden=2)
    return RolloutSpec(env_id, adapter, dict(kwargs or {}), **kw)


def params_for(spec, pop, seed=0):
    s = spec.adapter.substrate
    return s.assemble(np.random.default_rng(seed).normal(size=(pop, s.n_parameters)))


def test_ray_is_imported_only_when_chosen():
    code = (
        "import sys, hyper_trainers.cli.train, hyper_trainers.core.evaluators; "
        "sys.exit('ray' in sys.modules)"
    )
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_chunk_bounds_cover_the_population():
    assert chunk_bounds(7, 3) == [(0, 3), (3, 6), (6, 7)]
    assert chunk_bounds(2, 5) == [(0, 2)]


def test_registry_names():
    assert list(EVALUATORS) == ["auto", "serial", "process", "ray"]
    with pytest.raises(ValueError, match="unknown evaluator 'gpu'"):
        make_evaluator("gpu", make_spec(), EvaluatorOptions())


def test_every_evaluator_declares_the_options_it_reads():
    declared = {name: cls.option_names for name, cls in EVALUATORS.items()}
    assert declared == {
        "auto": {"workers", "chunk_size", "max_retries"},
        "serial": {"chunk_size"},
        "process": {"workers", "chunk_size", "max_retries"},
        "ray": {"workers", "chunk_size", "ray_address", "max_retries"},
    }
    assert set(OPTION_NAMES) == set().union(*declared.values())  # every option has a reader
    assert all(cls.evaluates for cls in EVALUATORS.values())  # what their messages say
    with pytest.raises(TypeError, match="no evaluator option 'gpus'"):
        type("Bad", (Evaluator,), {"option_names": frozenset({"gpus"})})


class _Recording(Evaluator):
    """An evaluator on the base that runs its chunks in this process and records its lifecycle:
    what a new evaluator supplies."""

    option_names = frozenset({"workers", "chunk_size"})
    evaluates = "in this test"

    def __init__(self, spec, options=None, fail=None):
        super().__init__(spec, options)
        self.workers = self.options.workers or 1
        self.events: list = []
        self.fail = fail  # an exception the next run_chunks (or _start, if "start") raises

    def _start(self):
        self.events.append("start")
        if isinstance(self.fail, tuple):
            raise self.fail[1]

    def run_chunks(self, params, seed, bounds):
        self.events.append(bounds)
        if isinstance(self.fail, BaseException):
            raise self.fail
        return [run_chunk(self.spec, params[a:b], seed, a) for a, b in bounds]

    def _stop(self):
        self.events.append("stop")


def test_the_base_chunks_by_the_seeding_contract_and_concatenates():
    spec = make_spec(episodes=2)
    params = params_for(spec, 7)
    expected = SerialEvaluator(spec).evaluate(params, 9)
    with _Recording(spec, EvaluatorOptions(workers=3)) as evaluator:
        got = evaluator.evaluate(params, 9)  # one chunk a worker
        assert evaluator.choose(7, 10) is None  # nothing to choose but for auto
    assert evaluator.events == ["start", [(0, 3), (3, 6), (6, 7)], "stop"]
    assert isinstance(got, Evaluation) and got.env_steps == expected.env_steps
    np.testing.assert_array_equal(got.episode_fitness, expected.episode_fitness)
    evaluator = _Recording(spec, EvaluatorOptions(workers=3, chunk_size=4))
    assert evaluator.chunks(7) == [(0, 4), (4, 7)]
    assert SerialEvaluator(spec).chunks(7) == [(0, 7)] and SerialEvaluator(spec).choose(7) is None


def test_the_base_starts_once_and_closes_idempotently():
    evaluator = _Recording(make_spec())
    params = params_for(evaluator.spec, 2)
    assert not evaluator.started and evaluator.events == []  # started at the first evaluate
    evaluator.evaluate(params, 0)
    evaluator.evaluate(params, 1)
    assert evaluator.events == ["start", [(0, 2)], [(0, 2)]] and evaluator.started
    evaluator.close()
    evaluator.close()
    assert evaluator.events[-1:] == ["stop"] and evaluator.events.count("stop") == 1
    evaluator.evaluate(params, 2)  # used after close: started again
    assert evaluator.events[-2:] == ["start", [(0, 2)]]
    evaluator.close()


@pytest.mark.parametrize("interrupt", [KeyboardInterrupt(), Terminated()])
def test_an_interrupt_leaves_evaluate_as_raised_and_close_stops_the_workers(interrupt):
    """Ctrl-C and SIGTERM (core.interrupts) are not turned into an EvaluationError: the run
    stops cleanly on them and closes the evaluator, as the with block does here."""
    evaluator = _Recording(make_spec(), fail=interrupt)
    with pytest.raises(type(interrupt)) as raised, evaluator:
        evaluator.evaluate(params_for(evaluator.spec, 2), 0)
    assert raised.value is interrupt
    assert evaluator.events == ["start", [(0, 2)], "stop"] and not evaluator.started


@pytest.mark.parametrize("error", [KeyboardInterrupt(), ValueError("no such cluster")])
def test_a_start_that_fails_is_stopped_before_the_error_goes_on(error):
    evaluator = _Recording(make_spec(), fail=("start", error))
    with pytest.raises(type(error)):
        evaluator.start()
    assert evaluator.events == ["start", "stop"] and not evaluator.started
    evaluator.close()
    assert evaluator.events == ["start", "stop"]


def test_auto_closes_the_envs_its_probe_built(monkeypatch):
    closed = []
    monkeypatch.setattr(Rollout, "close", lambda self: closed.append(self))
    with AutoEvaluator(make_spec(), cores=2, probe=lambda *a: CHEAP) as auto:
        assert auto.choose(10).name == "serial"
        rollout = auto.chosen.rollout
    assert rollout in closed


def test_serial_and_process_give_identical_fitness():
    spec = make_spec(episodes=2)
    params = params_for(spec, 9)
    expected = SerialEvaluator(spec).evaluate(params, 42)
    chunked = SerialEvaluator(spec, EvaluatorOptions(chunk_size=4)).evaluate(params, 42)
    np.testing.assert_array_equal(chunked.episode_fitness, expected.episode_fitness)
    with ProcessEvaluator(spec, EvaluatorOptions(workers=2, chunk_size=2)) as evaluator:
        for seed in (42, 43):
            got = evaluator.evaluate(params, seed)
            want = expected if seed == 42 else SerialEvaluator(spec).evaluate(params, 43)
            np.testing.assert_array_equal(got.fitness, want.fitness)
            np.testing.assert_array_equal(got.episode_lengths, want.episode_lengths)
            assert got.env_steps == want.env_steps
        assert evaluator.restarts == 0


def test_sigkilled_worker_is_replaced_and_the_result_unchanged():
    spec = make_spec("slow_env:SlowSine-v0", {"delay": 0.01})
    params = params_for(spec, 8)
    expected = SerialEvaluator(make_spec("slow_env:SlowSine-v0", {"delay": 0.0})).evaluate(
        params, 3
    )
    with ProcessEvaluator(spec, EvaluatorOptions(workers=2, chunk_size=2)) as evaluator:
        evaluator.evaluate(params[:4], 3)  # start the workers
        pids = evaluator.worker_pids()
        assert pids
        killed: list[int] = []

        def kill_one() -> None:
            time.sleep(0.4)  # each chunk takes ~1 s: the generation is running
            os.kill(pids[0], signal.SIGKILL)
            killed.append(pids[0])

        killer = threading.Thread(target=kill_one)
        killer.start()
        result = evaluator.evaluate(params, 3)
        killer.join()
        assert killed and evaluator.restarts >= 1
        assert pids[0] not in evaluator.worker_pids()
        np.testing.assert_array_equal(result.fitness, expected.fitness)
        # the rebuilt pool keeps working
        np.testing.assert_array_equal(evaluator.evaluate(params, 3).fitness, expected.fitness)


@pytest.mark.slow  # starts a local Ray instance
def test_ray_matches_serial_on_a_local_instance():
    pytest.importorskip("ray")
    spec = make_spec(episodes=2)
    params = params_for(spec, 7)
    expected = SerialEvaluator(spec).evaluate(params, 11)
    evaluator = make_evaluator("ray", spec, EvaluatorOptions(workers=2, chunk_size=3))
    try:
        got = evaluator.evaluate(params, 11)
        np.testing.assert_array_equal(got.fitness, expected.fitness)
        np.testing.assert_array_equal(got.episode_returns, expected.episode_returns)
    finally:
        evaluator.close()


@requires_vivae
def test_vivae_evaluators_agree_on_the_native_path():
    from hyper_trainers.core.envs import resolve_vectorization

    kwargs = {"sensor_grid": (3, 5)}
    mode = resolve_vectorization("ViVAE-Road-v0", kwargs, "auto")
    assert mode == "native"  # ViVAE seeds robot i as s + i: batch-independent
    spec = make_spec("ViVAE-Road-v0", kwargs, fitness="average_speed", vectorization=mode)
    params = params_for(spec, 6)
    expected = SerialEvaluator(spec).evaluate(params, 0)
    # Chunks in fresh envs (an env reused across chunks is the xfailed reset bug in
    # test_rollout.py): a robot's episode does not depend on its position in the batch.
    chunks = [Rollout().run(spec, params[a:b], 0, a) for a, b in [(0, 2), (2, 6)]]
    np.testing.assert_array_equal(np.concatenate([c.fitness for c in chunks]), expected.fitness)
    # One chunk on one fresh worker process: the same numbers across processes.
    with ProcessEvaluator(spec, EvaluatorOptions(workers=1)) as evaluator:
        np.testing.assert_array_equal(evaluator.evaluate(params, 0).fitness, expected.fitness)


def test_native_and_sync_paths_agree_for_a_batch_independent_env():
    from hyper_trainers.core.envs import resolve_vectorization

    kwargs = {"delay": 0.0}
    assert resolve_vectorization("slow_env:SlowSine-v0", kwargs, "auto") == "native"
    native = make_spec("slow_env:SlowSine-v0", kwargs, episodes=2, vectorization="native")
    sync = make_spec("slow_env:SlowSine-v0", kwargs, episodes=2, vectorization="sync")
    params = params_for(native, 7)
    expected = SerialEvaluator(sync).evaluate(params, 21)
    got = SerialEvaluator(native).evaluate(params, 21)
    np.testing.assert_array_equal(got.episode_returns, expected.episode_returns)
    with ProcessEvaluator(native, EvaluatorOptions(workers=2, chunk_size=3)) as evaluator:
        np.testing.assert_array_equal(evaluator.evaluate(params, 21).fitness, expected.fitness)


@requires_vivae
def test_vivae_fitness_does_not_depend_on_the_batch_position():
    spec = make_spec(
        "ViVAE-Road-v0", {"sensor_grid": (3, 5)}, fitness="average_speed", vectorization="native"
    )
    s = spec.adapter.substrate
    params = s.assemble(np.random.default_rng(0).uniform(-3, 3, (100, s.n_parameters)))
    whole = Rollout().run(spec, params, 1000)
    second_half = Rollout().run(spec, params[50:], 1000, 50)  # robots 0-49 of their batch
    np.testing.assert_array_equal(second_half.fitness, whole.fitness[50:])


# --- auto: serial unless the process evaluator is predicted faster ----------------------------

#: a cheap env step: 100 robots cost 3 us a step more than 50, each batch 20 us of fixed cost
CHEAP = Costs(BatchCost(1e-3, 23e-6), BatchCost(5e-4, 21.5e-6), steps=1000, transfer=1e-4)
#: an expensive step (1 ms a robot): a chunk of half the population costs half as much
COSTLY = Costs(BatchCost(1e-2, 20e-3), BatchCost(5e-3, 10e-3), steps=50, transfer=1e-4)


def test_decide_keeps_serial_when_the_fixed_cost_dominates():
    choice = decide(CHEAP, 100, 2, EvaluatorOptions())
    assert choice.name == "serial" and choice.workers == 2
    serial, process = predict(CHEAP, 100, 2, 2, EvaluatorOptions())
    assert (choice.serial_seconds, choice.process_seconds) == (serial, process)
    assert process > serial / MIN_SPEEDUP  # every worker's chunk pays the step's fixed cost
    assert "predicted" in choice.reason and f"< {MIN_SPEEDUP}x" in choice.reason


def test_decide_picks_process_when_the_model_says_it_pays():
    choice = decide(COSTLY, 100, 2, EvaluatorOptions())
    assert choice.name == "process" and choice.workers == 2
    assert choice.serial_seconds > 1.5 * choice.process_seconds
    # the workers' start-up is charged when the run is short: 1 generation does not repay it
    assert decide(COSTLY, 100, 2, EvaluatorOptions(), generations=1).name == "serial"
    assert decide(COSTLY, 100, 2, EvaluatorOptions(), generations=100).name == "process"
    # with 1 core, or 1 worker, or a population of 1, nothing runs in parallel
    for cores, options, pop in [(1, EvaluatorOptions(), 100), (2, EvaluatorOptions(1), 100)]:
        choice = decide(COSTLY, pop, cores, options)
        assert choice.name == "serial" and "nothing to run in parallel" in choice.reason
    assert decide(COSTLY, 1, 2, EvaluatorOptions()).name == "serial"


def test_predict_models_waves_chunks_and_load():
    options = EvaluatorOptions(chunk_size=25)  # 4 chunks on 2 workers: 2 waves; serial: 4 batches
    costs = Costs(BatchCost(1.0, 0.0), BatchCost(1.0, 0.0), steps=1)
    serial, process = predict(costs, 100, 2, 2, options)
    assert serial == 4.0 and process == pytest.approx(2 * CONTENTION + ROUND_TRIP_SECONDS)
    # 2 other runnable tasks on 2 cores: serial gets 2/3 of a core, each worker 1/2, and the
    # slowest worker sets the pace
    loaded = Costs(BatchCost(1.0, 0.0), BatchCost(1.0, 0.0), steps=1, others=2.0)
    serial, process = predict(loaded, 100, 2, 2, options)
    assert serial == pytest.approx(6.0)
    assert process == pytest.approx(4 * CONTENTION * (1 + 2 * STRAGGLER) + ROUND_TRIP_SECONDS)


def test_predict_reads_the_measured_ceiling():
    """What the cores give the workers, measured (issue 31: the VM's two cores ran two busy
    processes 1.3-1.9 times as fast as one; modelled from the load alone, auto took 1.34x
    where process was slower), replaces the load's model; on idle cores the two agree."""
    costs = Costs(BatchCost(1.0, 0.0), BatchCost(0.6, 0.0), steps=1)
    serial, modelled = predict(costs, 100, 2, 2, EvaluatorOptions())
    assert modelled_ceiling(0.0, 2, 2) == 2.0
    assert predict(replace(costs, ceiling=2.0), 100, 2, 2, EvaluatorOptions()) == (
        serial,
        modelled,
    )
    _, measured = predict(replace(costs, ceiling=1.3), 100, 2, 2, EvaluatorOptions())
    assert measured == pytest.approx(0.6 * CONTENTION * 2 / 1.3 + ROUND_TRIP_SECONDS)
    assert decide(costs, 100, 2, EvaluatorOptions()).name == "process"  # 1.45x predicted
    choice = decide(replace(costs, ceiling=1.3), 100, 2, EvaluatorOptions())
    assert choice.name == "serial" and "the cores' ceiling 1.30x" in choice.reason


def test_cores_ceiling_times_the_split_against_one_process():
    assert cores_ceiling(1) is None  # nothing to split
    ceiling = cores_ceiling(2, work=20_000, turns=3)
    assert ceiling is not None and 0.0 < ceiling <= 2.0


def test_auto_with_one_core_never_probes():
    def probe(*args):
        raise AssertionError("probed")

    spec = make_spec()
    params = params_for(spec, 5)
    with AutoEvaluator(spec, cores=1, probe=probe) as auto:
        got = auto.evaluate(params, 7)
        assert auto.choice.name == "serial" and auto.choice.reason.startswith("1 core")
        assert isinstance(auto.chosen, SerialEvaluator)
    expected = SerialEvaluator(spec).evaluate(params, 7)
    np.testing.assert_array_equal(got.episode_returns, expected.episode_returns)


def test_auto_in_a_pool_worker_stays_serial(monkeypatch):
    import multiprocessing

    monkeypatch.setattr(multiprocessing, "parent_process", lambda: object())  # a study's worker
    with AutoEvaluator(make_spec(), probe=lambda *a: COSTLY) as auto:
        choice = auto.choose(100)
    assert choice.name == "serial" and choice.cores == 1 and "process pool" in choice.reason


def test_auto_runs_the_process_evaluator_where_it_pays_with_identical_results():
    spec = make_spec(episodes=2)
    params = params_for(spec, 9)
    calls = []

    def probe(*args):
        calls.append(args[1:4])  # population, chunk, serial batch
        return COSTLY

    with AutoEvaluator(spec, EvaluatorOptions(workers=2), cores=2, probe=probe) as auto:
        choice = auto.choose(9, generations=50)
        assert choice.name == "process" and isinstance(auto.chosen, ProcessEvaluator)
        assert auto.choose(9) is choice and calls == [(9, 5, 9)]  # decided once
        got = auto.evaluate(params, 42)
        assert choice.as_dict()["name"] == "auto" and choice.as_dict()["chose"] == "process"
    expected = SerialEvaluator(spec).evaluate(params, 42)
    np.testing.assert_array_equal(got.fitness, expected.fitness)
    np.testing.assert_array_equal(got.episode_lengths, expected.episode_lengths)


def test_probe_measures_both_batches_and_leaves_the_results_alone():
    spec = make_spec("slow_env:SlowSine-v0", {"delay": 0.0}, episodes=2)
    params = params_for(spec, 6)
    expected = SerialEvaluator(spec).evaluate(params, 5)
    with AutoEvaluator(spec, cores=2) as auto:
        choice = auto.choose(6, generations=1)  # start-up charged: serial, no workers
        costs = auto.costs
        # SlowSine's episodes last its 50-step time limit: the probe reads it from the spec
        assert costs.steps == 50 and costs.serial.first > 0 and costs.chunk.first > 0
        assert choice.population == 6 and choice.name == "serial"
        np.testing.assert_array_equal(auto.evaluate(params, 5).fitness, expected.fitness)


def test_probe_counts_the_steps_of_a_generation():
    capped = make_spec("slow_env:SlowSine-v0", {"delay": 0.0}, max_steps=3)
    assert probe_costs(capped, 4, 2, budget=10.0).steps == 3  # the cap: every episode reaches it
    # CartPole's random networks fall within a few dozen steps: the probe runs whole episodes
    spec = make_spec()
    costs = probe_costs(spec, 4, 2, budget=10.0)
    s = spec.adapter.substrate
    probed = s.assemble(np.random.default_rng(0).normal(size=(4, s.n_parameters)))
    longest = Rollout().run(spec, probed, 0).episode_lengths.max()
    assert longest < 500 and costs.steps == longest


def test_cli_auto_prints_and_records_its_choice_and_matches_serial(tmp_path, capsys):
    from hyper_trainers.cli import main

    args = ["--env", "CartPole-v1", "--generations", "2", "--pop-size", "6", "--seed", "3"]
    assert main([*args, "--out", str(tmp_path / "auto")]) == 0
    chose = [line for line in capsys.readouterr().err.splitlines() if "evaluator auto" in line]
    # 2 generations of 6 CartPoles cannot repay the workers' start-up
    assert len(chose) == 1 and chose[0].startswith("hyper-train: evaluator auto chose serial: ")
    saved = json.loads((tmp_path / "auto" / "config.json").read_text())
    assert saved["config"]["evaluator"]["name"] == "auto"
    assert saved["evaluator"]["name"] == "auto" and saved["evaluator"]["chose"] == "serial"
    assert saved["evaluator"]["population"] == 6 and "predicted" in saved["evaluator"]["reason"]
    assert main([*args, "--evaluator", "serial", "--out", str(tmp_path / "serial")]) == 0
    assert "evaluator auto" not in capsys.readouterr().err

    def fitness_columns(path):
        rows = list(csv.DictReader((path / "metrics.csv").open()))
        return [(r["best_fitness"], r["mean_fitness"], r["env_steps"]) for r in rows]

    assert fitness_columns(tmp_path / "auto") == fitness_columns(tmp_path / "serial")


def test_unknown_evaluator_messages_list_auto(capsys):
    from hyper_trainers.cli import main
    from hyper_trainers.core.typed_config import ConfigError
    from hyper_trainers.evolution.config import TrainConfig

    assert main(["--evaluator", "gpu"]) == 2
    assert "'auto'" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="choose one of auto, serial, process, ray"):
        TrainConfig.from_dict({"evaluator": {"name": "gpu"}})
    assert TrainConfig().evaluator.name == "auto"


def test_hyper_train_cores_caps_the_cores_counted(monkeypatch):
    """A study's Ray task sets it to 1, so that `auto` evaluates its run serially."""
    from hyper_trainers.core.evaluators.base import CORES_VARIABLE, available_cores

    monkeypatch.delenv(CORES_VARIABLE, raising=False)
    assert available_cores() >= 1
    monkeypatch.setenv(CORES_VARIABLE, "1")
    assert available_cores() == 1
    monkeypatch.setenv(CORES_VARIABLE, "zero")
    with pytest.raises(ValueError, match="HYPER_TRAIN_CORES must be a positive integer"):
        available_cores()


class _Clocked:
    """A stand-in rollout on a fake clock: a reset of 50 ms give or take 4 ms (the noise of
    rebuilding a population's networks and resetting its envs), then steps that cost 0.6 ms
    each for the first 100 and 1.2 ms after (an env whose steps get dearer, as ViVAE's do)."""

    clock = [0.0]

    def __init__(self) -> None:
        self._noise = np.random.default_rng(1)

    def run(self, spec, params, seed, offset=0):
        steps = spec.max_steps
        late = max(0, steps - 100)
        self.clock[0] += 0.05 + self._noise.uniform(-0.004, 0.004)
        self.clock[0] += len(params) / 1000 * (0.6e-3 * (steps - late) + 1.2e-3 * late)
        return type("Result", (), {"episode_lengths": np.full(len(params), steps)})()

    def close(self) -> None:
        pass


def test_probe_costs_steps_that_a_noisy_reset_would_hide(monkeypatch):
    """A step's cost is the difference of two runs: with runs of a few steps it drowned in the
    reset's noise and came out 0 (a 1000-robot ViVAE generation predicted at 0.06 s, measured at
    2 s). The probe now runs until the steps dominate and costs them by its later half."""
    from hyper_trainers.core.evaluators import costs as cost_model

    monkeypatch.setattr(cost_model, "Rollout", _Clocked)
    monkeypatch.setattr(cost_model, "unpreempted_clock", lambda: _Clocked.clock[0])
    monkeypatch.setattr(cost_model, "_runnable_others", lambda: 0.0)
    spec = make_spec("ViVAE-Road-v0", {"sensor_grid": (3, 5)}, vectorization="native")
    costs = probe_costs(spec, 1000, 500, rollout=_Clocked())
    assert costs.steps == 1000 and costs.probed >= 128
    true_serial = 0.05 + 100 * 0.6e-3 + 900 * 1.2e-3  # 1.19 s
    predicted = costs.serial.generation(costs.steps)
    assert 0.8 * true_serial < predicted < 1.2 * true_serial, (predicted, costs)
    assert 0.8 < costs.chunk.step / (costs.serial.step / 2) < 1.25
    assert (
        f"from its first {costs.probed} steps" in decide(costs, 1000, 2, EvaluatorOptions()).reason
    )


NO_GUARD = """
from hyper_trainers import train

train({
    "env": {"id": "CartPole-v1"},
    "algorithm": {"name": "cmaes", "pop_size": 4},
    "generations": 1,
    "evaluator": {"name": "process", "workers": 2},
    "out": OUT,
})
"""


def test_a_script_without_the_main_guard_is_told_so_in_one_line(tmp_path):
    """Spawned workers import the main script; one that trains at its top level must not run
    again in them (nine tracebacks, four resubmits): the parent stops at once, naming it."""
    script = tmp_path / "train_it.py"
    script.write_text(NO_GUARD.replace("OUT", repr(str(tmp_path / "run"))))
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
    env = {**os.environ, "PYTHONPATH": root}
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300, env=env
    )
    assert done.returncode == 1
    assert done.stderr.count("Traceback") == 1  # the script's own exception only
    assert "resubmitting" not in done.stderr and "FolderBusy" not in done.stderr
    assert done.stderr.strip().splitlines()[-1] == (
        "hyper_trainers.core.evaluators.base.EvaluationError: the process evaluator's workers "
        f"import the main script '{script}', which trains again at its top level: put the "
        'training under `if __name__ == "__main__":` (docs/python_api.md), or use the serial '
        "evaluator"
    )
