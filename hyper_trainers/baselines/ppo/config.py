"""A PPO run's typed config: PPO's options (``--set algorithm.<name>``), the run around them, and
what the options allocate (checked before a run starts)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from hyper_trainers.core.bounds import MAX_ENV_STEPS, MAX_ENVS, MAX_EPISODES, MAX_EPOCHS, at_most
from hyper_trainers.core.typed_config import ConfigError, from_dict
from hyper_trainers.runs.config import EnvConfig, HeldoutSet, check_heldout, check_logger_names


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
        at_most("algorithm.eval_episodes", self.eval_episodes, MAX_EPISODES)
        at_most("algorithm.n_epochs", self.n_epochs, MAX_EPOCHS)
        at_most("algorithm.n_envs", self.n_envs, MAX_ENVS)
        at_most("algorithm.eval_every", self.eval_every, MAX_ENV_STEPS)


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
        heldout: name → episodes the policy never trains on, on which each evaluation also
            scores it (``heldout_<name>_best``; their env steps count in no budget).
    """

    env: EnvConfig = field(default_factory=EnvConfig)
    algorithm: PPOConfig = field(default_factory=PPOConfig)
    timesteps: int = 0
    seed: int = 0
    out: str | None = None
    log: tuple[str, ...] = ()
    heldout: dict[str, HeldoutSet] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_logger_names(self.log)
        check_heldout(self.heldout, 1)
        if isinstance(self.timesteps, bool) or not isinstance(self.timesteps, int):
            raise ConfigError(f"timesteps: expected an integer, got {self.timesteps!r}")
        if self.timesteps < 1:
            raise ConfigError("--algo ppo needs --timesteps N (N >= 1)")
        at_most("timesteps", self.timesteps, MAX_ENV_STEPS)
        if self.seed < 0:
            raise ConfigError(f"seed must be at least 0, got {self.seed}")
        if self.env.robots != "first":
            raise ConfigError(
                f"env.robots={self.env.robots}: PPO trains one robot; for one policy on every "
                "robot see examples/pettingzoo_ppo.py"
            )
        if self.env.descriptors:
            raise ConfigError(
                "env.descriptors: PPO collects no behaviour descriptors (they are for the "
                "evolution runs' quality-diversity search)"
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
            **(
                {"heldout": {k: asdict(v) for k, v in self.heldout.items()}} if self.heldout else {}
            ),
        }
