"""The PPO baseline behind ``hyper-train --algo ppo --timesteps N`` (stable-baselines3, ``ppo``
extra).

A sanity baseline, not a tuning contest: SB3's PPO with its standard MLP policy on the env's
flattened observation (``gymnasium.wrappers.FlattenObservation`` for ViVAE's 3 × 5 sensor grid),
writing the same run folder as evolution so that ``replay`` and ``plot`` work on it:

* ``metrics.csv``: a row every ``eval_every`` env steps with the fitness of ``eval_episodes``
  deterministic evaluation episodes (always the same seeds), in the run's fitness measure;
  ``generation`` counts evaluations, ``evaluations`` the evaluation episodes so far and
  ``env_steps`` the training steps;
* ``model.zip`` (the final policy) and ``best_model.zip`` (the best evaluated one), SB3's own
  zip of JSON and tensors; ``best.json`` (its fitness, evaluation and episode seeds).

Hyperparameters (see docs/ppo.md for why): SB3's defaults for continuous control (lr 3e-4,
2048 steps per update, 10 epochs of minibatch 64, γ 0.99, GAE λ 0.95, clip 0.2) except a
smaller initial action noise (``log_std_init`` −0.5, σ ≈ 0.6): the wheel speeds live in [−1, 1],
and with the default σ = 1 about a third of the sampled actions fall outside and are clipped.

stable-baselines3 and torch are imported only when this module is used.
"""

from __future__ import annotations

import io
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hyper_trainers.core.envs import preset_for, resolve_spec
from hyper_trainers.core.rollout import generation_seed
from hyper_trainers.core.trainer import GenerationRecord
from hyper_trainers.core.typed_config import ConfigError, from_dict
from hyper_trainers.runs.atomic import atomic_write_bytes, atomic_write_json
from hyper_trainers.runs.config import EnvConfig
from hyper_trainers.runs.folder import write_metrics
from hyper_trainers.runs.replay import (
    Controller,
    ReplayError,
    bad_field,
    count_field,
    fitness_field,
    is_integer,
    play,
    read_json,
    run_config,
)
from hyper_trainers.version import __version__

PROG = "hyper-train"


@dataclass(frozen=True)
class PPOConfig:
    """Options of ``--algo ppo`` (``--set algorithm.<name>=...``); see the module docstring.

    Attributes:
        learning_rate: Adam step size.
        n_envs: envs stepped together while collecting rollouts (SB3's ``DummyVecEnv``);
            more envs amortise the policy's forward pass over a batch.
        n_steps: env steps per rollout and env (an update sees ``n_steps * n_envs`` steps).
        batch_size: minibatch size.
        n_epochs: passes over each rollout.
        gamma: discount factor.
        gae_lambda: GAE λ.
        clip_range: PPO's ratio clip.
        ent_coef: entropy bonus.
        log_std_init: initial log σ of the Gaussian policy.
        net_arch: hidden layer sizes of the policy and value MLPs.
        eval_every: env steps between evaluations (metrics.csv rows).
        eval_episodes: deterministic evaluation episodes per row (default: ``env.episodes``).
    """

    learning_rate: float = 3e-4
    n_envs: int = 1
    n_steps: int = 2048
    batch_size: int = 64
    n_epochs: int = 10
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    log_std_init: float = -0.5
    net_arch: tuple[int, ...] = (64, 64)
    eval_every: int = 10_000
    eval_episodes: int | None = None

    def __post_init__(self) -> None:
        for name in ("n_envs", "n_steps", "batch_size", "n_epochs", "eval_every"):
            if getattr(self, name) < 1:
                raise ConfigError(f"algorithm.{name} must be at least 1, got {getattr(self, name)}")
        if not self.net_arch or any(n < 1 for n in self.net_arch):
            raise ConfigError(f"algorithm.net_arch must be layer sizes >= 1, got {self.net_arch}")
        if self.eval_episodes is not None and self.eval_episodes < 1:
            raise ConfigError(
                f"algorithm.eval_episodes must be at least 1, got {self.eval_episodes}"
            )


def ppo_bytes(cfg: PPOConfig, obs_size: int, act_size: int) -> float:
    """Bytes PPO allocates for these options (float32): the rollout buffer of ``n_steps ×
    n_envs`` transitions (observation, action, mean and log σ, six scalars), and the policy and
    value MLPs' parameters four times over (weights, gradients, Adam's two moments) plus a
    minibatch's activations."""
    buffer = float(cfg.n_steps) * cfg.n_envs * (obs_size + 3 * act_size + 6)
    sizes = [obs_size, *cfg.net_arch]
    layers = sum(float(a) * b + b for a, b in zip(sizes, sizes[1:], strict=False))
    heads = float(sizes[-1]) * (act_size + 1)
    activations = float(cfg.batch_size) * sum(sizes) * 2
    return 4.0 * (buffer + 4 * (2 * layers + heads) + activations)


def flat_env(
    env_id: str,
    kwargs: dict[str, Any],
    render_mode: str | None = None,
    max_steps: int | None = None,
) -> gym.Env:
    """The env as PPO sees it: a non-flat Box observation flattened (ViVAE's is flat already),
    and its episodes truncated after ``max_steps`` (``env.max_steps``) if set, in training and
    evaluation alike."""
    env = gym.make(resolve_spec(env_id).id, render_mode=render_mode, **kwargs)
    if max_steps is not None:
        env = gym.wrappers.TimeLimit(env, max_steps)
    space = env.observation_space
    if isinstance(space, gym.spaces.Box) and len(space.shape) != 1:
        env = gym.wrappers.FlattenObservation(env)
    return env


def eval_seeds(seed: int, episodes: int) -> tuple[int, ...]:
    """The fixed evaluation episodes of a PPO run: every evaluation plays the same ones, hashed
    from (seed, 2**31), a generation no evolution run reaches."""
    base = generation_seed(seed, 2**31)  # a generation evolution never reaches
    return tuple(range(base, base + episodes))


def _train_env(env_cfg: EnvConfig, n_envs: int) -> Any:
    """One flat env, or ``n_envs`` of them in SB3's DummyVecEnv (PPO seeds them seed + i)."""

    def make() -> gym.Env:
        return flat_env(env_cfg.id, env_cfg.kwargs, max_steps=env_cfg.max_steps)

    if n_envs == 1:
        return make()
    from stable_baselines3.common.vec_env import DummyVecEnv

    return DummyVecEnv([make] * n_envs)


def sb3_policy(model: Any) -> tuple[Callable[[Any], Any], Callable[[], None]]:
    def act(obs: Any) -> Any:
        action, _ = model.predict(obs, deterministic=True)
        return action

    return act, lambda: None


def evaluate(model: Any, env: gym.Env, seeds: tuple[int, ...], measure: str) -> np.ndarray:
    act, _ = sb3_policy(model)
    return np.array([play(env, act, s, measure)[0] for s in seeds])


def _save_model(model: Any, path: Path) -> None:
    """SB3's ``model.save`` into memory, then atomically into ``path``: a crash or a full disk
    mid-save leaves the previous zip, never half of one."""
    buffer = io.BytesIO()
    model.save(buffer)
    atomic_write_bytes(path, buffer.getvalue())


def require_sb3() -> Any:
    """stable-baselines3, or a ConfigError that says how to install it."""
    try:
        import stable_baselines3
    except ImportError:
        raise ConfigError(
            "--algo ppo needs stable-baselines3: pip install 'vivae-hyper[ppo]'"
        ) from None
    return stable_baselines3


def train(
    env_cfg: EnvConfig,
    cfg: PPOConfig,
    timesteps: int,
    seed: int,
    out: Path,
    tensorboard: bool = False,
) -> dict[str, Any]:
    """Train PPO for ``timesteps`` env steps, evaluating every ``cfg.eval_every``, and write the
    run folder ``out``; returns the best evaluation (``fitness``, ``generation``, ``env_steps``).

    ``env_cfg.fitness`` must be resolved. Ctrl-C saves ``model.zip`` and propagates.
    """
    sb3 = require_sb3()
    fitness = env_cfg.fitness
    import torch

    # One thread: PPO's small MLP gains nothing from more, and on a shared machine torch's
    # default (one thread per core) spends its time contending for them.
    torch.set_num_threads(1)
    episodes = cfg.eval_episodes or env_cfg.episodes
    seeds = eval_seeds(seed, episodes)
    out.mkdir(parents=True, exist_ok=True)
    config = {
        "env": asdict(env_cfg),
        "algorithm": {"name": "ppo", **asdict(cfg), "net_arch": list(cfg.net_arch)},
        "timesteps": timesteps,
        "seed": seed,
        "out": str(out),
    }
    atomic_write_json(
        out / "config.json",
        {
            "package": "vivae-hyper",
            "version": __version__,
            "stable_baselines3": sb3.__version__,
            "seed": seed,
            "config": config,
            "eval_seeds": list(seeds),
        },
    )
    print(f"{PROG}: run folder {out}", file=sys.stderr)
    start = time.perf_counter()
    train_env = _train_env(env_cfg, cfg.n_envs)
    eval_env = flat_env(env_cfg.id, env_cfg.kwargs, max_steps=env_cfg.max_steps)
    model = sb3.PPO(
        "MlpPolicy",
        train_env,
        learning_rate=cfg.learning_rate,
        n_steps=cfg.n_steps,
        batch_size=cfg.batch_size,
        n_epochs=cfg.n_epochs,
        gamma=cfg.gamma,
        gae_lambda=cfg.gae_lambda,
        clip_range=cfg.clip_range,
        ent_coef=cfg.ent_coef,
        policy_kwargs={"net_arch": list(cfg.net_arch), "log_std_init": cfg.log_std_init},
        seed=seed,
        device="cpu",
        verbose=0,
        tensorboard_log=str(out / "tensorboard") if tensorboard else None,
    )
    records: list[GenerationRecord] = []
    best: dict[str, Any] = {"fitness": -np.inf}

    def evaluate_now(steps: int) -> None:
        f = evaluate(model, eval_env, seeds, fitness)
        mean = float(f.mean())
        if mean > best["fitness"]:
            _save_model(model, out / "best_model.zip")
            best.update(fitness=mean, generation=len(records), env_steps=steps)
            atomic_write_json(
                out / "best.json",
                {
                    "fitness": mean,
                    "generation": len(records),
                    "env_steps": steps,
                    "env": env_cfg.id,
                    "algorithm": "ppo",
                    "fitness_measure": fitness,
                    "seed": seed,
                    "seeds": list(seeds),
                    "episode_fitness": f.tolist(),
                    "model": "best_model.zip",
                },
            )
        records.append(
            GenerationRecord(
                generation=len(records),
                best_fitness=float(f.max()),
                mean_fitness=mean,
                median_fitness=float(np.median(f)),
                std_fitness=float(f.std()),
                best_so_far=float(best["fitness"]),
                evaluations=len(seeds) * (len(records) + 1),
                env_steps=steps,
                wall_time_s=time.perf_counter() - start,
            )
        )
        write_metrics(out / "metrics.csv", records)
        print(
            f"{PROG}: {steps} steps: eval fitness {mean:.4g} (best {best['fitness']:.4g})",
            file=sys.stderr,
        )

    from stable_baselines3.common.callbacks import BaseCallback

    class EvalCallback(BaseCallback):
        """Evaluates every ``eval_every`` env steps (checked after each step)."""

        def __init__(self) -> None:
            super().__init__()
            self.next_eval = cfg.eval_every

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_eval:
                evaluate_now(self.num_timesteps)
                self.next_eval += cfg.eval_every
            return True

    try:
        evaluate_now(0)
        model.learn(total_timesteps=timesteps, callback=EvalCallback(), progress_bar=False)
        if not records or records[-1].env_steps != model.num_timesteps:
            evaluate_now(model.num_timesteps)
        _save_model(model, out / "model.zip")
    except KeyboardInterrupt:
        _save_model(model, out / "model.zip")
        raise
    finally:
        train_env.close()
        eval_env.close()
    wall = time.perf_counter() - start
    print(
        f"{PROG}: {len(records)} evaluations, {model.num_timesteps} env steps, {wall:.1f} s wall "
        f"time\n{PROG}: files: {out / 'metrics.csv'}, {out / 'best.json'}, {out / 'model.zip'}",
        file=sys.stderr,
    )
    return best


def replay_parts(folder: Path) -> tuple[Controller, Any, Any, str, int | None]:
    """What ``hyper-train replay`` needs for a PPO run: the best model and its episodes."""
    sb3 = require_sb3()
    folder = Path(folder)
    config = run_config(folder)
    path = folder / "best.json"
    best = read_json(path)
    saved_env = dict(config["env"])
    if isinstance(saved_env.get("kwargs"), dict):  # replay renders as asked
        saved_env["kwargs"] = {k: v for k, v in saved_env["kwargs"].items() if k != "render_mode"}
    try:  # config.json's env, checked as the run checked it
        env = from_dict(EnvConfig, saved_env, where="env.")
    except ConfigError as error:
        raise ReplayError(f"'{folder / 'config.json'}': {error}") from None
    model = best.get("model", "best_model.zip")
    if not isinstance(model, str) or Path(model).name != model or model in ("", ".", ".."):
        raise bad_field(path, "model", "a file name in the run folder", model)
    seeds = best.get("seeds")
    if not isinstance(seeds, list) or not seeds or not all(is_integer(s) for s in seeds):
        raise bad_field(path, "seeds", "a list of episode seeds", seeds)
    if min(seeds) < 0:
        raise bad_field(path, "seeds", "non-negative", seeds)
    controller = Controller(
        fitness_field(best, path), count_field(best, path, "generation"), tuple(seeds)
    )
    model_path = folder / model
    if not model_path.exists():
        raise ReplayError(f"'{model_path}' does not exist")
    model = sb3.PPO.load(model_path, device="cpu")

    def make_env(render_mode: str | None) -> gym.Env:
        return flat_env(env.id, env.kwargs, render_mode, env.max_steps)

    fitness = env.fitness or preset_for(env.id).fitness
    return controller, make_env, lambda: sb3_policy(model), fitness, env.max_steps
