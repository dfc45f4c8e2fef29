"""A PPO run: its config resolved and checked, then trained with its evaluations written as
the run folder's rows."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hyper_trainers.baselines.ppo.config import PPORunConfig, ppo_bytes
from hyper_trainers.baselines.ppo.model import (
    eval_seeds,
    evaluate,
    flat_env,
    make_model,
    require_sb3,
    save_model,
    training_env,
)
from hyper_trainers.core.callbacks import make_loggers
from hyper_trainers.core.envs import episode_cap, make_env, space_mismatch
from hyper_trainers.core.fitness import check_fitness
from hyper_trainers.core.heldout import HELDOUT_STEPS
from hyper_trainers.core.limits import check_memory, count
from hyper_trainers.core.trainer import GenerationRecord
from hyper_trainers.core.traits import env_traits
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.runs.config import HeldoutSet
from hyper_trainers.runs.folder import RunFiles, config_document
from hyper_trainers.runs.kind import ClosesOnExit, RunResult, Say, quiet


def resolve(config: PPORunConfig) -> tuple[PPORunConfig, str | None]:
    """``config`` with the env's fitness, episode cap and run folder resolved, checked as the
    run will use it (memory, fitness measure, stable-baselines3 installed); and the env's notice
    (an episode cap it needs), if any."""
    env_cfg, cfg = config.env, config.algorithm
    probe = make_env(env_cfg.id, env_cfg.kwargs)
    try:
        max_steps, notice = episode_cap(probe, env_cfg.id, env_cfg.max_steps)
        obs_size = gym.spaces.flatdim(probe.observation_space)
        act_size = gym.spaces.flatdim(probe.action_space)
        fitness = env_cfg.fitness or env_traits(probe).default_fitness
        check_fitness(probe, fitness)  # an info key must be one the env reports
        trained = flat_env(env_cfg.id, env_cfg.kwargs, max_steps=max_steps)
        try:
            for name, held in config.heldout.items():
                check_heldout_env(f"heldout.{name}", config, held, trained, fitness)
        finally:
            trained.close()
    finally:
        probe.close()
    check_memory(
        f"--algo ppo with algorithm.n_steps={cfg.n_steps}, n_envs={cfg.n_envs}, "
        f"net_arch={list(cfg.net_arch)} on {count(obs_size)} observations: its rollout "
        "buffer and networks",
        ppo_bytes(cfg, obs_size, act_size),
    )
    require_sb3()
    name = env_cfg.id.split(":")[-1]
    out = config.out or f"runs/ppo-{name}-s{config.seed}-{time.strftime('%Y%m%d-%H%M%S')}"
    env_cfg = replace(env_cfg, fitness=fitness, max_steps=max_steps)
    return replace(config, env=env_cfg, out=out), notice


def check_heldout_env(
    where: str, config: PPORunConfig, held: HeldoutSet, trained: gym.Env, fitness: str
) -> None:
    """A held-out set's env, as PPO sees it: built, with the spaces of ``trained`` (the run's
    env), reporting the fitness; ConfigError naming ``where``."""
    env_cfg = config.env
    try:
        env = flat_env(
            env_cfg.id, {**env_cfg.kwargs, **held.env_kwargs}, max_steps=env_cfg.max_steps
        )
    except Exception as error:  # noqa: BLE001 - any constructor failure is bad input here
        raise ConfigError(f"{where}: cannot create its env: {error}") from None
    try:
        mismatch = space_mismatch(env, (trained.observation_space, trained.action_space))
        if mismatch is not None:
            raise ConfigError(f"{where}: {mismatch}")
        try:
            check_fitness(env, fitness)
        except ConfigError as error:
            raise ConfigError(f"{where}: {error}") from None
    finally:
        env.close()


class _Evaluations:
    """The fixed evaluation episodes, scored now and then: a metrics.csv row each, best.json and
    best_model.zip whenever the mean improves; ``callbacks`` hear each row as a generation's
    (``on_generation(None, record, None)``; False stops the run)."""

    def __init__(
        self,
        config: PPORunConfig,
        seeds: tuple[int, ...],
        files: RunFiles,
        callbacks: Sequence[Any],
        say: Say,
    ) -> None:
        self.config, self.files, self.callbacks, self.say = config, files, callbacks, say
        self.seeds = seeds
        env_cfg = config.env
        self.env = flat_env(env_cfg.id, env_cfg.kwargs, max_steps=env_cfg.max_steps)
        self.heldout = {  # name → its env and seeds
            name: (
                flat_env(
                    env_cfg.id, {**env_cfg.kwargs, **held.env_kwargs}, max_steps=env_cfg.max_steps
                ),
                held.seeds(),
            )
            for name, held in config.heldout.items()
        }
        self.heldout_env_steps = 0
        self.best: dict[str, Any] = {"fitness": -np.inf}
        self.start = time.perf_counter()

    @property
    def records(self) -> list[GenerationRecord]:
        return self.files.rows

    def __call__(self, model: Any, steps: int) -> bool:
        env_cfg, out = self.config.env, self.files.path
        f, _ = evaluate(model, self.env, self.seeds, str(env_cfg.fitness))
        mean, n = float(f.mean()), len(self.records)
        if mean > self.best["fitness"]:
            save_model(model, out / "best_model.zip")
            self.best.update(fitness=mean, generation=n, env_steps=steps)
            self.files.write_best(
                {
                    "fitness": mean,
                    "generation": n,
                    "env_steps": steps,
                    "env": env_cfg.id,
                    "algorithm": "ppo",
                    "fitness_measure": env_cfg.fitness,
                    "seed": self.config.seed,
                    "seeds": list(self.seeds),
                    "episode_fitness": f.tolist(),
                    "model": "best_model.zip",
                }
            )
        record = GenerationRecord(
            generation=n,
            best_fitness=float(f.max()),
            mean_fitness=mean,
            median_fitness=float(np.median(f)),
            std_fitness=float(f.std()),
            best_so_far=float(self.best["fitness"]),
            evaluations=len(self.seeds) * (n + 1),
            env_steps=steps,
            wall_time_s=time.perf_counter() - self.start,
            extra=self._heldout(model),
        )
        self.files.add_row(record)
        self.say(f"{steps} steps: eval fitness {mean:.4g} (best {self.best['fitness']:.4g})")
        results = [cb.on_generation(None, record, None) for cb in self.callbacks]
        return all(r is not False for r in results)

    def _heldout(self, model: Any) -> dict[str, float]:
        """The evaluated policy's mean fitness on each held-out set (``heldout_<name>_best``,
        as an evolution run's best's) and the held-out env steps so far (in no budget)."""
        if not self.heldout:
            return {}
        row: dict[str, float] = {}
        for name, (env, seeds) in self.heldout.items():
            f, steps = evaluate(model, env, seeds, str(self.config.env.fitness))
            row[f"heldout_{name}_best"] = float(f.mean())
            self.heldout_env_steps += steps
        row[HELDOUT_STEPS] = self.heldout_env_steps
        return row

    def close(self) -> None:
        self.env.close()
        for env, _ in self.heldout.values():
            env.close()


class PPORun(ClosesOnExit):
    """A PPO run, checked and its folder claimed (by ``stack``); :meth:`train` runs it.

    PPO runs do not resume: a stopped run keeps its evaluations so far and ``model.zip``."""

    def __init__(
        self,
        config: PPORunConfig,
        stack: contextlib.ExitStack,
        say: Say = quiet,
    ) -> None:
        self.config = config
        self.out = Path(str(config.out))
        self._stack, self._say = stack, say
        self.generation = 0  # PPO runs start afresh

    def train(self, callbacks: Sequence[Any] = ()) -> RunResult:
        """Train for ``timesteps`` env steps, evaluating every ``eval_every``. Ctrl-C saves
        ``model.zip`` and propagates."""
        sb3 = require_sb3()
        import torch

        # One thread: PPO's small MLP gains nothing from more, and on a shared machine torch's
        # default (one thread per core) spends its time contending for them.
        torch.set_num_threads(1)
        config, out, cfg = self.config, self.out, self.config.algorithm
        seeds = eval_seeds(config.seed, cfg.eval_episodes or config.env.episodes)
        document = config_document(
            config.to_dict(), config.seed, stable_baselines3=sb3.__version__, eval_seeds=list(seeds)
        )
        files = RunFiles(out, document)
        self._say(f"run folder {out}")
        loggers = make_loggers(config.log, out, document)
        for logger in loggers:
            self._stack.callback(logger.close)
        callbacks = [*loggers, *callbacks]
        train_env = training_env(config.env, cfg.n_envs)
        evaluations = _Evaluations(config, seeds, files, callbacks, self._say)
        board = out / "tensorboard" if "tensorboard" in config.log else None
        model = make_model(sb3, config, train_env, board)
        from stable_baselines3.common.callbacks import BaseCallback

        class EvalCallback(BaseCallback):
            """Evaluates every ``eval_every`` env steps (checked after each step)."""

            def __init__(self) -> None:
                super().__init__()
                self.next_eval = cfg.eval_every

            def _on_step(self) -> bool:
                if self.num_timesteps < self.next_eval:
                    return True
                self.next_eval += cfg.eval_every
                return evaluations(model, self.num_timesteps)

        try:
            if evaluations(model, 0):
                model.learn(config.timesteps, callback=EvalCallback(), progress_bar=False)
            if evaluations.records[-1].env_steps != model.num_timesteps:
                evaluations(model, model.num_timesteps)
            save_model(model, out / "model.zip")
        except KeyboardInterrupt:
            save_model(model, out / "model.zip")
            raise
        finally:
            train_env.close()
            evaluations.close()
        best = evaluations.best
        return RunResult(
            out=out,
            best_fitness=best["fitness"],
            best_at=f"evaluation {best['generation']}, {best['env_steps']} steps",
            stop_reason="timesteps",
            records=tuple(evaluations.records),
            evaluations=len(seeds) * len(evaluations.records),
            env_steps=model.num_timesteps,
            wall_time_s=time.perf_counter() - evaluations.start,
            files=("metrics.csv", "best.json", "model.zip"),
        )

    def close(self) -> None:
        self._stack.close()
