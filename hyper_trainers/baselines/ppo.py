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

import contextlib
import io
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hyper_trainers.core.callbacks import check_loggers, make_loggers
from hyper_trainers.core.envs import episode_cap, make_env, resolve_spec
from hyper_trainers.core.limits import check_memory, count
from hyper_trainers.core.rollout import generation_seed
from hyper_trainers.core.trainer import GenerationRecord
from hyper_trainers.core.traits import env_traits
from hyper_trainers.core.typed_config import ConfigError, from_dict
from hyper_trainers.runs.atomic import atomic_write_bytes
from hyper_trainers.runs.config import EnvConfig, check_logger_names
from hyper_trainers.runs.experiment import check_fitness
from hyper_trainers.runs.folder import RunFiles, claim_new_folder, config_document
from hyper_trainers.runs.kind import ClosesOnExit, RunResult, Say, quiet
from hyper_trainers.runs.replay import Controller, ReplayError, ReplayParts, play
from hyper_trainers.runs.saved import (
    RunFolderError,
    bad_field,
    count_field,
    fitness_field,
    is_integer,
    read_json,
    run_config,
)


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
    """The deterministic policy's fitness on each of ``seeds``, each episode played and scored
    by replay's ``play`` (:mod:`hyper_trainers.core.fitness`, as every run kind scores one)."""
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


def _checked_options(data: Mapping[str, Any]) -> PPOConfig:
    options = {k: v for k, v in data.items() if k != "name"}
    allowed = {f.name for f in fields(PPOConfig)}
    unknown = [k for k in options if k not in allowed]
    if unknown:
        raise ConfigError(
            f"unknown key 'algorithm.{unknown[0]}'; allowed keys for 'ppo': "
            f"{', '.join(sorted(allowed))}"
        )
    return from_dict(PPOConfig, options, where="algorithm.")


@dataclass(frozen=True)
class PPORunConfig:
    """A whole PPO run, as ``config.json`` records it.

    Attributes:
        env: the env, as for evolution (``env.robots`` must be ``first``: PPO trains one robot).
        algorithm: PPO's options.
        timesteps: the env-step budget (``--timesteps``).
        seed: SB3's seed and the evaluation episodes' (:func:`eval_seeds`).
        out: the run folder (None = ``runs/ppo-<env>-s<seed>-<time>``).
        log: loggers of the evaluations (``tensorboard`` adds SB3's own scalars, ``wandb``).
    """

    env: EnvConfig = field(default_factory=EnvConfig)
    algorithm: PPOConfig = field(default_factory=PPOConfig)
    timesteps: int = 0
    seed: int = 0
    out: str | None = None
    log: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        check_logger_names(self.log)
        if isinstance(self.timesteps, bool) or not isinstance(self.timesteps, int):
            raise ConfigError(f"timesteps: expected an integer, got {self.timesteps!r}")
        if self.timesteps < 1:
            raise ConfigError("--algo ppo needs --timesteps N (N >= 1)")
        if self.seed < 0:
            raise ConfigError(f"seed must be at least 0, got {self.seed}")
        if self.env.robots != "first":
            raise ConfigError(
                f"env.robots={self.env.robots}: PPO trains one robot; for one policy on every "
                "robot see examples/pettingzoo_ppo.py"
            )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PPORunConfig:
        """From plain data (``algorithm.name`` may be given as ``ppo``); unknown keys fail."""
        data = dict(data)
        algorithm = data.pop("algorithm", None) or {}
        if not isinstance(algorithm, Mapping):
            raise ConfigError(f"algorithm: expected a mapping, got {algorithm!r}")
        if algorithm.get("name", "ppo") != "ppo":
            raise ConfigError(f"algorithm.name: '{algorithm['name']}' is not ppo")
        env = data.pop("env", None) or {}
        if not isinstance(env, Mapping):
            raise ConfigError(f"env: expected a mapping, got {env!r}")
        env_cfg = from_dict(EnvConfig, dict(env), where="env.")
        options = _checked_options(algorithm)
        return from_dict(cls, {**data, "env": env_cfg, "algorithm": options})

    def to_dict(self) -> dict[str, Any]:
        cfg = self.algorithm
        return {
            "env": asdict(self.env),
            "algorithm": {"name": "ppo", **asdict(cfg), "net_arch": list(cfg.net_arch)},
            "timesteps": self.timesteps,
            "seed": self.seed,
            "out": self.out,
            "log": list(self.log),
        }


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


def _model(sb3: Any, config: PPORunConfig, train_env: Any, tensorboard: Path | None) -> Any:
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
        self.env = flat_env(config.env.id, config.env.kwargs, max_steps=config.env.max_steps)
        self.best: dict[str, Any] = {"fitness": -np.inf}
        self.start = time.perf_counter()

    @property
    def records(self) -> list[GenerationRecord]:
        return self.files.rows

    def __call__(self, model: Any, steps: int) -> bool:
        env_cfg, out = self.config.env, self.files.path
        f = evaluate(model, self.env, self.seeds, str(env_cfg.fitness))
        mean, n = float(f.mean()), len(self.records)
        if mean > self.best["fitness"]:
            _save_model(model, out / "best_model.zip")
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
        )
        self.files.add_row(record)
        self.say(f"{steps} steps: eval fitness {mean:.4g} (best {self.best['fitness']:.4g})")
        results = [cb.on_generation(None, record, None) for cb in self.callbacks]
        return all(r is not False for r in results)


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
        train_env = _train_env(config.env, cfg.n_envs)
        evaluations = _Evaluations(config, seeds, files, callbacks, self._say)
        board = out / "tensorboard" if "tensorboard" in config.log else None
        model = _model(sb3, config, train_env, board)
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
            _save_model(model, out / "model.zip")
        except KeyboardInterrupt:
            _save_model(model, out / "model.zip")
            raise
        finally:
            train_env.close()
            evaluations.env.close()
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


class PPOKind:
    """``--algo ppo``: stable-baselines3's PPO, writing the same run folder as evolution."""

    name = "ppo"
    title = "PPO"
    config_type = PPORunConfig
    algorithms = ("ppo",)
    resumable = False
    counts_generations = False
    has_genotype = False

    summaries = {"ppo": "stable-baselines3's PPO baseline, needs --timesteps"}

    def options(self, algorithm: str) -> type:
        return PPOConfig

    def budget(self, generations: int | None, env_steps: int | None) -> dict[str, Any]:
        if generations is not None:
            raise ConfigError("a ppo run's budget is env_steps (timesteps), not generations")
        return {"timesteps": env_steps}

    def config_from_dict(self, data: Mapping[str, Any]) -> PPORunConfig:
        return PPORunConfig.from_dict(data)

    def check(self, config: PPORunConfig) -> None:
        resolve(config)
        check_loggers(config.log)

    def open(
        self,
        config: PPORunConfig,
        *,
        checkpoint_every: int | None = None,
        say: Say = quiet,
    ) -> PPORun:
        if checkpoint_every is not None:
            raise ConfigError("--checkpoint-every is not used by --algo ppo (it cannot resume)")
        config, notice = resolve(config)
        check_loggers(config.log)
        stack = claim_new_folder(Path(str(config.out)))
        if notice is not None:
            say(notice)
        return PPORun(config, stack, say)

    def resume(self, folder: Path, **_: Any) -> PPORun:
        raise RunFolderError(f"'{folder}' is a PPO run; PPO runs cannot be resumed")

    def replay(self, folder: Path, generation: int | None = None) -> ReplayParts:
        if generation is not None:
            raise ReplayError("--generation: a PPO run keeps its best and final model only")
        return replay_parts(folder)


def replay_parts(folder: Path) -> ReplayParts:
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

    fitness = env.fitness  # config.json holds the resolved measure
    if fitness is None:
        raise bad_field(folder / "config.json", "config.env.fitness", "a fitness measure", None)
    return ReplayParts(controller, make_env, lambda: sb3_policy(model), fitness, env.max_steps)
