"""stable-baselines3's side: the env as PPO sees it, the model, its policy and its evaluation.

stable-baselines3 and torch are imported only when a function here needs them."""

from __future__ import annotations

import io
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hyper_trainers.baselines.ppo.config import PPORunConfig
from hyper_trainers.core.envs import resolve_spec
from hyper_trainers.core.rollout import generation_seed
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.runs.atomic import atomic_write_bytes
from hyper_trainers.runs.config import EnvConfig
from hyper_trainers.runs.replay import play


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


def training_env(env_cfg: EnvConfig, n_envs: int) -> Any:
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


def evaluate(
    model: Any, env: gym.Env, seeds: tuple[int, ...], measure: str
) -> tuple[np.ndarray, int]:
    """The deterministic policy's fitness on each of ``seeds``, each episode played and scored
    by replay's ``play`` (:mod:`hyper_trainers.core.fitness`, as every run kind scores one),
    and the env steps they took."""
    act, _ = sb3_policy(model)
    played = [play(env, act, s, measure)[:2] for s in seeds]
    return np.array([f for f, _ in played]), sum(n for _, n in played)


def save_model(model: Any, path: Path) -> None:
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


def make_model(sb3: Any, config: PPORunConfig, train_env: Any, tensorboard: Path | None) -> Any:
    cfg = config.algorithm
    return sb3.PPO(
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
        seed=config.seed,
        device="cpu",
        verbose=0,
        tensorboard_log=None if tensorboard is None else str(tensorboard),
    )
