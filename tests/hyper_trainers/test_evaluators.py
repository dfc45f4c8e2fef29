import os
import signal
import subprocess
import sys
import threading
import time

import gymnasium as gym
import numpy as np
import pytest
from hyper_testing import requires_vivae

from hyper_trainers.core.adapter import SubstrateAdapter
from hyper_trainers.core.evaluators import (
    EVALUATORS,
    EvaluatorOptions,
    ProcessEvaluator,
    SerialEvaluator,
    chunk_bounds,
    make_evaluator,
)
from hyper_trainers.core.rollout import Rollout, RolloutSpec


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
    assert list(EVALUATORS) == ["serial", "process", "ray"]
    with pytest.raises(ValueError, match="unknown evaluator 'gpu'"):
        make_evaluator("gpu", make_spec(), EvaluatorOptions())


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
    second_half = Rollout().run(spec, params[50:], 1000, 50)  # slots 0-49 instead of 50-99
    np.testing.assert_array_equal(second_half.fitness, whole.fitness[50:])
