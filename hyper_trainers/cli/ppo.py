"""``hyper-train --algo ppo --timesteps N``: the PPO baseline from the command line.

The flags and ``--set`` keys PPO takes are checked here (:func:`resolve`); the training itself is
:func:`hyper_trainers.baselines.ppo.train`.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

import gymnasium as gym

from hyper_trainers.baselines import ppo
from hyper_trainers.baselines.ppo import PPOConfig, ppo_bytes, require_sb3
from hyper_trainers.cli.parser import PROG, fail, interrupted_by, interrupted_status
from hyper_trainers.core.envs import EnvError, episode_cap, make_env, preset_for
from hyper_trainers.core.limits import check_memory, count
from hyper_trainers.core.rollout import FITNESS_BUILTINS
from hyper_trainers.core.typed_config import ConfigError, from_dict, merge, nest, parse_override
from hyper_trainers.runs.claim import FolderError, claim_folder
from hyper_trainers.runs.config import EnvConfig
from hyper_trainers.runs.folder import occupied


def resolve(args: argparse.Namespace) -> tuple[EnvConfig, PPOConfig]:
    """The env and PPO options of a ``--algo ppo`` command line; a ConfigError names a flag or
    key that PPO does not take."""
    unused = {
        "generations": "--generations",
        "pop_size": "--pop-size",
        "evaluator": "--evaluator",
        "workers": "--workers",
        "ray_address": "--ray-address",
        "resume": "--resume",
        "checkpoint_every": "--checkpoint-every",
        "config": "--config",
        "target": "--target",
    }
    for dest, flag in unused.items():
        if getattr(args, dest) is not None:
            raise ConfigError(f"{flag} is not used by --algo ppo (its budget is --timesteps)")
    if args.timesteps is None or args.timesteps < 1:
        raise ConfigError("--algo ppo needs --timesteps N (N >= 1)")
    data: dict[str, Any] = {"env": {}, "algorithm": {}}
    if args.env is not None:
        data["env"]["id"] = args.env
    if args.episodes is not None:
        data["env"]["episodes"] = args.episodes
    for item in args.set:
        path, value = parse_override(item)
        if path[0] not in ("env", "algorithm") or len(path) < 2:
            raise ConfigError(
                f"--set {'.'.join(path)}: --algo ppo takes env.* and algorithm.* keys only"
            )
        data = merge(data, nest(path, value))
    algorithm = {k: v for k, v in data["algorithm"].items() if k != "name"}
    allowed = {f.name for f in fields(PPOConfig)}
    unknown = [k for k in algorithm if k not in allowed]
    if unknown:
        raise ConfigError(
            f"unknown key 'algorithm.{unknown[0]}'; allowed keys for 'ppo': "
            f"{', '.join(sorted(allowed))}"
        )
    env_cfg = from_dict(EnvConfig, data["env"], where="env.")
    ppo_cfg = from_dict(PPOConfig, algorithm, where="algorithm.")
    if env_cfg.robots != "first":
        raise ConfigError(
            f"env.robots={env_cfg.robots}: PPO trains one robot; for one policy on every robot "
            "see examples/pettingzoo_ppo.py"
        )
    return env_cfg, ppo_cfg


def main_from_args(args: argparse.Namespace, stack: contextlib.ExitStack) -> int:
    """``hyper-train --algo ppo``: train, evaluate regularly, write the run folder (claimed on
    ``stack``, released when it closes)."""
    try:
        env_cfg, cfg = resolve(args)
        probe = make_env(env_cfg.id, env_cfg.kwargs)
        try:
            max_steps, notice = episode_cap(probe, env_cfg.id, env_cfg.max_steps)
            obs_size = gym.spaces.flatdim(probe.observation_space)
            act_size = gym.spaces.flatdim(probe.action_space)
        finally:
            probe.close()
        check_memory(
            f"--algo ppo with algorithm.n_steps={cfg.n_steps}, n_envs={cfg.n_envs}, "
            f"net_arch={list(cfg.net_arch)} on {count(obs_size)} observations: its rollout "
            "buffer and networks",
            ppo_bytes(cfg, obs_size, act_size),
        )
        fitness = env_cfg.fitness or preset_for(env_cfg.id).fitness
        if fitness not in FITNESS_BUILTINS and "ViVAE" not in env_cfg.id:
            raise ConfigError(f"env.fitness '{fitness}': PPO runs support return or mean_reward")
        require_sb3()
        seed = 0 if args.seed is None else args.seed
        name = env_cfg.id.split(":")[-1]
        out = Path(args.out or f"runs/ppo-{name}-s{seed}-{time.strftime('%Y%m%d-%H%M%S')}")
        stack.enter_context(claim_folder(out))  # then look: see cli.train
        if occupied(out):
            raise ConfigError(f"run folder '{out}' already exists and is not empty; choose --out")
        if args.tensorboard:
            import tensorboard  # noqa: F401
    except ImportError:
        return fail("--tensorboard needs tensorboard: pip install tensorboard", 2)
    except (ConfigError, EnvError, ValueError, FolderError) as error:
        return fail(str(error), 2)

    if notice is not None:
        print(f"{PROG}: {notice}", file=sys.stderr)
    env_cfg = EnvConfig(**{**asdict(env_cfg), "fitness": fitness, "max_steps": max_steps})
    try:
        best = ppo.train(env_cfg, cfg, args.timesteps, seed, out, args.tensorboard)
    except KeyboardInterrupt as interrupt:  # Ctrl-C or SIGTERM
        print(
            f"{PROG}: {interrupted_by(interrupt)}; {out} holds the evaluations so far "
            "(PPO runs cannot be resumed)",
            file=sys.stderr,
        )
        return interrupted_status(interrupt)
    print(
        f"best fitness {best['fitness']:.6g} (evaluation {best['generation']}, "
        f"{best['env_steps']} steps); stopped by timesteps; run folder {out}"
    )
    return 0
