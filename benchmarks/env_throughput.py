"""Environment throughput: ViVAE-Road-v0 against Gymnasium's CartPole-v1 and CarRacing-v3.

Run with ``python benchmarks/env_throughput.py`` (``--quick`` for a short run). Everything is
measured in the same process, on one core, with fixed actions (no ``action_space.sample()`` cost),
best of ``--repeats`` timings. Prints steps/s of each env, robot-steps/s of our vector env at
N = 1, 10, 100, 1000, and the ratios the simulator issue sets as targets:

* vector env at N = 100: ≥ 300,000 robot-steps/s and ≥ 4× CartPole-v1's single-env steps/s;
* single env: ≥ 0.2× CartPole-v1's steps/s.

Peers at the same batch sizes (N = 100 and 1000; ``--quick``: 10 and 100), in the same run:
EnvPool's ``CartPole-v1`` (its sync C++ vector env, one thread) and gymnax's ``CartPole-v1`` on
JAX's CPU backend (a jit-compiled ``lax.scan`` of ``vmap``-ed steps with fixed actions, timed
after compilation, until ``block_until_ready``), steps/s of the batch and ViVAE / peer. They are
optional (``pip install vivae-hyper[bench]``); a peer that is not installed is named in one
notice line and left out.

``--progress`` measures instead what ``info["progress"]`` costs: the single and the vector env
on the ``paper`` scenario with its centre line against the same env without it, timed in turns
in one process (the peer: the env that computes no progress), and the progress kernel's own
time per step.

``--against REV`` times the vector env of git revision ``REV`` beside this checkout's, in the
same run: REV is checked out into a temporary detached worktree (removed afterwards), and the two
vector envs are timed in turns, each in a fresh process importing its own ``vivae_gym``, at
N = 100 and 1000 (``--quick``: 10 and 100), best of ``--repeats`` turns, each timed by its
process's CPU time (which other jobs on a shared machine disturb less than wall time); prints
robot-steps/s of both and this / REV. E.g. ``--against 4a49923``: the last commit with one
pymunk space for the whole batch, before "one pymunk space per arena".

``--multi-robot`` measures instead the four robots of the bundled ``convoy`` scenario: the
PettingZoo parallel env (``vivae_gym.parallel_env``) against the single env on the same
scenario, and the team vector env (``team_size=4``) at 1 and 25 arenas. ``--pettingzoo`` runs
PettingZoo's own ``performance_benchmark`` (random actions, agents in turn, 5 s each) on the
parallel env as an AEC env, beside PettingZoo's butterfly envs pistonball and cooperative pong.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import vivae_gym  # noqa: E402, F401


def best_rate(run, steps: int, repeats: int, clock=time.perf_counter) -> float:
    """Best of ``repeats`` timings of ``run(steps)`` by ``clock``, in steps per second."""
    best = float("inf")
    for _ in range(repeats):
        start = clock()
        run(steps)
        best = min(best, clock() - start)
    return steps / best


def single_env_rate(env_id: str, action, steps: int, repeats: int, **kwargs) -> float:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)

    def run(n: int) -> None:
        step = env.step
        for _ in range(n):
            _, _, terminated, truncated, _ = step(action)
            if terminated or truncated:
                env.reset()

    run(min(steps, 200))  # warm-up
    rate = best_rate(run, steps, repeats)
    env.close()
    return rate


def parallel_env_rate(steps: int, repeats: int, scenario: str = "convoy") -> float:
    """Robot-steps/s of the PettingZoo parallel env (agents × env steps)."""
    env = vivae_gym.parallel_env(scenario=scenario)
    env.reset(seed=0)
    actions = {a: np.array([0.6, 0.5], np.float32) for a in env.possible_agents}

    def run(n: int) -> None:
        step = env.step
        for _ in range(n):
            step(actions)
            if not env.agents:
                env.reset()

    run(min(steps, 200))  # warm-up
    rate = best_rate(run, steps, repeats) * env.max_num_agents
    env.close()
    return rate


def vector_env_rate(
    num_envs: int, steps: int, repeats: int, clock=time.perf_counter, **kwargs
) -> float:
    envs = gym.make_vec(
        "ViVAE-Road-v0", num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs
    )
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (64, num_envs, 2)).astype(np.float32)

    def run(n: int) -> None:
        step = envs.step
        for t in range(n):
            step(actions[t % 64])

    run(20)
    rate = best_rate(run, steps, repeats) * num_envs
    envs.close()
    return rate


#: This checkout's root, the ``vivae_gym`` that ``--against`` times as "this".
ROOT = Path(__file__).resolve().parents[1]


@contextlib.contextmanager
def checkout(rev: str) -> Iterator[Path]:
    """A temporary detached git worktree of ``rev`` (removed on exit)."""
    folder = Path(tempfile.mkdtemp(prefix="vivae-against-"))
    tree = folder / "tree"
    git = ["git", "-C", str(ROOT)]
    added = subprocess.run(
        [*git, "worktree", "add", "--detach", str(tree), rev], capture_output=True, text=True
    )
    if added.returncode:
        folder.rmdir()
        raise SystemExit(f"--against {rev}: git worktree add failed: {added.stderr.strip()}")
    try:
        yield tree
    finally:
        subprocess.run([*git, "worktree", "remove", "--force", str(tree)], capture_output=True)
        with contextlib.suppress(OSError):
            folder.rmdir()


def vector_rate_of(root: Path, num_envs: int, steps: int) -> float:
    """One timing of the vector env of the ``vivae_gym`` under ``root``, in a fresh process."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    command = [sys.executable, __file__, "--vector-rate", str(num_envs), str(steps), str(root)]
    done = subprocess.run(command, env=env, capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"timing {root} failed:\n{done.stderr.strip()}")
    return float(done.stdout.split()[-1])


def against(rev: str, sizes, n, repeats: int) -> None:
    """This checkout's vector env and ``rev``'s, timed in turns (see the module docstring)."""
    with checkout(rev) as tree:
        rates: dict[tuple[str, int], float] = {}
        for num_envs in sizes:
            for turn in range(repeats):
                for name, root in (("this", ROOT), (rev, tree)):
                    print(f"timing {name}, N = {num_envs} ({turn + 1}/{repeats}) ...", flush=True)
                    rate = vector_rate_of(root, num_envs, n(VECTOR_STEPS[num_envs]))
                    rates[name, num_envs] = max(rates.get((name, num_envs), 0.0), rate)
    print()
    print(f"{'vector env (robot-steps/s)':32s} {'this':>12s} {rev:>12s} {'this / ' + rev:>16s}")
    for num_envs in sizes:
        mine, theirs = rates["this", num_envs], rates[rev, num_envs]
        print(f"{f'N = {num_envs}':32s} {mine:12,.0f} {theirs:12,.0f} {mine / theirs:16.2f}")


def envpool_rate(num_envs: int, steps: int, repeats: int) -> float:
    """Steps/s of EnvPool's CartPole-v1, its synchronous vector env on one thread."""
    import warnings

    import envpool

    with warnings.catch_warnings():  # gymnasium's notes on its float64 Box bounds
        warnings.simplefilter("ignore")
        return _envpool_rate(envpool, num_envs, steps, repeats)


def _envpool_rate(envpool, num_envs: int, steps: int, repeats: int) -> float:
    envs = envpool.make(
        "CartPole-v1", env_type="gymnasium", num_envs=num_envs, batch_size=num_envs, num_threads=1
    )
    envs.reset()
    actions = np.ones(num_envs, np.int32)

    def run(n: int) -> None:
        step = envs.step
        for _ in range(n):
            step(actions)  # EnvPool resets finished envs itself

    run(20)
    rate = best_rate(run, steps, repeats) * num_envs
    envs.close()
    return rate


def gymnax_rate(num_envs: int, steps: int, repeats: int) -> float:
    """Steps/s of gymnax's CartPole-v1 on JAX's CPU backend: ``steps`` vmap-ed steps of fixed
    actions in one jit-compiled ``lax.scan`` (auto-reset inside ``env.step``), compiled first."""
    import gymnax
    import jax
    import jax.numpy as jnp

    env, params = gymnax.make("CartPole-v1")
    step = jax.vmap(env.step, in_axes=(0, 0, 0, None))
    actions = jnp.ones(num_envs, jnp.int32)

    @jax.jit
    def rollout(key):
        _, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(key, num_envs), params)

        def body(carry, _):
            state, key = carry
            key, sub = jax.random.split(key)
            _, state, reward, _, _, _ = step(
                jax.random.split(sub, num_envs), state, actions, params
            )
            return (state, key), reward.sum()

        _, rewards = jax.lax.scan(body, (state, key), None, length=steps)
        return rewards.sum()

    key = jax.random.PRNGKey(0)
    rollout(key).block_until_ready()  # compiles
    return best_rate(lambda _: rollout(key).block_until_ready(), steps, repeats) * num_envs


#: batch size of the vector env → steps timed (also the peers')
VECTOR_STEPS = {1: 10_000, 10: 5_000, 100: 2_000, 1000: 300}

#: optional peers of the vector env: name → (module that must import, steps/s function)
PEERS = {
    "EnvPool CartPole-v1 (sync, 1 thread)": ("envpool", envpool_rate),
    "gymnax CartPole-v1 (JAX CPU, jit scan)": ("gymnax", gymnax_rate),
}


def peer_rates(vector: dict[int, float], sizes, n, repeats: int) -> None:
    """The peers beside the vector env at the same batch sizes: steps/s and ViVAE / peer."""
    import importlib

    rates = {}
    for name, (module, rate) in PEERS.items():
        try:
            importlib.import_module(module)
        except ImportError as error:
            print(f"  {name} skipped: {error} (pip install vivae-hyper[bench])")
            continue
        for num_envs in sizes:
            print(f"measuring {name}, N = {num_envs} ...", flush=True)
            rates[name, num_envs] = rate(num_envs, n(VECTOR_STEPS[num_envs]), repeats)
    if not rates:
        return
    print()
    header = "at the same batch size (steps/s of the batch)"
    print(f"{header:46s} {'steps/s':>12s} {'ViVAE / peer':>13s}")
    for num_envs in sizes:
        print(f"{f'ViVAE-Road-v0 vector, N = {num_envs}':46s} {vector[num_envs]:12,.0f}")
        for name in PEERS:
            if (name, num_envs) in rates:
                peer = rates[name, num_envs]
                label = f"{name}, N = {num_envs}"
                print(f"{label:46s} {peer:12,.0f} {vector[num_envs] / peer:13.2f}")


def multi_robot(n, repeats: int) -> None:
    """The four robots of ``convoy``: parallel env, single env, team vector env."""
    print("measuring ViVAE-Road-v0 single env on convoy ...", flush=True)
    single = single_env_rate(
        "ViVAE-Road-v0", np.array([0.6, 0.5], np.float32), n(20_000), repeats, scenario="convoy"
    )
    print("measuring the parallel env on convoy (4 robots) ...", flush=True)
    parallel = parallel_env_rate(n(10_000), repeats)
    teams = {}
    for arenas, steps in ((1, 10_000), (25, 2_000)):
        print(f"measuring the team vector env, {arenas} arena(s) of 4 ...", flush=True)
        teams[arenas] = vector_env_rate(
            4 * arenas, n(steps), repeats, scenario="convoy", team_size=4
        )
    print()
    print(f"{'convoy (4 robots per arena)':46s} {'robot-steps/s':>14s} {'× single':>9s}")
    rows = [
        ("single env (gym.make, robot 0 only)", single),
        ("parallel_env (PettingZoo, 4 agents)", parallel),
    ] + [(f"team vector env, {k} arena(s) × 4 robots", v) for k, v in teams.items()]
    for name, rate in rows:
        print(f"{name:46s} {rate:14,.0f} {rate / single:9.2f}")


def progress_cost(n, repeats: int) -> None:
    """Steps/s of the env on ``paper`` with its centre line (progress computed) and without,
    timed in turns in one process, and the progress kernel's own time per step."""
    import dataclasses

    from vivae_gym.scenario import load_scenario

    plain = load_scenario("paper")
    without = dataclasses.replace(plain, centre_lines=())
    print(f"{'paper (steps/s: robot-steps/s)':34s} {'without':>11s} {'with':>11s} "
          f"{'with / without':>15s} {'kernel µs/step':>15s}")  # fmt: skip
    action = np.array([0.6, 0.5], np.float32)
    rates = [
        single_env_rate("ViVAE-Road-v0", action, n(20_000), 1, scenario=scenario)
        for scenario in (without, plain)
    ]
    for _ in range(repeats - 1):  # in turns, the best of each kept
        rates = [
            max(r, single_env_rate("ViVAE-Road-v0", action, n(20_000), 1, scenario=scenario))
            for r, scenario in zip(rates, (without, plain), strict=True)
        ]
    print(f"{'single env':34s} {rates[0]:11,.0f} {rates[1]:11,.0f} {rates[1] / rates[0]:15.2f}")
    for num_envs, steps in VECTOR_STEPS.items():
        rates = [0.0, 0.0]
        for _ in range(repeats):
            for k, scenario in enumerate((without, plain)):
                rates[k] = max(rates[k], vector_env_rate(num_envs, n(steps), 1, scenario=scenario))
        kernel = progress_kernel_time(plain, num_envs, n(steps), repeats)
        label = f"vector env, N = {num_envs}"
        print(f"{label:34s} {rates[0]:11,.0f} {rates[1]:11,.0f} {rates[1] / rates[0]:15.2f} "
              f"{kernel * 1e6:15.2f}")  # fmt: skip


def progress_kernel_time(scenario, num_envs: int, steps: int, repeats: int) -> float:
    """Seconds per step of the progress update alone, the robots spread round the loop."""
    from vivae_gym.progress import Progress

    line = scenario.centre_lines[0]
    rng = np.random.default_rng(0)
    arcs = rng.uniform(0, line.length, num_envs)
    position = np.array([line.point_at(a) for a in arcs]) + rng.normal(0, 6, (num_envs, 2))
    progress = Progress(scenario.centre_lines, num_envs)
    progress.start(position, np.arange(num_envs))
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(steps):
            progress.advance(position)
        best = min(best, time.perf_counter() - start)
    return best / steps


def pettingzoo_rate(env) -> tuple[float, float]:
    """PettingZoo's own ``performance_benchmark`` on an AEC env (5 s of random actions, every
    agent stepped in turn): its turns/s and cycles/s, parsed from what it prints."""
    import contextlib
    import io
    import re

    from pettingzoo.test import performance_benchmark

    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        performance_benchmark(env)
    text = printed.getvalue()
    turns = float(re.search(r"([\d.e+]+) turns per second", text).group(1))
    cycles = float(re.search(r"([\d.e+]+) cycles per second", text).group(1))
    return turns, cycles


def pettingzoo_benchmark() -> None:
    """``performance_benchmark`` on ViVAE's parallel env as an AEC env (convoy, 4 robots;
    paper, 1 robot) beside PettingZoo's own butterfly envs, measured in the same run."""
    from pettingzoo.butterfly import cooperative_pong_v6, pistonball_v6
    from pettingzoo.utils.conversions import parallel_to_aec

    envs = {
        "ViVAE convoy (4 robots)": lambda: parallel_to_aec(
            vivae_gym.parallel_env(scenario="convoy")
        ),
        "ViVAE paper (1 robot)": lambda: parallel_to_aec(vivae_gym.parallel_env(scenario="paper")),
        "pistonball_v6 (20 pistons)": lambda: pistonball_v6.env(),
        "cooperative_pong_v6 (2 paddles)": lambda: cooperative_pong_v6.env(),
    }
    results = {}
    for name, make in envs.items():
        print(f"measuring {name} (5 s) ...", flush=True)
        env = make()
        results[name] = pettingzoo_rate(env)
        env.close()
    peer = results["pistonball_v6 (20 pistons)"][0]
    print()
    header = f"{'PettingZoo performance_benchmark':36s} {'turns/s':>10s} {'cycles/s':>10s}"
    print(f"{header} {'× pistonball':>13s}")
    for name, (turns, cycles) in results.items():
        print(f"{name:36s} {turns:10,.0f} {cycles:10,.0f} {turns / peer:13.2f}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps (a rough figure)")
    parser.add_argument("--repeats", type=int, default=3, help="timings per figure (best kept)")
    parser.add_argument(
        "--multi-robot", action="store_true", help="the parallel and team envs on convoy"
    )
    parser.add_argument(
        "--progress", action="store_true", help="what info['progress'] costs, on paper"
    )
    parser.add_argument(
        "--pettingzoo",
        action="store_true",
        help="PettingZoo's performance_benchmark on the parallel env beside PettingZoo's own",
    )
    parser.add_argument(
        "--against",
        metavar="REV",
        help="time git revision REV's vector env beside this one's, in the same run",
    )
    parser.add_argument("--vector-rate", nargs=3, help=argparse.SUPPRESS)  # one timing (--against)
    args = parser.parse_args(argv)
    scale = 0.1 if args.quick else 1.0
    if args.vector_rate:
        num_envs, steps, root = args.vector_rate
        if not Path(vivae_gym.__file__).resolve().is_relative_to(Path(root).resolve()):
            raise SystemExit(f"imported {vivae_gym.__file__}, not the vivae_gym under {root}")
        print(vector_env_rate(int(num_envs), int(steps), 1, time.process_time))
        return

    def n(steps: int) -> int:
        return max(int(steps * scale), 10)

    if args.multi_robot:
        multi_robot(n, args.repeats)
        return
    if args.progress:
        progress_cost(n, args.repeats)
        return
    if args.pettingzoo:
        pettingzoo_benchmark()
        return
    if args.against:
        against(args.against, (10, 100) if args.quick else (100, 1000), n, args.repeats)
        return

    print("measuring CartPole-v1 ...", flush=True)
    cartpole = single_env_rate("CartPole-v1", 1, n(50_000), args.repeats)
    print("measuring CarRacing-v3 ...", flush=True)
    try:
        carracing = single_env_rate(
            "CarRacing-v3", np.array([0.0, 0.5, 0.0], np.float32), n(2_000), args.repeats
        )
    except gym.error.DependencyNotInstalled as error:
        carracing = float("nan")
        print(f"  CarRacing-v3 skipped: {error}")
    print("measuring ViVAE-Road-v0 single env ...", flush=True)
    single = single_env_rate(
        "ViVAE-Road-v0", np.array([0.6, 0.5], np.float32), n(20_000), args.repeats
    )
    vector = {}
    for num_envs, steps in VECTOR_STEPS.items():
        print(f"measuring ViVAE-Road-v0 vector env, N = {num_envs} ...", flush=True)
        vector[num_envs] = vector_env_rate(num_envs, n(steps), args.repeats)

    print()
    print(f"{'environment':42s} {'steps/s':>12s} {'× CartPole':>11s}")
    rows = [
        ("CartPole-v1 (gym.make, single)", cartpole),
        ("CarRacing-v3 (gym.make, single)", carracing),
        ("ViVAE-Road-v0 (gym.make, single)", single),
    ] + [(f"ViVAE-Road-v0 vector, N = {k} (robot-steps/s)", v) for k, v in vector.items()]
    for name, rate in rows:
        print(f"{name:42s} {rate:12,.0f} {rate / cartpole:11.2f}")
    print()
    checks = [
        ("vector N=100 >= 300,000 robot-steps/s", vector[100] >= 300_000, f"{vector[100]:,.0f}"),
        (
            "vector N=100 >= 4x CartPole-v1",
            vector[100] >= 4 * cartpole,
            f"{vector[100] / cartpole:.2f}x",
        ),
        ("single env >= 0.2x CartPole-v1", single >= 0.2 * cartpole, f"{single / cartpole:.2f}x"),
    ]
    for label, ok, figure in checks:
        print(f"[{'PASS' if ok else 'MISS'}] {label}: {figure}")
    peer_rates(vector, (10, 100) if args.quick else (100, 1000), n, args.repeats)


if __name__ == "__main__":
    main()
