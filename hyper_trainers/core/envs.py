"""Env ids, per-env defaults and the vector envs the evaluators step.

Ids are Gymnasium ids; ``module:EnvId`` imports ``module`` first (so third-party packages register
their envs), and a bare id Gymnasium does not know imports the module of the env family that
claims it (``ViVAE-…``: :mod:`vivae_gym`; see :func:`hyper_trainers.core.traits.family_module`).
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import EnvSpec, load_env_creator
from gymnasium.vector import AutoresetMode

from hyper_trainers.core.traits import EnvTraits, family_module

Vectorization = Literal["auto", "native", "sync"]


class EnvError(ValueError):
    """An env id cannot be resolved or the env cannot be built; the message is one line."""


def resolve_spec(env_id: str) -> EnvSpec:
    """The registered spec for ``env_id``, importing its module if needed."""
    module, _, name = env_id.rpartition(":")
    if module:
        try:
            importlib.import_module(module)
        except ImportError as error:
            raise EnvError(f"cannot import module '{module}' for env '{env_id}': {error}") from None
    elif name not in gym.registry and (family := family_module(name)) is not None:
        try:
            importlib.import_module(family)
        except ImportError as error:
            raise EnvError(
                f"env '{env_id}' needs {family}, which fails to import: {error}"
            ) from None
    try:
        return gym.spec(name)
    except gym.error.Error as error:
        raise EnvError(
            f"unknown env '{env_id}' ({str(error).strip().splitlines()[0]}); "
            "third-party envs need their module, as in 'module:EnvId'"
        ) from None


#: The episode cap of an env registered without a time limit (no ``max_episode_steps``, no
#: ``TimeLimit``), whose episodes might never end: 10× ViVAE's 1000-step episodes and above every
#: Gymnasium time limit (CartPole 500, MuJoCo 1000), so that it only binds on episodes that were
#: not going to end; yet a generation of 100 such episodes stays at 10⁶ steps, minutes rather
#: than forever. ``env.max_steps`` overrides it.
DEFAULT_MAX_STEPS = 10_000


def has_time_limit(env: gym.Env) -> bool:
    """Whether ``env`` truncates its episodes: a ``max_episode_steps`` in its spec or a
    ``TimeLimit`` anywhere in its wrappers."""
    if env.spec is not None and env.spec.max_episode_steps is not None:
        return True
    while isinstance(env, gym.Wrapper):
        if isinstance(env, gym.wrappers.TimeLimit):
            return True
        env = env.env
    return False


def episode_cap(env: gym.Env, env_id: str, max_steps: int | None) -> tuple[int | None, str | None]:
    """The episode cap to run ``env`` with, and the one-line notice to print when it is the
    default :data:`DEFAULT_MAX_STEPS` (an env without a time limit and no ``max_steps``)."""
    if max_steps is not None or has_time_limit(env):
        return max_steps, None
    return DEFAULT_MAX_STEPS, (
        f"env '{env_id}' has no time limit: episodes end after {DEFAULT_MAX_STEPS} steps "
        "(change with --set env.max_steps=N)"
    )


#: keywords ``gymnasium.make`` takes for itself, never passed to an env's class
MAKE_KEYWORDS = frozenset(
    {"max_episode_steps", "autoreset", "apply_api_compatibility", "disable_env_checker"}
)


def env_blueprint(env_id: str, kwargs: Mapping[str, Any] | None = None) -> Any | None:
    """What the env's class says an env of these arguments would be, without building it: its
    ``blueprint`` trait (see :mod:`hyper_trainers.core.traits`), called with the spec's and
    ``kwargs``' arguments. None if the class has none, or refuses the arguments (building the
    env then says why, in its own words)."""
    spec = resolve_spec(env_id)
    given = {**spec.kwargs, **dict(kwargs or {})}
    try:
        entry: Any = spec.entry_point
        creator = load_env_creator(entry) if isinstance(entry, str) else entry
        plan = getattr(creator, "blueprint", None)
        if not callable(plan):
            return None
        return plan(**{key: value for key, value in given.items() if key not in MAKE_KEYWORDS})
    except Exception:  # noqa: BLE001 - any refusal is make_env's to report
        return None


def make_env(env_id: str, kwargs: Mapping[str, Any] | None = None) -> gym.Env:
    """One env instance (to read its spaces and build the adapter)."""
    spec = resolve_spec(env_id)
    try:
        return gym.make(spec.id, **dict(kwargs or {}))
    except Exception as error:  # any constructor failure is bad user input here
        raise EnvError(f"cannot create env '{env_id}' with {dict(kwargs or {})}: {error}") from None


def _shown_space(space: Any) -> str:
    text = str(space)
    return text if len(text) <= 80 else text[:77] + "..."


def space_mismatch(env: gym.Env, spaces: tuple[Any, Any]) -> str | None:
    """How ``env``'s observation or action space differs from ``spaces`` (another env's, that
    a controller was trained in), in words; None when both are the same."""
    for what, ours, theirs in zip(
        ("observation", "action"), (env.observation_space, env.action_space), spaces, strict=True
    ):
        if ours != theirs:
            return (
                f"its env's {what} space {_shown_space(ours)} differs from the training env's "
                f"{_shown_space(theirs)}"
            )
    return None


def make_vector_env(
    env_id: str,
    kwargs: Mapping[str, Any] | None,
    num_envs: int,
    mode: Literal["native", "sync"],
    team_size: int = 1,
) -> gym.vector.VectorEnv:
    """``num_envs`` copies of the env; ``native`` uses its vector entry point (one batched env),
    ``sync`` Gymnasium's SyncVectorEnv, both with next-step autoreset. ``team_size > 1``
    groups the native env's copies into teams (see :func:`team_size_of`)."""
    spec = resolve_spec(env_id)
    kwargs = dict(kwargs or {})
    if team_size > 1:
        if mode != "native":
            raise EnvError(f"teams of env '{env_id}' need vectorization 'native', not '{mode}'")
        return _make_team_env(spec.id, env_id, kwargs, num_envs, team_size)
    if mode == "native":
        return gym.make_vec(
            spec.id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs
        )
    return gym.make_vec(
        spec.id,
        num_envs=num_envs,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": AutoresetMode.NEXT_STEP},
        **kwargs,
    )


def team_size_of(traits: EnvTraits, env_id: str) -> int:
    """The robots of a team of the env whose traits are ``traits``: every agent of its scenario.

    A team env is one whose native vector env takes ``team_size=k`` (sub-env ``i`` is agent
    ``i % k`` of arena ``i // k``, arena ``t`` seeded ``s + t``, a team's agents ending together;
    ViVAE's does) and whose single env says how many agents its scenario holds (its
    ``team_size`` trait, :mod:`hyper_trainers.core.traits`).
    """
    size = traits.team_size
    if size is None:
        raise EnvError(
            f"env '{env_id}' has no teams (its env says nothing about a scenario's robots); "
            "use env.robots=first"
        )
    return size


def _make_team_env(
    gym_id: str, env_id: str, kwargs: dict[str, Any], num_envs: int, team_size: int
) -> gym.vector.VectorEnv:
    try:
        envs = gym.make_vec(
            gym_id,
            num_envs=num_envs,
            vectorization_mode="vector_entry_point",
            team_size=team_size,
            **kwargs,
        )
    except TypeError as error:
        raise EnvError(f"env '{env_id}' has no teams: its native vector env says {error}") from None
    if getattr(envs, "team_size", None) != team_size:
        envs.close()
        raise EnvError(f"env '{env_id}' has no teams: its native vector env has no team_size")
    return envs


def resolve_vectorization(
    env_id: str, kwargs: Mapping[str, Any] | None, requested: Vectorization
) -> Literal["native", "sync"]:
    """Decide how to batch env copies.

    ``auto`` picks the native vector env only when it has one, uses next-step autoreset and seeds
    its copies like Gymnasium does (copy i from seed s + i, independent of the batch size) —
    checked by comparing a 2-env batch's second copy with a 1-env batch seeded s + 1. That keeps
    fitness independent of how a population is split into chunks, so every evaluator agrees.
    (CartPole's native env draws all copies from one generator, so ``auto`` uses ``sync`` there.)
    """
    spec = resolve_spec(env_id)
    if requested == "sync":
        return "sync"
    if spec.vector_entry_point is None:
        if requested == "native":
            raise EnvError(f"env '{env_id}' has no native vector mode; use vectorization 'sync'")
        return "sync"
    if requested == "native":
        return "native"
    try:
        pair = make_vector_env(env_id, kwargs, 2, "native")
        single = make_vector_env(env_id, kwargs, 1, "native")
        try:
            mode = pair.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
            obs_pair, _ = pair.reset(seed=12345)
            obs_single, _ = single.reset(seed=12346)
        finally:
            pair.close()
            single.close()
    except Exception:
        return "sync"
    same = np.array_equal(np.asarray(obs_pair)[1], np.asarray(obs_single)[0])
    return "native" if same and mode == AutoresetMode.NEXT_STEP else "sync"
