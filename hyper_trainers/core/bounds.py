"""Upper bounds on every count a user sets, checked with the config before anything runs.

A budget or a count of work (generations, env steps, episodes, network updates per step) is
otherwise only bounded below, so ``generations: 1e30`` or ``activation_steps=1000000000``
would run without end. Each bound is far beyond a real run (the paper's runs: 100
generations or 5·10⁶ env steps, a few episodes, three network updates per step) yet small
enough that a run at the bound ends and its counters fit in int64. Sizes that allocate in
proportion (a population, a sensor grid) are bounded by the memory budget instead
(:mod:`hyper_trainers.core.limits`).
"""

from __future__ import annotations

from hyper_trainers.core.typed_config import ConfigError

#: a run's generation budget: 10⁹ generations at 1 ms each (a tiny population on a trivial
#: env) is eleven days of one core
MAX_GENERATIONS = 10**9
#: a run's env-step budget (``max_env_steps``, PPO's ``timesteps``): 10¹² steps at 10⁶
#: steps/s is eleven days of one core
MAX_ENV_STEPS = 10**12
#: steps of one episode (``env.max_steps``): 10⁹ steps is a quarter of a day of one core at
#: 10⁵ steps/s, for each individual
MAX_EPISODE_STEPS = 10**9
#: episodes of one evaluation (``env.episodes``, PPO's ``eval_episodes``): 10⁴ resolve a mean
#: to 1 % of its spread
MAX_EPISODES = 10_000
#: synchronous network updates per env step (ES-HyperNEAT's ``activation_steps``, or its
#: ``iteration_level`` + 2): four times the longest path through its default cap of 256
#: hidden neurons, and already a thousandfold slower rollout
MAX_ACTIVATION_STEPS = 1_000
#: passes over one rollout (PPO's ``n_epochs``; SB3's default is 10)
MAX_EPOCHS = 10_000
#: most nested function calls of a GP tree (``max_depth``; HyperGP's is 3): a full binary
#: tree of depth 20 already has 10⁶ nodes, for each individual
MAX_TREE_DEPTH = 20
#: envs stepped together (PPO's ``n_envs``): each is a whole env, built before training
MAX_ENVS = 4096


def shown(limit: int) -> str:
    """``1000000000`` → ``"1 000 000 000"`` (thin groups from 10 000 on)."""
    return f"{limit:,}".replace(",", " ") if limit >= 10_000 else str(limit)


def at_most(key: str, value: int | None, limit: int, see: str = "") -> None:
    """Refuse ``value`` above ``limit`` in one line naming ``key`` and the limit (``see``: a
    page to read, appended in parentheses)."""
    if value is not None and value > limit:
        where = f" (see {see})" if see else ""
        raise ConfigError(f"{key}={value} is above the limit of {shown(limit)}{where}")
