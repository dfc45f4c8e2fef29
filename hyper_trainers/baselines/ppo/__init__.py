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

One module per concern: :mod:`.config` (the options and the run's config), :mod:`.model`
(stable-baselines3's side: env, model, policy, evaluation; SB3 and torch imported only when
used), :mod:`.run` (a run resolved, trained and written), :mod:`.kind` (the run kind) and
:mod:`.replay`.
"""

from hyper_trainers.baselines.ppo.config import PPOConfig, PPORunConfig, ppo_bytes
from hyper_trainers.baselines.ppo.kind import PPOKind
from hyper_trainers.baselines.ppo.model import eval_seeds, flat_env
from hyper_trainers.baselines.ppo.replay import replay_parts
from hyper_trainers.baselines.ppo.run import PPORun, resolve

__all__ = [
    "PPOConfig",
    "PPOKind",
    "PPORun",
    "PPORunConfig",
    "eval_seeds",
    "flat_env",
    "ppo_bytes",
    "replay_parts",
    "resolve",
]
